//! Rate-limited log output: every log statement (tracing callsite) may write [`LINES_PER_S`]
//! lines a second with a burst of [`LINE_BURST`]; lines over that are dropped and counted, and
//! the next line the statement writes ends with `[N similar lines suppressed]`. A warning that
//! fires once per input frame (an out-of-range sample, a reboot, an IMU gap) thereby costs a few
//! lines a second however fast the input comes. Used as the `tracing` writer by the CLI.

use std::collections::HashMap;
use std::io::Write;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use tracing::callsite::Identifier;
use tracing_subscriber::fmt::MakeWriter;

use super::limits::Bucket;

/// Lines per second per log statement, sustained (a 1 Hz status line is never limited).
pub const LINES_PER_S: f64 = 1.0;
/// Lines a log statement may write at once above the sustained rate.
pub const LINE_BURST: f64 = 20.0;

#[derive(Debug)]
struct Slot {
    bucket: Bucket,
    suppressed: u64,
}

/// A `MakeWriter` for stderr with a per-callsite line budget.
#[derive(Debug, Clone, Default)]
pub struct LimitedStderr {
    slots: Arc<Mutex<HashMap<Identifier, Slot>>>,
}

/// One line's writer: dropped, or written with the count of the lines dropped before it.
pub struct LineWriter {
    drop: bool,
    suppressed: u64,
}

impl Write for LineWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.drop {
            return Ok(buf.len());
        }
        let mut err = std::io::stderr().lock();
        match (self.suppressed, buf.strip_suffix(b"\n")) {
            (n, Some(line)) if n > 0 => {
                err.write_all(line)?;
                writeln!(err, " [{n} similar lines suppressed]")?;
                self.suppressed = 0;
            }
            _ => err.write_all(buf)?,
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

impl<'a> MakeWriter<'a> for LimitedStderr {
    type Writer = LineWriter;

    fn make_writer(&'a self) -> Self::Writer {
        LineWriter {
            drop: false,
            suppressed: 0,
        }
    }

    fn make_writer_for(&'a self, meta: &tracing::Metadata<'_>) -> Self::Writer {
        let now = Instant::now();
        let Ok(mut slots) = self.slots.lock() else {
            return self.make_writer();
        };
        let slot = slots.entry(meta.callsite()).or_insert_with(|| Slot {
            bucket: Bucket::new(LINES_PER_S, LINE_BURST, now),
            suppressed: 0,
        });
        if slot.bucket.take(now) {
            LineWriter {
                drop: false,
                suppressed: std::mem::take(&mut slot.suppressed),
            }
        } else {
            slot.suppressed += 1;
            LineWriter {
                drop: true,
                suppressed: 0,
            }
        }
    }
}
