//! Cutting MAVLink frames out of received bytes, with [`crate::link::frame`]'s checks.
//!
//! A UDP datagram holds whole frames (one or several back to back): whatever is left after the
//! last whole frame is garbage. A stream (TCP, serial) may split a frame across reads: the tail is
//! kept until the next read completes it. Corrupt bytes are skipped up to the next magic byte and
//! counted; nothing here can panic on any input.

use crate::link::frame::{split_frame, FrameError, RawFrame, MAGIC_V1, MAGIC_V2, MAX_FRAME_LEN};
use mavlink::dialects::ardupilotmega::MavMessage;

/// What the framer accepted and skipped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FramingStats {
    /// Frames with a valid checksum that decoded.
    pub frames: u64,
    /// Bytes that belonged to no valid frame (noise, truncation, corruption).
    pub bad_bytes: u64,
    /// Frames whose checksum failed.
    pub crc_errors: u64,
    /// Well-formed frames with a message id outside the dialect (stepped over).
    pub unknown_ids: u64,
    /// Frames with a valid checksum whose payload did not decode.
    pub undecodable: u64,
}

/// Per-link frame assembler.
#[derive(Debug, Default)]
pub struct Framer {
    /// Stream transports: bytes of an incomplete frame waiting for the next read.
    pending: Vec<u8>,
    stats: FramingStats,
}

impl Framer {
    pub fn stats(&self) -> &FramingStats {
        &self.stats
    }

    /// Cut every frame out of `data` and hand each (exact bytes, frame, message) to `emit`.
    /// `datagram`: `data` is a whole datagram (no frame continues into the next one).
    pub fn push(
        &mut self,
        data: &[u8],
        datagram: bool,
        emit: &mut dyn FnMut(&RawFrame<'_>, MavMessage),
    ) {
        if datagram || self.pending.is_empty() {
            let rest = self.scan(data, datagram, emit);
            if !datagram {
                self.pending.extend_from_slice(&data[rest..]);
            }
        } else {
            let mut buf = std::mem::take(&mut self.pending);
            buf.extend_from_slice(data);
            let rest = self.scan(&buf, false, emit);
            buf.drain(..rest);
            self.pending = buf;
        }
    }

    /// Scan `buf`; returns where an incomplete trailing frame starts (`buf.len()` if none).
    fn scan(
        &mut self,
        buf: &[u8],
        datagram: bool,
        emit: &mut dyn FnMut(&RawFrame<'_>, MavMessage),
    ) -> usize {
        let mut pos = 0;
        while pos < buf.len() {
            let rest = &buf[pos..];
            match split_frame(rest) {
                Ok(raw) => {
                    let len = raw.bytes.len();
                    match raw.decode() {
                        Ok(msg) => {
                            self.stats.frames += 1;
                            emit(&raw, msg);
                        }
                        Err(_) => self.stats.undecodable += 1,
                    }
                    pos += len;
                }
                // A frame of a message outside the dialect (PX4 sends some) is stepped over whole
                // when it ends where the data ends or where another frame starts; otherwise the
                // "header" was noise, and is skipped like any corruption.
                Err(FrameError::UnknownId { frame_len, .. })
                    if rest
                        .get(frame_len)
                        .is_none_or(|&b| b == MAGIC_V1 || b == MAGIC_V2) =>
                {
                    self.stats.unknown_ids += 1;
                    pos += frame_len.max(1);
                }
                Err(FrameError::Incomplete { .. }) if !datagram && rest.len() < MAX_FRAME_LEN => {
                    return pos;
                }
                Err(e) => {
                    if matches!(e, FrameError::Crc { .. }) {
                        self.stats.crc_errors += 1;
                    }
                    let skip = rest[1..]
                        .iter()
                        .position(|&b| b == MAGIC_V1 || b == MAGIC_V2)
                        .map_or(rest.len(), |i| i + 1);
                    self.stats.bad_bytes += skip as u64;
                    pos += skip;
                }
            }
        }
        buf.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::encode_v2;
    use mavlink::dialects::ardupilotmega::{MavMessage, SYSTEM_TIME_DATA};
    use mavlink::MavHeader;

    fn frame(i: u64) -> Vec<u8> {
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: i as u8,
        };
        let m = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 1_700_000_000_000_000 + i,
            time_boot_ms: i as u32,
        });
        let mut out = Vec::new();
        encode_v2(&h, &m, &mut out);
        out
    }

    fn collect(f: &mut Framer, data: &[u8], datagram: bool) -> Vec<u32> {
        let mut seen = Vec::new();
        f.push(data, datagram, &mut |_, m| {
            if let MavMessage::SYSTEM_TIME(t) = m {
                seen.push(t.time_boot_ms);
            }
        });
        seen
    }

    #[test]
    fn stream_reads_split_anywhere_give_every_frame_once() {
        let bytes: Vec<u8> = (0..20).flat_map(frame).collect();
        for cut in [1, 3, 7, 13, 40] {
            let mut f = Framer::default();
            let got: Vec<u32> = bytes
                .chunks(cut)
                .flat_map(|c| collect(&mut f, c, false))
                .collect();
            assert_eq!(got, (0..20).collect::<Vec<_>>(), "chunks of {cut}");
            assert_eq!(f.stats().bad_bytes, 0);
        }
    }

    #[test]
    fn corrupt_bytes_are_counted_and_skipped() {
        let mut data = frame(1);
        data.extend_from_slice(&[0xFD, 0x09, 0x00, 0x55, 0xAA]);
        let mut bad = frame(2);
        let n = bad.len();
        bad[n - 3] ^= 0xFF; // payload byte: CRC mismatch
        data.extend_from_slice(&bad);
        data.extend_from_slice(&frame(3));
        data.extend_from_slice(&frame(4)[..10]); // truncated tail of a datagram
        let mut f = Framer::default();
        assert_eq!(collect(&mut f, &data, true), vec![1, 3]);
        assert!(f.stats().crc_errors >= 1);
        assert!(f.stats().bad_bytes >= 10);
        // Nothing carried over from a datagram into the next one.
        assert_eq!(collect(&mut f, &frame(5), true), vec![5]);
    }
}
