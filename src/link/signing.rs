//! MAVLink 2 message signing (mavlink.io, "Message signing"; pymavlink `mavutil` `setup_signing`).
//!
//! A signed frame has incompatibility flag 0x01 and 13 bytes after the CRC:
//! `link_id (1) | timestamp (6, little-endian) | signature (6)`, where the timestamp counts 10 µs
//! since 2015-01-01 00:00:00 UTC and the signature is the first 6 bytes of
//! `SHA-256(secret_key (32) | frame from the magic byte through the CRC | link_id | timestamp)`.
//!
//! - [`Signer`]: signs outgoing frames of one link, timestamps strictly increasing (the wall
//!   clock, or the last one + 1 when the clock has not moved on).
//! - [`Verifier`]: accepts an incoming frame only with a valid signature whose timestamp is newer
//!   than the last accepted one of its stream (system, component, link id) and, for a stream not
//!   yet seen, not more than [`REPLAY_WINDOW`] older than the newest time known (spec: one
//!   minute); everything else is rejected and counted by reason in [`SigningStats`].
//!
//! The key is read by [`read_key`] from a file holding 32 raw bytes or 64 hex digits; it is
//! never printed or logged.

use std::collections::HashMap;
use std::path::Path;

use sha2::{Digest, Sha256};

use super::frame::{checksum, MAGIC_V2};

/// Length of the signature block.
pub const SIGNATURE_LEN: usize = 13;
/// Incompatibility flag of a signed frame.
const IFLAG_SIGNED: u8 = 0x01;
/// Unix time of the signing epoch, 2015-01-01 00:00:00 UTC, s.
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;
/// Replay window for a new stream: one minute in 10 µs units (the spec's 6 000 000).
pub const REPLAY_WINDOW: u64 = 6_000_000;
/// Streams remembered by a verifier (the oldest is forgotten beyond this).
const MAX_STREAMS: usize = 256;

/// A 32-byte MAVLink signing key.
#[derive(Clone, PartialEq, Eq)]
pub struct SecretKey([u8; 32]);

impl std::fmt::Debug for SecretKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SecretKey(..)")
    }
}

impl SecretKey {
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read signing key {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("signing key {path}: expected 32 bytes or 64 hex digits, found {found} bytes")]
    Format { path: String, found: usize },
}

/// Read a key file: 32 raw bytes, or 64 hexadecimal digits (surrounding whitespace ignored).
pub fn read_key(path: &Path) -> Result<SecretKey, KeyError> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| KeyError::Read {
        path: shown.clone(),
        source,
    })?;
    if let Ok(raw) = <[u8; 32]>::try_from(bytes.as_slice()) {
        return Ok(SecretKey(raw));
    }
    let text = String::from_utf8_lossy(&bytes);
    let hex = text.trim();
    let mut key = [0_u8; 32];
    let ok = hex.len() == 64
        && hex.is_ascii()
        && key.iter_mut().enumerate().all(|(i, b)| {
            u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
                .map(|v| *b = v)
                .is_ok()
        });
    if ok {
        Ok(SecretKey(key))
    } else {
        Err(KeyError::Format {
            path: shown,
            found: bytes.len(),
        })
    }
}

/// Signing time now: 10 µs units since 2015-01-01.
pub fn now_stamp() -> u64 {
    let us = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64);
    us.saturating_sub(EPOCH_2015_UNIX_S * 1_000_000) / 10
}

/// The 6-byte signature of `frame` (magic through CRC) with `link_id` and `stamp`.
fn signature(key: &SecretKey, frame: &[u8], link_id: u8, stamp: u64) -> [u8; 6] {
    let mut h = Sha256::new();
    h.update(key.0);
    h.update(frame);
    h.update([link_id]);
    h.update(&stamp.to_le_bytes()[..6]);
    let d = h.finalize();
    let mut s = [0_u8; 6];
    s.copy_from_slice(&d[..6]);
    s
}

/// Signs the outgoing frames of one link.
#[derive(Debug, Clone)]
pub struct Signer {
    key: SecretKey,
    link_id: u8,
    last: u64,
}

impl Signer {
    pub fn new(key: SecretKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last: 0,
        }
    }

    /// Sign an unsigned MAVLink 2 frame in place (sets the flag, recomputes the CRC, appends
    /// the signature). Frames that are not MAVLink 2 or already signed are left alone.
    pub fn sign(&mut self, frame: &mut Vec<u8>, crc_extra: u8) {
        if frame.len() < 12 || frame[0] != MAGIC_V2 || frame[2] & IFLAG_SIGNED != 0 {
            return;
        }
        let body = 10 + usize::from(frame[1]);
        if frame.len() != body + 2 {
            return;
        }
        frame[2] |= IFLAG_SIGNED;
        let crc = checksum(&frame[1..body], crc_extra);
        frame[body..].copy_from_slice(&crc.to_le_bytes());
        let stamp = now_stamp().max(self.last + 1);
        self.last = stamp;
        let sig = signature(&self.key, frame, self.link_id, stamp);
        frame.push(self.link_id);
        frame.extend_from_slice(&stamp.to_le_bytes()[..6]);
        frame.extend_from_slice(&sig);
    }
}

/// Why an incoming frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    Unsigned,
    BadSignature,
    /// Timestamp not newer than the last one of its stream.
    Replayed,
    /// A new stream with a timestamp more than the replay window old.
    Stale,
}

/// What a verifier accepted and refused.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SigningStats {
    pub accepted: u64,
    pub unsigned: u64,
    pub bad_signature: u64,
    pub replayed: u64,
    pub stale: u64,
}

impl SigningStats {
    pub fn rejected(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replayed + self.stale
    }
}

/// Checks the incoming frames of a link that requires signing.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: SecretKey,
    /// Newest time known: the wall clock at start, then the newest accepted timestamp.
    newest: u64,
    streams: HashMap<(u8, u8, u8), u64>,
    stats: SigningStats,
}

impl Verifier {
    pub fn new(key: SecretKey) -> Self {
        Self {
            key,
            newest: now_stamp(),
            streams: HashMap::new(),
            stats: SigningStats::default(),
        }
    }

    pub fn stats(&self) -> &SigningStats {
        &self.stats
    }

    /// Check one whole frame (as split from the input, signature included).
    pub fn check(&mut self, frame: &[u8]) -> Result<(), Rejected> {
        let r = self.check_inner(frame);
        match r {
            Ok(()) => self.stats.accepted += 1,
            Err(Rejected::Unsigned) => self.stats.unsigned += 1,
            Err(Rejected::BadSignature) => self.stats.bad_signature += 1,
            Err(Rejected::Replayed) => self.stats.replayed += 1,
            Err(Rejected::Stale) => self.stats.stale += 1,
        }
        r
    }

    fn check_inner(&mut self, frame: &[u8]) -> Result<(), Rejected> {
        if frame.len() < 12 || frame[0] != MAGIC_V2 || frame[2] & IFLAG_SIGNED == 0 {
            return Err(Rejected::Unsigned);
        }
        let body = 12 + usize::from(frame[1]);
        if frame.len() != body + SIGNATURE_LEN {
            return Err(Rejected::BadSignature);
        }
        let link_id = frame[body];
        let mut ts = [0_u8; 8];
        ts[..6].copy_from_slice(&frame[body + 1..body + 7]);
        let stamp = u64::from_le_bytes(ts);
        if signature(&self.key, &frame[..body], link_id, stamp) != frame[body + 7..] {
            return Err(Rejected::BadSignature);
        }
        let stream = (frame[5], frame[6], link_id);
        match self.streams.get(&stream) {
            Some(&last) if stamp <= last => return Err(Rejected::Replayed),
            Some(_) => {}
            None if stamp + REPLAY_WINDOW < self.newest => return Err(Rejected::Stale),
            None => {
                if self.streams.len() >= MAX_STREAMS {
                    if let Some(k) = self
                        .streams
                        .iter()
                        .min_by_key(|(_, t)| **t)
                        .map(|(k, _)| *k)
                    {
                        self.streams.remove(&k);
                    }
                }
            }
        }
        self.streams.insert(stream, stamp);
        self.newest = self.newest.max(stamp);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::frame::{encode_v2, split_frame};
    use mavlink::dialects::ardupilotmega::{MavMessage, SYSTEM_TIME_DATA};
    use mavlink::{MavHeader, Message};

    fn frame() -> (Vec<u8>, u8) {
        let m = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: 1,
            time_boot_ms: 2,
        });
        let mut out = Vec::new();
        encode_v2(
            &MavHeader {
                system_id: 1,
                component_id: 97,
                sequence: 0,
            },
            &m,
            &mut out,
        );
        (out, MavMessage::extra_crc(m.message_id()))
    }

    #[test]
    fn signed_frames_verify_once_and_only_with_the_key() {
        let key = SecretKey([7; 32]);
        let mut s = Signer::new(key.clone(), 3);
        let (mut f, extra) = frame();
        s.sign(&mut f, extra);
        let raw = split_frame(&f).expect("still a valid frame");
        assert!(raw.is_signed());
        assert!(raw.decode().is_ok());
        let mut v = Verifier::new(key.clone());
        assert_eq!(v.check(&f), Ok(()));
        assert_eq!(v.check(&f), Err(Rejected::Replayed));
        let (mut g, _) = frame();
        assert_eq!(v.check(&g), Err(Rejected::Unsigned));
        Signer::new(SecretKey([8; 32]), 3).sign(&mut g, extra);
        assert_eq!(v.check(&g), Err(Rejected::BadSignature));
        let (mut h, _) = frame();
        s.sign(&mut h, extra);
        assert_eq!(v.check(&h), Ok(()), "the next stamp of the stream");
        assert_eq!(v.stats().rejected(), 3);
    }
}
