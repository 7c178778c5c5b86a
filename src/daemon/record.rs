//! `--record FILE.tlog`: every frame in and out, as received or sent, stamped with the wall
//! clock (µs since the Unix epoch, the tlog convention). Input frames carry the same stamp the
//! pipeline saw as `rx_us`, so `mavins replay` of the recording reproduces the live output.
//! Flushed at least every `record_flush_s` and on shutdown; a write error stops the recording
//! (logged, reported in the summary), never the daemon.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::link::tlog::TlogWriter;

pub struct Recorder {
    path: PathBuf,
    writer: Option<TlogWriter<BufWriter<File>>>,
    flush_every: Duration,
    last_flush: Instant,
    frames: u64,
    error: Option<String>,
}

impl Recorder {
    pub fn create(path: &Path, flush_s: f64, now: Instant) -> std::io::Result<Self> {
        let writer = TlogWriter::create(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            flush_every: Duration::from_secs_f64(if flush_s.is_finite() {
                flush_s.clamp(0.01, 1.0)
            } else {
                1.0
            }),
            last_flush: now,
            frames: 0,
            error: None,
        })
    }

    /// Frames written (after a write error: complete frames the file holds).
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn frames(&self) -> u64 {
        self.frames
    }

    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn fail(&mut self, what: &str, e: &std::io::Error) {
        let text = format!(
            "recording to {} stopped: {what} failed: {e}",
            self.path.display()
        );
        tracing::error!("{text}");
        self.error = Some(text);
        // What was buffered is lost with the writer: count what the file holds.
        self.writer = None;
        self.frames = frames_in_file(&self.path);
    }

    /// One frame exactly as it went over the wire.
    pub fn write(&mut self, stamp_us: u64, frame: &[u8]) {
        if let Some(w) = self.writer.as_mut() {
            match w.write_raw(stamp_us, frame) {
                Ok(()) => self.frames += 1,
                Err(e) => self.fail("write", &e),
            }
        }
    }

    /// Flush if the last flush is older than the configured period.
    pub fn maybe_flush(&mut self, now: Instant) {
        if now.duration_since(self.last_flush) >= self.flush_every {
            self.flush();
            self.last_flush = now;
        }
    }

    pub fn flush(&mut self) {
        if let Some(w) = self.writer.as_mut() {
            if let Err(e) = w.flush() {
                self.fail("flush", &e);
            }
        }
    }
}

/// Complete frames in a tlog (a truncated last record is not counted).
fn frames_in_file(path: &Path) -> u64 {
    // Only a regular file can be read back (a device such as /dev/full reads endless zeros).
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return 0;
    }
    match crate::link::tlog::TlogReader::open(path) {
        Ok(r) => r.count() as u64,
        Err(_) => 0,
    }
}
