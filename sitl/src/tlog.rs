//! Fast mode: run the whole flight and write a .tlog directly, no sockets. Each record is the
//! receipt time (8-byte big-endian µs since the Unix epoch) followed by one MAVLink 2 frame; the
//! receipt time is the configured boot epoch + sim time + the configured transport delay.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use tracing::info;

use crate::error::SitlError;
use crate::simulator::Simulator;

/// Serialize one MAVLink 2 frame.
pub fn encode_frame(header: MavHeader, msg: &MavMessage) -> Result<Vec<u8>, SitlError> {
    let mut buf = Vec::with_capacity(64);
    mavlink::write_v2_msg(&mut buf, header, msg).map_err(|e| SitlError::Encode(e.to_string()))?;
    Ok(buf)
}

/// What a tlog run wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TlogSummary {
    pub frames: u64,
    pub bytes: u64,
}

impl Simulator {
    /// Run to the end of the configured duration, writing every frame to `path`.
    pub fn write_tlog(&mut self, path: &Path) -> Result<TlogSummary, SitlError> {
        let file = File::create(path)?;
        let summary = self.write_tlog_to(BufWriter::new(file))?;
        info!(path = %path.display(), frames = summary.frames, "tlog written");
        Ok(summary)
    }

    /// Same, to any writer.
    pub fn write_tlog_to<W: Write>(&mut self, mut w: W) -> Result<TlogSummary, SitlError> {
        let epoch = self.config().unix_epoch_us;
        let delay_us = (self.config().transport_delay_s * 1e6).round() as u64;
        let mut summary = TlogSummary {
            frames: 0,
            bytes: 0,
        };
        while !self.finished() {
            let chunk_end = self.time_s() + 1.0;
            for (t, header, msg) in self.step_until(chunk_end) {
                let stamp = epoch + (t * 1e6).round() as u64 + delay_us;
                let frame = encode_frame(header, &msg)?;
                w.write_all(&stamp.to_be_bytes())?;
                w.write_all(&frame)?;
                summary.frames += 1;
                summary.bytes += 8 + frame.len() as u64;
            }
        }
        w.flush()?;
        Ok(summary)
    }
}
