//! MAVLink 1 / MAVLink 2 framing: split one frame out of a byte buffer, check its CRC, decode its
//! payload with the `ardupilotmega` dialect, and serialise a message into a MAVLink 2 frame.
//!
//! Frame layouts (<https://mavlink.io/en/guide/serialization.html>):
//! - MAVLink 1: `0xFE len seq sysid compid msgid payload[len] crc_lo crc_hi` (8 + len bytes).
//! - MAVLink 2: `0xFD len incompat compat seq sysid compid msgid(3 bytes LE) payload[len] crc_lo crc_hi
//!   [signature 13 bytes when incompat & 0x01]` (12 + len [+ 13] bytes). Trailing zero bytes of a
//!   MAVLink 2 payload are trimmed by the sender; the dialect's parser zero-fills short payloads.
//!
//! The checksum is CRC-16/MCRF4XX (the X.25 `crc_accumulate` of the MAVLink C library) over every byte
//! after the magic up to the end of the payload, followed by the message's CRC_EXTRA byte.
//!
//! Nothing here allocates or copies the frame: [`split_frame`] borrows the input buffer.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

/// Start-of-frame marker of MAVLink 1.
pub const MAGIC_V1: u8 = 0xFE;
/// Start-of-frame marker of MAVLink 2.
pub const MAGIC_V2: u8 = 0xFD;
/// Bytes before the payload: magic + header (MAVLink 1).
const HEADER_V1: usize = 6;
/// Bytes before the payload: magic + header (MAVLink 2).
const HEADER_V2: usize = 10;
/// CRC bytes after the payload.
const CRC_LEN: usize = 2;
/// MAVLink 2 signature trailer length (link id 1 + timestamp 6 + signature 6).
const SIGNATURE_LEN: usize = 13;
/// MAVLink 2 incompatibility flag: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;
/// Largest possible frame (MAVLink 2, 255-byte payload, signed).
pub const MAX_FRAME_LEN: usize = HEADER_V2 + 255 + CRC_LEN + SIGNATURE_LEN;

/// Why a buffer does not start with a valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The buffer ends before the frame does; `needed` is the full frame length when known.
    #[error("incomplete frame: {available} of {needed} bytes")]
    Incomplete { needed: usize, available: usize },
    /// The first byte is neither 0xFE nor 0xFD.
    #[error("no MAVLink magic byte (found 0x{0:02X})")]
    BadMagic(u8),
    /// MAVLink 2 incompatibility flags this implementation does not understand (only 0x01, signed,
    /// is defined by the protocol): the frame must be dropped.
    #[error("unsupported MAVLink 2 incompatibility flags 0x{0:02X}")]
    UnsupportedFlags(u8),
    /// The message id is not in the dialect, so its CRC_EXTRA (and the checksum) cannot be checked.
    #[error("unknown message id {msg_id}")]
    UnknownId { msg_id: u32, frame_len: usize },
    /// The checksum does not match.
    #[error("CRC mismatch on message id {msg_id}")]
    Crc { msg_id: u32 },
    /// Checksum valid but the payload does not decode (e.g. an enum value outside its definition).
    #[error("message id {msg_id} does not decode: {reason}")]
    Payload {
        msg_id: u32,
        frame_len: usize,
        reason: &'static str,
    },
}

/// One checked frame borrowed from a buffer.
#[derive(Debug, Clone, Copy)]
pub struct RawFrame<'a> {
    /// The exact frame bytes, magic to CRC (and signature).
    pub bytes: &'a [u8],
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub msg_id: u32,
    payload_start: usize,
    payload_len: usize,
}

impl<'a> RawFrame<'a> {
    /// The payload as sent (MAVLink 2: possibly with its trailing zeros trimmed).
    pub fn payload(&self) -> &'a [u8] {
        &self.bytes[self.payload_start..self.payload_start + self.payload_len]
    }

    /// True for a signed MAVLink 2 frame.
    pub fn is_signed(&self) -> bool {
        self.version == MavlinkVersion::V2 && self.bytes[2] & IFLAG_SIGNED != 0
    }

    /// Decode the payload with the `ardupilotmega` dialect (which includes `common`).
    pub fn decode(&self) -> Result<MavMessage, FrameError> {
        MavMessage::parse(self.version, self.msg_id, self.payload())
            .map_err(|e| payload_error(self.msg_id, self.bytes.len(), &e))
    }
}

/// Why the payload of a `frame_len`-byte frame of `msg_id` did not decode, from the dialect's
/// parser error.
pub fn payload_error(msg_id: u32, frame_len: usize, e: &mavlink::error::ParserError) -> FrameError {
    FrameError::Payload {
        msg_id,
        frame_len,
        reason: parser_error_kind(e),
    }
}

fn parser_error_kind(e: &mavlink::error::ParserError) -> &'static str {
    use mavlink::error::ParserError as P;
    match e {
        P::InvalidEnum { .. } => "invalid enum value",
        P::UnknownMessage { .. } => "unknown message",
        P::InvalidPayloadSize { .. } => "payload too long",
        P::BytesError(_) => "payload too short",
    }
}

/// CRC_EXTRA of a message id in the `ardupilotmega` dialect, `None` when the id is unknown.
///
/// Ids below [`EXTRA_TABLE_IDS`] (every id a flight log is made of) are answered from a table
/// built once from the dialect; the others from the dialect itself.
#[inline]
pub fn crc_extra(msg_id: u32) -> Option<u8> {
    match extra_table().get(msg_id as usize) {
        Some(&e) => u8::try_from(e).ok(),
        None => rare_crc_extra(msg_id),
    }
}

/// [`dialect_crc_extra`] out of line: ids past the table are rare, and its frame is large.
#[cold]
#[inline(never)]
fn rare_crc_extra(msg_id: u32) -> Option<u8> {
    dialect_crc_extra(msg_id)
}

/// Ids answered by the CRC_EXTRA table (the `common` set and ArduPilot's own are below 512).
const EXTRA_TABLE_IDS: usize = 512;
/// Marks an id outside the dialect in the table.
const NO_EXTRA: u16 = u16::MAX;

/// CRC_EXTRA per id below [`EXTRA_TABLE_IDS`], [`NO_EXTRA`] for ids outside the dialect.
fn extra_table() -> &'static [u16; EXTRA_TABLE_IDS] {
    static TABLE: std::sync::OnceLock<[u16; EXTRA_TABLE_IDS]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [NO_EXTRA; EXTRA_TABLE_IDS];
        for (id, slot) in (0_u32..).zip(t.iter_mut()) {
            if let Some(e) = dialect_crc_extra(id) {
                *slot = u16::from(e);
            }
        }
        t
    })
}

/// CRC_EXTRA from the dialect: `Message::extra_crc` answers 0 for unknown ids, so a 0 is
/// confirmed against the dialect's list of messages.
fn dialect_crc_extra(msg_id: u32) -> Option<u8> {
    let extra = MavMessage::extra_crc(msg_id);
    if extra != 0 || MavMessage::default_message_from_id(msg_id).is_some() {
        Some(extra)
    } else {
        None
    }
}

/// CRC-16/MCRF4XX accumulate step (MAVLink `checksum.h`, `crc_accumulate`): poly 0x1021 reflected
/// (0x8408), init 0xFFFF, no final xor. Kept as the definition the tables are built from.
const fn crc_accumulate(byte: u8, crc: u16) -> u16 {
    let mut tmp = byte ^ (crc & 0xFF) as u8;
    tmp ^= tmp << 4;
    (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4)
}

/// Slicing-by-8 tables of the same CRC (Kounavis & Berry, "A Systematic Approach to Building High
/// Performance Software-based CRC Generators", 2005): `CRC_TABLES[0][i]` is one accumulate step of
/// byte `i` from a zero register; `CRC_TABLES[k][i]` is that followed by `k` zero bytes.
const CRC_TABLES: [[u16; 256]; 8] = {
    let mut t = [[0_u16; 256]; 8];
    let mut i = 0;
    while i < 256 {
        // A reflected CRC's step is linear: crc_accumulate(b, c) = T0[(c ^ b) & 0xFF] ^ (c >> 8).
        t[0][i] = crc_accumulate(i as u8, 0);
        i += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

/// One slicing-by-8 step: the register after the eight bytes `c`, from `crc`.
#[inline(always)]
fn crc_step8(crc: u16, c: &[u8; 8]) -> u16 {
    let t = &CRC_TABLES;
    let lo = c[0] ^ (crc & 0xFF) as u8;
    let hi = c[1] ^ (crc >> 8) as u8;
    t[7][usize::from(lo)]
        ^ t[6][usize::from(hi)]
        ^ t[5][usize::from(c[2])]
        ^ t[4][usize::from(c[3])]
        ^ t[3][usize::from(c[4])]
        ^ t[2][usize::from(c[5])]
        ^ t[1][usize::from(c[6])]
        ^ t[0][usize::from(c[7])]
}

/// The CRC register after whole eight-byte chunks, from `crc`.
#[inline(always)]
fn crc_chunks(mut crc: u16, chunks: std::slice::ChunksExact<'_, u8>) -> u16 {
    for c in chunks {
        if let Ok(c) = <&[u8; 8]>::try_from(c) {
            crc = crc_step8(crc, c);
        }
    }
    crc
}

/// MAVLink checksum of `data` (every frame byte after the magic up to the end of the payload)
/// followed by the message's CRC_EXTRA: whole eight-byte chunks, then the last 0 to 7 bytes
/// and CRC_EXTRA as one slicing step of their length.
pub fn checksum(data: &[u8], extra: u8) -> u16 {
    let chunks = data.chunks_exact(8);
    let tail = chunks.remainder();
    let crc = crc_chunks(0xFFFF, chunks);
    let last8 = data
        .len()
        .checked_sub(8)
        .and_then(|start| data.get(start..))
        .and_then(|w| <&[u8; 8]>::try_from(w).ok());
    match last8 {
        Some(w) if !tail.is_empty() => crc_last_word(crc, w, tail.len(), extra),
        _ => crc_last(crc, tail, extra),
    }
}

/// [`crc_last`] for a tail of 1 to 7 bytes read from the last eight bytes `w` of the data: the
/// block `tail ++ [extra]` right-aligned in one eight-byte word behind zeros, the register folded
/// into the block's first two bytes. A zero byte leaves a zero register zero (`CRC_TABLES[k][0]`
/// = 0), so the eight-byte step over the word is the (n + 1)-byte step over the block.
#[inline(always)]
fn crc_last_word(crc: u16, w: &[u8; 8], n: usize, extra: u8) -> u16 {
    debug_assert!((1..8).contains(&n));
    // Little-endian: byte k of `w` at bits 8k; >> 8 puts the tail (bytes 8 − n..8) at 7 − n..7.
    let shift = 8 * (7 - n as u32);
    let tail = (u64::from_le_bytes(*w) >> 8) & (u64::MAX << shift);
    // The register's low byte onto the block's first byte (7 − n), its high byte onto the
    // second (8 − n ≤ 7 since n ≥ 1).
    let block = (tail | (u64::from(extra) << 56)) ^ (u64::from(crc) << shift);
    crc_step8(0, &block.to_le_bytes())
}

/// One slicing step over the block `tail ++ [extra]` (1 to 8 bytes): the register folds into
/// its first two bytes, and byte `j` of an `m`-byte block goes through `CRC_TABLES[m - 1 - j]`.
#[inline(always)]
fn crc_last(crc: u16, tail: &[u8], extra: u8) -> u16 {
    let t = &CRC_TABLES;
    let (lo, hi) = ((crc & 0xFF) as u8, (crc >> 8) as u8);
    let n = tail.len().min(7);
    let Some((&first, rest)) = tail[..n].split_first() else {
        return (crc >> 8) ^ t[0][usize::from(extra ^ lo)];
    };
    let mut r = t[n][usize::from(first ^ lo)];
    match rest.split_first() {
        None => r ^= t[0][usize::from(extra ^ hi)],
        Some((&second, middle)) => {
            r ^= t[n - 1][usize::from(second ^ hi)];
            for (k, &b) in middle.iter().enumerate() {
                r ^= t[n - 2 - k][usize::from(b)];
            }
            r ^= t[0][usize::from(extra)];
        }
    }
    r
}

/// What a frame's header says, before any checksum: version, message id, and where things are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHead {
    pub version: MavlinkVersion,
    pub msg_id: u32,
    /// Whole frame length (magic to CRC, plus signature when signed).
    pub len: usize,
    payload_start: usize,
    payload_len: usize,
}

/// Read the header of the frame at the start of `buf` without checking its CRC: enough to step
/// over a frame by its length, or to decide whether it is worth checking. `Err(Incomplete)` when
/// even the header is not there (the frame itself may still be cut off: compare `len`).
#[inline]
pub fn peek_frame(buf: &[u8]) -> Result<FrameHead, FrameError> {
    match buf.first_chunk::<HEADER_V2>() {
        Some(h) => peek_header(h),
        None => peek_short(buf),
    }
}

/// [`peek_frame`] when the buffer holds at least a MAVLink 2 header (every record but the
/// last few bytes of a file): one bounds check for the lot.
#[inline(always)]
fn peek_header(h: &[u8; HEADER_V2]) -> Result<FrameHead, FrameError> {
    let payload_len = usize::from(h[1]);
    match h[0] {
        MAGIC_V2 => {
            let incompat = h[2];
            if incompat & !IFLAG_SIGNED != 0 {
                return Err(FrameError::UnsupportedFlags(incompat));
            }
            let signature = if incompat & IFLAG_SIGNED != 0 {
                SIGNATURE_LEN
            } else {
                0
            };
            Ok(FrameHead {
                version: MavlinkVersion::V2,
                msg_id: u32::from_le_bytes([h[7], h[8], h[9], 0]),
                len: HEADER_V2 + payload_len + CRC_LEN + signature,
                payload_start: HEADER_V2,
                payload_len,
            })
        }
        MAGIC_V1 => Ok(FrameHead {
            version: MavlinkVersion::V1,
            msg_id: u32::from(h[5]),
            len: HEADER_V1 + payload_len + CRC_LEN,
            payload_start: HEADER_V1,
            payload_len,
        }),
        other => Err(FrameError::BadMagic(other)),
    }
}

/// [`peek_frame`] for a buffer shorter than a MAVLink 2 header.
#[cold]
fn peek_short(buf: &[u8]) -> Result<FrameHead, FrameError> {
    let len = frame_len(buf)?;
    let payload_len = usize::from(buf[1]);
    let (version, header) = if buf[0] == MAGIC_V1 {
        (MavlinkVersion::V1, HEADER_V1)
    } else {
        (MavlinkVersion::V2, HEADER_V2)
    };
    let Some(h) = buf.get(..header) else {
        return Err(FrameError::Incomplete {
            needed: len,
            available: buf.len(),
        });
    };
    let msg_id = if version == MavlinkVersion::V1 {
        u32::from(h[5])
    } else {
        u32::from_le_bytes([h[7], h[8], h[9], 0])
    };
    Ok(FrameHead {
        version,
        msg_id,
        len,
        payload_start: header,
        payload_len,
    })
}

/// Length of the frame at the start of `buf` as its header states it, without checking the CRC.
/// `Err(Incomplete)` when even the header is not there.
#[inline]
pub fn frame_len(buf: &[u8]) -> Result<usize, FrameError> {
    let magic = *buf.first().ok_or(FrameError::Incomplete {
        needed: HEADER_V1 + CRC_LEN,
        available: 0,
    })?;
    let (header, min_needed) = match magic {
        MAGIC_V1 => (HEADER_V1, 2),
        MAGIC_V2 => (HEADER_V2, 3),
        other => return Err(FrameError::BadMagic(other)),
    };
    if buf.len() < min_needed {
        return Err(FrameError::Incomplete {
            needed: header + CRC_LEN,
            available: buf.len(),
        });
    }
    let payload_len = usize::from(buf[1]);
    let signature = if magic == MAGIC_V2 {
        let incompat = buf[2];
        if incompat & !IFLAG_SIGNED != 0 {
            return Err(FrameError::UnsupportedFlags(incompat));
        }
        if incompat & IFLAG_SIGNED != 0 {
            SIGNATURE_LEN
        } else {
            0
        }
    } else {
        0
    };
    Ok(header + payload_len + CRC_LEN + signature)
}

/// Check the frame at the start of `buf` (magic, length, flags, CRC with CRC_EXTRA) and borrow it.
/// Bytes after the frame are ignored; `RawFrame::bytes.len()` says how many were used.
pub fn split_frame(buf: &[u8]) -> Result<RawFrame<'_>, FrameError> {
    check_frame(buf, peek_frame(buf)?)
}

/// [`split_frame`] for a frame whose header [`peek_frame`] has already read from the same `buf`.
#[inline]
pub fn check_frame(buf: &[u8], head: FrameHead) -> Result<RawFrame<'_>, FrameError> {
    borrow_frame(buf, head, true)
}

/// [`check_frame`] without computing the checksum, for a frame whose exact bytes have already
/// passed it (a second reader of the same file, `super::tlog`): length, flags and message id are
/// still checked.
#[inline]
pub fn checked_frame(buf: &[u8], head: FrameHead) -> Result<RawFrame<'_>, FrameError> {
    borrow_frame(buf, head, false)
}

#[inline(always)]
fn borrow_frame(buf: &[u8], head: FrameHead, verify: bool) -> Result<RawFrame<'_>, FrameError> {
    let len = head.len;
    let Some(bytes) = buf.get(..len) else {
        return Err(FrameError::Incomplete {
            needed: len,
            available: buf.len(),
        });
    };
    let header = if head.version == MavlinkVersion::V1 {
        MavHeader {
            sequence: bytes[2],
            system_id: u32::from(bytes[3]),
            component_id: bytes[4],
        }
    } else {
        MavHeader {
            sequence: bytes[4],
            system_id: u32::from(bytes[5]),
            component_id: bytes[6],
        }
    };
    let msg_id = head.msg_id;
    let crc_at = head.payload_start + head.payload_len;
    let extra = crc_extra(msg_id).ok_or(FrameError::UnknownId {
        msg_id,
        frame_len: len,
    })?;
    let sent = u16::from_le_bytes([bytes[crc_at], bytes[crc_at + 1]]);
    if verify && checksum(&bytes[1..crc_at], extra) != sent {
        return Err(FrameError::Crc { msg_id });
    }
    Ok(RawFrame {
        bytes,
        version: head.version,
        header,
        msg_id,
        payload_start: head.payload_start,
        payload_len: head.payload_len,
    })
}

/// A frame decoded from a buffer: header, message and how many bytes it occupied.
#[derive(Debug, Clone)]
pub struct ParsedFrame {
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub msg: MavMessage,
    pub len: usize,
}

/// Split, check and decode the frame at the start of `buf` (e.g. a UDP datagram).
pub fn parse_frame(buf: &[u8]) -> Result<ParsedFrame, FrameError> {
    let raw = split_frame(buf)?;
    Ok(ParsedFrame {
        header: raw.header,
        version: raw.version,
        msg: raw.decode()?,
        len: raw.bytes.len(),
    })
}

/// Every frame in a buffer holding one or more back-to-back frames (a UDP datagram).
///
/// Bad bytes are skipped one at a time up to the next magic byte; an incomplete frame at the end
/// ends the iteration. Each item is a decoded frame or the error that made the reader skip.
pub fn frames_in(buf: &[u8]) -> FramesIn<'_> {
    FramesIn { buf, pos: 0 }
}

/// Iterator returned by [`frames_in`].
#[derive(Debug, Clone)]
pub struct FramesIn<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl Iterator for FramesIn<'_> {
    type Item = Result<ParsedFrame, FrameError>;

    fn next(&mut self) -> Option<Self::Item> {
        let rest = self.buf.get(self.pos..)?;
        if rest.is_empty() {
            return None;
        }
        match parse_frame(rest) {
            Ok(f) => {
                self.pos += f.len;
                Some(Ok(f))
            }
            Err(e @ FrameError::Incomplete { .. }) => {
                self.pos = self.buf.len();
                Some(Err(e))
            }
            Err(e @ FrameError::Payload { frame_len, .. }) => {
                // Valid checksum, payload not decodable: step over the frame whole.
                self.pos += frame_len;
                Some(Err(e))
            }
            Err(e @ FrameError::UnknownId { frame_len, .. })
                if rest
                    .get(frame_len)
                    .is_none_or(|&b| b == MAGIC_V1 || b == MAGIC_V2)
                    && frame_len <= rest.len() =>
            {
                // No CRC_EXTRA to check it with: believe the length only when the datagram ends
                // there or another frame starts there.
                self.pos += frame_len;
                Some(Err(e))
            }
            Err(e) => {
                // Corrupt: resume at the next magic byte.
                let skip = rest[1..]
                    .iter()
                    .position(|&b| b == MAGIC_V1 || b == MAGIC_V2)
                    .map_or(rest.len(), |i| i + 1);
                self.pos += skip;
                Some(Err(e))
            }
        }
    }
}

/// Serialise `msg` as an unsigned MAVLink 2 frame into `out` (cleared first); returns the length.
pub fn encode_v2(header: &MavHeader, msg: &MavMessage, out: &mut Vec<u8>) -> usize {
    let mut payload = [0_u8; 255];
    let payload_len = msg.ser(MavlinkVersion::V2, &mut payload);
    let msg_id = msg.message_id();
    let id = msg_id.to_le_bytes();
    out.clear();
    out.extend_from_slice(&[
        MAGIC_V2,
        payload_len as u8,
        0, // incompat flags: unsigned
        0, // compat flags
        header.sequence,
        // MAVLink 2 system ids are 8-bit on the wire (mavlink.io serialization); larger ids saturate.
        u8::try_from(header.system_id).unwrap_or(u8::MAX),
        header.component_id,
        id[0],
        id[1],
        id[2],
    ]);
    out.extend_from_slice(&payload[..payload_len]);
    let crc = checksum(&out[1..], MavMessage::extra_crc(msg_id));
    out.extend_from_slice(&crc.to_le_bytes());
    out.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };

    #[test]
    fn crc_extra_table_answers_as_the_dialect() {
        for id in (0..20_000).chain(40_000..70_000) {
            assert_eq!(crc_extra(id), dialect_crc_extra(id), "id {id}");
        }
        assert_eq!(crc_extra(0), Some(50), "HEARTBEAT's CRC_EXTRA (common.xml)");
        assert_eq!(crc_extra(27), Some(144), "RAW_IMU's CRC_EXTRA (common.xml)");
        assert_eq!(crc_extra(5000), None);
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 5,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    #[test]
    fn checksum_matches_the_crate() {
        let data = [9_u8, 0, 0, 7, 1, 1, 0, 0, 0, 1, 2, 3];
        assert_eq!(checksum(&data, 50), mavlink::calculate_crc(&data, 50));
    }

    #[test]
    fn sliced_checksum_equals_the_bytewise_definition_at_every_length() {
        // Pseudo-random bytes (an LCG), every length 0..300 so each tail length of the
        // eight-byte slicing is covered, against the byte-at-a-time definition and the crate.
        let mut x = 0x1234_5678_u32;
        let data: Vec<u8> = (0..300)
            .map(|_| {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (x >> 24) as u8
            })
            .collect();
        for n in 0..data.len() {
            let slow = data[..n]
                .iter()
                .fold(0xFFFF_u16, |c, &b| crc_accumulate(b, c));
            let slow = crc_accumulate(0x5A, slow);
            assert_eq!(checksum(&data[..n], 0x5A), slow, "length {n}");
            assert_eq!(
                checksum(&data[..n], 0x5A),
                mavlink::calculate_crc(&data[..n], 0x5A)
            );
        }
    }

    #[test]
    fn peek_of_a_whole_header_equals_the_byte_by_byte_reading() {
        let mut x = 0x2545_F491_u32;
        for magic in [MAGIC_V1, MAGIC_V2, 0x00, 0xFC] {
            for incompat in 0..=255_u8 {
                for _ in 0..8 {
                    let mut h = [0_u8; 16];
                    for b in &mut h {
                        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                        *b = (x >> 24) as u8;
                    }
                    h[0] = magic;
                    h[2] = incompat;
                    assert_eq!(peek_frame(&h), peek_short(&h), "{h:02X?}");
                    assert_eq!(peek_frame(&h[..HEADER_V2]), peek_short(&h), "{h:02X?}");
                }
            }
        }
    }

    #[test]
    fn peek_reads_the_id_and_length_without_the_crc() {
        let mut buf = Vec::new();
        encode_v2(&MavHeader::default(), &heartbeat(), &mut buf);
        let n = buf.len();
        buf[n - 1] ^= 0xFF; // CRC broken: peek does not care, split does
        let head = peek_frame(&buf).expect("header");
        assert_eq!((head.msg_id, head.len), (0, n));
        assert!(matches!(split_frame(&buf), Err(FrameError::Crc { .. })));
        assert!(matches!(
            peek_frame(&buf[..4]),
            Err(FrameError::Incomplete { .. })
        ));
    }

    #[test]
    fn encode_then_parse_round_trips() {
        let header = MavHeader {
            system_id: 1,
            component_id: 191,
            sequence: 42,
        };
        let mut buf = Vec::new();
        encode_v2(&header, &heartbeat(), &mut buf);
        let f = parse_frame(&buf).expect("own frame parses");
        assert_eq!(f.header, header);
        assert_eq!(f.msg, heartbeat());
        assert_eq!(f.len, buf.len());
    }

    #[test]
    fn corrupt_byte_is_a_crc_error_and_truncation_is_incomplete() {
        let mut buf = Vec::new();
        encode_v2(&MavHeader::default(), &heartbeat(), &mut buf);
        let mut bad = buf.clone();
        bad[11] ^= 0x40;
        assert!(matches!(
            split_frame(&bad),
            Err(FrameError::Crc { msg_id: 0 })
        ));
        assert!(matches!(
            split_frame(&buf[..buf.len() - 1]),
            Err(FrameError::Incomplete { .. })
        ));
    }

    #[test]
    fn datagram_with_garbage_between_frames_yields_both() {
        let mut a = Vec::new();
        encode_v2(&MavHeader::default(), &heartbeat(), &mut a);
        let mut dgram = a.clone();
        dgram.extend_from_slice(&[0x00, 0x13, 0xFD, 0x07]);
        dgram.extend_from_slice(&a);
        let good = frames_in(&dgram).filter(Result::is_ok).count();
        assert_eq!(good, 2);
    }

    #[test]
    fn garbage_that_looks_like_an_unknown_frame_does_not_swallow_the_next_frame() {
        let mut good = Vec::new();
        let header = MavHeader {
            sequence: 5,
            ..MavHeader::default()
        };
        encode_v2(&header, &heartbeat(), &mut good);
        // 0xFD, length 9: read as a frame, its 21 bytes would cover the start of `good`, and its
        // message id (bytes 7..10 = good's flags and sequence: 0x050000) is in no dialect.
        assert_eq!(crc_extra(0x05_0000), None);
        let mut dgram = vec![MAGIC_V2, 0x09, 0x00, 0x55, 0xAA];
        dgram.extend_from_slice(&good);
        let ok: Vec<_> = frames_in(&dgram).filter_map(Result::ok).collect();
        assert_eq!(ok.len(), 1);
        assert_eq!(ok[0].msg, heartbeat());
    }

    #[test]
    fn unknown_id_is_reported_with_its_length() {
        // A MAVLink 2 frame with id 0x00EA60 = 60000 (not in ardupilotmega), 2-byte payload, any CRC.
        assert_eq!(crc_extra(60_000), None);
        let buf = [MAGIC_V2, 2, 0, 0, 0, 1, 1, 0x60, 0xEA, 0x00, 5, 6, 0, 0];
        assert_eq!(
            split_frame(&buf).err(),
            Some(FrameError::UnknownId {
                msg_id: 60_000,
                frame_len: 14
            })
        );
    }
}
