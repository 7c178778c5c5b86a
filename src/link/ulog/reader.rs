//! PX4 ULog (`.ulg`) reader.
//!
//! The format (PX4 "ULog File Format", docs.px4.io/main/en/dev_log/ulog_file_format): a 16-byte
//! header (`ULog` 0x01 0x12 0x35, version, start timestamp µs), then messages, each a header
//! `u16 msg_size, u8 msg_type` and `msg_size` bytes of payload, little-endian:
//! `B` flag bits (with the offsets of appended data), `F` format definitions
//! (`name:type field;…`, nested types and arrays), `I`/`M` info, `P`/`Q` parameters, `A` a
//! subscription (multi-instance id, message id, topic name), `R` its removal, `D` data (message id
//! then the topic's fields, the first being `uint64_t timestamp` µs since boot; trailing padding
//! is not logged), `L`/`C` log strings, `S` sync markers, `O` dropouts.
//!
//! Guarantees of [`ULogReader`], as the tlog and DataFlash readers':
//! - never panics, whatever the bytes;
//! - a message is taken only when its header is plausible for its type (a `D` names a
//!   subscribed message id, fits its topic's layout, and its timestamp is within a minute of the
//!   previous one), no other data message (plausible, followed by another plausible header) starts
//!   inside it, and either the next header is plausible too, or the file ends there, or messages
//!   have followed each other without a gap up to it;
//! - data appended after a gap (flag bits' `appended_offsets`) is read from its offset on;
//! - after corrupt or truncated data it scans forward byte by byte for two chained plausible
//!   headers; what it skipped is counted in [`ULogStats`] (`bytes == message_bytes +
//!   skipped_bytes` once it has ended).

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::sync::Arc;

use crate::link::logbuf::LogBuf;

/// The file magic (first 7 bytes of the header).
pub const MAGIC: [u8; 7] = [b'U', b'L', b'o', b'g', 0x01, 0x12, 0x35];
const HEADER_LEN: usize = 16;
/// The SYNC message's payload.
const SYNC_MAGIC: [u8; 8] = [0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12];
/// Message header: u16 size + u8 type.
const MSG_HEAD: usize = 3;
/// Largest message (u16 size with its header).
const MAX_MSG: usize = MSG_HEAD + u16::MAX as usize;
/// Nesting depth beyond which a format definition is taken as corrupt (PX4 uses 2–3 levels).
const MAX_NESTING: usize = 8;
/// Largest step of a data message's timestamp from the previous one that is plausible, µs
/// (topics are logged in time order within a logger buffer; a value further off is corruption).
const MAX_TIME_STEP_US: u64 = 60_000_000;
/// After this many bytes skipped in a row, the time check is dropped.
const TIME_CHECK_GIVE_UP: u64 = 1 << 16;

/// A primitive ULog field type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Bool,
    Char,
}

impl Prim {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "int8_t" => Self::I8,
            "uint8_t" => Self::U8,
            "int16_t" => Self::I16,
            "uint16_t" => Self::U16,
            "int32_t" => Self::I32,
            "uint32_t" => Self::U32,
            "int64_t" => Self::I64,
            "uint64_t" => Self::U64,
            "float" => Self::F32,
            "double" => Self::F64,
            "bool" => Self::Bool,
            "char" => Self::Char,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 | Self::Bool | Self::Char => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }
}

/// One primitive field of a topic, flattened (`gyro_rad[0]`, `esc[1].esc_rpm`).
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    pub name: String,
    pub prim: Prim,
    pub offset: usize,
}

/// The flattened layout of a topic.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Layout {
    pub fields: Vec<Field>,
    /// Full size of the struct, bytes (a data message may omit trailing padding).
    pub size: usize,
    by_name: HashMap<String, usize>,
}

impl Layout {
    /// Flatten format `name` from the definitions; `None` if a type is unknown or the nesting is
    /// too deep (a corrupt definition).
    fn build(formats: &HashMap<String, String>, name: &str) -> Option<Self> {
        let mut l = Layout::default();
        l.size = flatten(formats, name, "", 0, &mut l.fields, 0)?;
        l.by_name = l
            .fields
            .iter()
            .enumerate()
            .map(|(i, f)| (f.name.clone(), i))
            .collect();
        Some(l)
    }

    pub fn index(&self, field: &str) -> Option<usize> {
        self.by_name.get(field).copied()
    }

    /// Field `i` of `payload` (the data after the message id) as a number; `None` if the payload
    /// is too short (its trailing padding was not logged) or `i` out of range.
    pub fn num(&self, payload: &[u8], i: usize) -> Option<f64> {
        let f = self.fields.get(i)?;
        let b = payload.get(f.offset..f.offset + f.prim.size())?;
        let le2 = || [b[0], b[1]];
        let le4 = || [b[0], b[1], b[2], b[3]];
        let le8 = || [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        Some(match f.prim {
            Prim::I8 => f64::from(b[0] as i8),
            Prim::U8 | Prim::Bool | Prim::Char => f64::from(b[0]),
            Prim::I16 => f64::from(i16::from_le_bytes(le2())),
            Prim::U16 => f64::from(u16::from_le_bytes(le2())),
            Prim::I32 => f64::from(i32::from_le_bytes(le4())),
            Prim::U32 => f64::from(u32::from_le_bytes(le4())),
            Prim::I64 => i64::from_le_bytes(le8()) as f64,
            Prim::U64 => u64::from_le_bytes(le8()) as f64,
            Prim::F32 => f64::from(f32::from_le_bytes(le4())),
            Prim::F64 => f64::from_le_bytes(le8()),
        })
    }
}

/// Append the fields of format `name` at `base` to `out`; returns the struct size.
fn flatten(
    formats: &HashMap<String, String>,
    name: &str,
    prefix: &str,
    base: usize,
    out: &mut Vec<Field>,
    depth: usize,
) -> Option<usize> {
    if depth > MAX_NESTING {
        return None;
    }
    let def = formats.get(name)?;
    let mut at = 0usize;
    for item in def.split(';').filter(|s| !s.is_empty()) {
        let (ty, field) = item.split_once(' ')?;
        let (ty, count, array) = match ty.split_once('[') {
            Some((t, n)) => (t, n.strip_suffix(']')?.parse::<usize>().ok()?, true),
            None => (ty, 1, false),
        };
        if count > usize::from(u16::MAX) {
            return None;
        }
        for k in 0..count {
            let fname = if array {
                format!("{prefix}{field}[{k}]")
            } else {
                format!("{prefix}{field}")
            };
            match Prim::parse(ty) {
                Some(p) => {
                    if !field.starts_with("_padding") {
                        out.push(Field {
                            name: fname,
                            prim: p,
                            offset: base + at,
                        });
                    }
                    at += p.size();
                }
                None => {
                    let inner = format!("{fname}.");
                    at += flatten(formats, ty, &inner, base + at, out, depth + 1)?;
                }
            }
            if at > usize::from(u16::MAX) {
                return None;
            }
        }
    }
    Some(at)
}

/// A subscription (`A` message): one instance of one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Subscription {
    pub msg_id: u16,
    pub multi_id: u8,
    pub topic: String,
    pub layout: Arc<Layout>,
}

/// One data (`D`) message.
#[derive(Debug, Clone)]
pub struct ULogData {
    pub sub: Arc<Subscription>,
    /// The topic's bytes (after the message id).
    pub payload: Vec<u8>,
}

impl ULogData {
    /// `timestamp` (the first field of every topic), µs since boot.
    pub fn timestamp(&self) -> Option<u64> {
        let b = self.payload.get(..8)?;
        let mut w = [0u8; 8];
        w.copy_from_slice(b);
        Some(u64::from_le_bytes(w))
    }

    /// A field by flattened name, as a number.
    pub fn num(&self, field: &str) -> Option<f64> {
        let l = &self.sub.layout;
        l.num(&self.payload, l.index(field)?)
    }
}

/// What the reader saw and skipped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ULogStats {
    /// ULog file format version from the header, when the header was there.
    pub version: Option<u8>,
    /// Messages taken (all types).
    pub messages: u64,
    /// Data messages yielded.
    pub data: u64,
    pub bytes: u64,
    /// Bytes of taken messages (and the file header).
    pub message_bytes: u64,
    pub skipped_bytes: u64,
    pub resyncs: u64,
    /// Data messages of a subscription whose topic layout could not be built.
    pub unusable_subscriptions: u64,
    /// Dropout (`O`) messages and their total duration, ms.
    pub dropouts: u64,
    pub dropout_ms: u64,
    /// The flag bits said data is appended after a gap.
    pub appended_data: bool,
    pub truncated_tail: bool,
    /// Data messages per `topic` (`topic/multi_id` for instances other than 0).
    pub counts: BTreeMap<String, u64>,
    pub first_time_us: Option<u64>,
    pub last_time_us: Option<u64>,
}

/// Streaming ULog reader: an iterator of data messages; info, parameters and log strings are kept.
#[derive(Debug)]
pub struct ULogReader<R> {
    buf: LogBuf<R>,
    started: bool,
    synced: bool,
    formats: HashMap<String, String>,
    subs: HashMap<u16, Arc<Subscription>>,
    /// Appended-data offsets not reached yet, ascending.
    appended: Vec<u64>,
    info: BTreeMap<String, String>,
    params: BTreeMap<String, f64>,
    log_lines: Vec<(u64, u8, String)>,
    /// Bytes skipped since the last message taken.
    skipping: u64,
    last_time_us: Option<u64>,
    stats: ULogStats,
}

/// Log strings kept for `inspect` (the rest are counted).
const MAX_LOG_LINES: usize = 200;

impl<R: Read> ULogReader<R> {
    pub fn new(src: R) -> Self {
        Self {
            buf: LogBuf::new(src),
            started: false,
            synced: true,
            formats: HashMap::new(),
            subs: HashMap::new(),
            appended: Vec::new(),
            info: BTreeMap::new(),
            params: BTreeMap::new(),
            log_lines: Vec::new(),
            skipping: 0,
            last_time_us: None,
            stats: ULogStats::default(),
        }
    }

    pub fn stats(&self) -> &ULogStats {
        &self.stats
    }

    /// `I` info messages (`sys_name`, `ver_sw`, …) as text.
    pub fn info(&self) -> &BTreeMap<String, String> {
        &self.info
    }

    /// Parameters (`P`), the last value of each.
    pub fn params(&self) -> &BTreeMap<String, f64> {
        &self.params
    }

    /// Logged strings (`L`/`C`): (timestamp µs, level, text), the first [`MAX_LOG_LINES`].
    pub fn log_lines(&self) -> &[(u64, u8, String)] {
        &self.log_lines
    }

    pub fn io_error(&self) -> Option<&std::io::Error> {
        self.buf.io_error()
    }

    /// Is a plausible message header (and payload, for the checks that need it) at `at`?
    /// Returns its total length.
    fn plausible_at(&self, b: &[u8], at: usize) -> Option<usize> {
        let h = b.get(at..at + MSG_HEAD)?;
        let size = usize::from(u16::from_le_bytes([h[0], h[1]]));
        let p = b.get(at + MSG_HEAD..at + MSG_HEAD + size);
        let printable = |s: &[u8]| s.iter().all(|c| c.is_ascii_graphic() || *c == b' ');
        let ok = match h[2] {
            b'D' => {
                let id = b
                    .get(at + 3..at + 5)
                    .map(|x| u16::from_le_bytes([x[0], x[1]]));
                let sub = id.and_then(|id| self.subs.get(&id));
                sub.is_some_and(|s| size >= 2 + 8 && size <= 2 + s.layout.size.max(8))
            }
            b'B' => size >= 40,
            b'F' => size >= 3 && p.is_none_or(|p| printable(p) && p.contains(&b':')),
            b'I' | b'P' => size >= 2 && p.is_none_or(|p| usize::from(p[0]) < size && p[0] > 0),
            b'M' | b'Q' => size >= 3 && p.is_none_or(|p| 2 + usize::from(p[1]) <= size && p[1] > 0),
            b'A' => size >= 4 && p.is_none_or(|p| printable(&p[3..])),
            b'R' | b'O' => size == 2,
            b'L' => size >= 9,
            b'C' => size >= 11,
            b'S' => size == 8 && p.is_none_or(|p| p == SYNC_MAGIC),
            _ => false,
        };
        ok.then_some(MSG_HEAD + size)
    }

    /// Plausible header at `at` (or the data ends exactly there).
    fn header_or_end(&self, b: &[u8], at: usize) -> bool {
        if at == b.len() {
            return self.buf.at_eof();
        }
        self.plausible_at(b, at).is_some()
    }

    /// Timestamp of a complete data message at `at` (its first field, after the message id).
    fn data_time_at(&self, b: &[u8], at: usize) -> Option<u64> {
        if b.get(at + 2) != Some(&b'D') {
            return None;
        }
        let t = b.get(at + 5..at + 13)?;
        let mut w = [0u8; 8];
        w.copy_from_slice(t);
        Some(u64::from_le_bytes(w))
    }

    /// Is a data timestamp plausible after the last one taken?
    fn time_ok(&self, t: Option<u64>) -> bool {
        match (t, self.last_time_us) {
            (Some(t), Some(last)) if self.skipping < TIME_CHECK_GIVE_UP => {
                t.abs_diff(last) <= MAX_TIME_STEP_US
            }
            _ => true,
        }
    }

    /// A data message with a plausible timestamp that is followed by another plausible header
    /// (or the end) starts at `at`. Other types do not count: their checks are loose (text,
    /// parameters), and bytes inside a real message read as such headers too often.
    fn chained_at(&self, b: &[u8], at: usize) -> bool {
        match self.plausible_at(b, at) {
            Some(len) if at + len <= b.len() => {
                let t = self.data_time_at(b, at);
                t.is_some() && self.time_ok(t) && self.header_or_end(b, at + len)
            }
            _ => false,
        }
    }

    fn skip(&mut self, n: usize) {
        if self.synced && n > 0 {
            self.synced = false;
            self.stats.resyncs += 1;
            tracing::debug!("ulog: lost sync at byte {}", self.buf.offset());
        }
        self.buf.advance(n);
        self.skipping += n as u64;
        self.stats.skipped_bytes += n as u64;
    }

    /// The file header, if the file starts with one.
    fn header(&mut self) {
        self.started = true;
        if self.buf.fill(HEADER_LEN) >= HEADER_LEN && self.buf.rest()[..7] == MAGIC {
            self.stats.version = Some(self.buf.rest()[7]);
            self.buf.advance(HEADER_LEN);
            self.stats.message_bytes += HEADER_LEN as u64;
        }
    }

    /// Act on a non-data message.
    fn on_message(&mut self, kind: u8, p: &[u8]) {
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        match kind {
            b'B' => {
                let offsets: Vec<u64> = (0..3)
                    .filter_map(|k| {
                        let s = p.get(16 + 8 * k..24 + 8 * k)?;
                        let mut w = [0u8; 8];
                        w.copy_from_slice(s);
                        Some(u64::from_le_bytes(w))
                    })
                    .filter(|o| *o > self.buf.offset())
                    .collect();
                // Incompatible flag bit 0: DATA_APPENDED.
                self.stats.appended_data = p.get(8).is_some_and(|b| b & 1 == 1);
                if self.stats.appended_data {
                    self.appended = offsets;
                    self.appended.sort_unstable();
                }
            }
            b'F' => {
                if let Some(colon) = p.iter().position(|&c| c == b':') {
                    let name = text(&p[..colon]);
                    self.formats.insert(name, text(&p[colon + 1..]));
                }
            }
            b'A' => {
                let multi_id = p[0];
                let msg_id = u16::from_le_bytes([p[1], p[2]]);
                let topic = text(&p[3..]);
                match Layout::build(&self.formats, &topic) {
                    Some(layout) => {
                        let sub = Subscription {
                            msg_id,
                            multi_id,
                            topic,
                            layout: Arc::new(layout),
                        };
                        self.subs.insert(msg_id, Arc::new(sub));
                    }
                    None => {
                        self.stats.unusable_subscriptions += 1;
                        tracing::warn!("ulog: no usable format for topic {topic}");
                    }
                }
            }
            b'R' => {
                self.subs.remove(&u16::from_le_bytes([p[0], p[1]]));
            }
            b'I' | b'P' => {
                let n = usize::from(p[0]);
                let key = text(&p[1..1 + n]);
                let value = &p[1 + n..];
                let (ty, name) = key.split_once(' ').unwrap_or(("", key.as_str()));
                if kind == b'P' {
                    let v = match (ty, value.len()) {
                        ("float", 4) => Some(f64::from(f32::from_le_bytes([
                            value[0], value[1], value[2], value[3],
                        ]))),
                        ("int32_t", 4) => Some(f64::from(i32::from_le_bytes([
                            value[0], value[1], value[2], value[3],
                        ]))),
                        _ => None,
                    };
                    if let Some(v) = v {
                        self.params.insert(name.to_owned(), v);
                    }
                } else if ty.starts_with("char[") {
                    self.info.insert(name.to_owned(), text(value));
                }
            }
            b'L' | b'C' => {
                let (level, at) = (p[0], if kind == b'C' { 3 } else { 1 });
                if self.log_lines.len() < MAX_LOG_LINES {
                    let mut w = [0u8; 8];
                    w.copy_from_slice(&p[at..at + 8]);
                    let msg = text(&p[at + 8..]);
                    self.log_lines.push((u64::from_le_bytes(w), level, msg));
                }
            }
            b'O' => {
                self.stats.dropouts += 1;
                self.stats.dropout_ms += u64::from(u16::from_le_bytes([p[0], p[1]]));
            }
            _ => {}
        }
    }
}

impl<R: Read> Iterator for ULogReader<R> {
    type Item = ULogData;

    fn next(&mut self) -> Option<ULogData> {
        if !self.started {
            self.header();
        }
        loop {
            // A message, and room to look for a message (and the one after it) inside it.
            let avail = self.buf.fill(2 * MAX_MSG);
            self.stats.bytes = self.buf.bytes_read();
            if avail == 0 {
                return None;
            }
            let b = self.buf.rest();
            let Some(len) = self.plausible_at(b, 0) else {
                if avail < MSG_HEAD && self.buf.at_eof() {
                    self.stats.truncated_tail |= self.synced;
                    self.skip(avail);
                    return None;
                }
                self.skip(1);
                continue;
            };
            if len > avail {
                self.stats.truncated_tail |= self.synced;
                self.skip(1);
                continue;
            }
            // Appended data: the main section ends at the first offset a message would cross.
            let here = self.buf.offset();
            if let Some(&next) = self.appended.first() {
                if here + len as u64 > next {
                    self.appended.remove(0);
                    let gap = (next.saturating_sub(here) as usize).min(avail);
                    self.skip(gap);
                    self.synced = true;
                    continue;
                }
            }
            // Nothing that is itself a chained message may start inside it (a message whose size
            // happens to reach a header across a deletion would swallow real messages).
            let inside = (MSG_HEAD..len).any(|at| self.chained_at(b, at));
            let ok = (self.synced || self.header_or_end(b, len))
                && self.time_ok(self.data_time_at(b, 0))
                && !inside;
            if !ok {
                self.skip(1);
                continue;
            }
            let kind = b[2];
            let payload = b[MSG_HEAD..len].to_vec();
            self.buf.advance(len);
            self.synced = true;
            self.skipping = 0;
            self.stats.messages += 1;
            self.stats.message_bytes += len as u64;
            if kind != b'D' {
                self.on_message(kind, &payload);
                continue;
            }
            let id = u16::from_le_bytes([payload[0], payload[1]]);
            let Some(sub) = self.subs.get(&id).cloned() else {
                continue;
            };
            let d = ULogData {
                sub,
                payload: payload[2..].to_vec(),
            };
            self.stats.data += 1;
            let key = if d.sub.multi_id == 0 {
                d.sub.topic.clone()
            } else {
                format!("{}/{}", d.sub.topic, d.sub.multi_id)
            };
            *self.stats.counts.entry(key).or_insert(0) += 1;
            if let Some(t) = d.timestamp() {
                self.last_time_us = Some(t);
                self.stats.first_time_us = Some(self.stats.first_time_us.map_or(t, |f| f.min(t)));
                self.stats.last_time_us = Some(self.stats.last_time_us.map_or(t, |l| l.max(t)));
            }
            return Some(d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(kind: u8, payload: &[u8]) -> Vec<u8> {
        let mut m = (payload.len() as u16).to_le_bytes().to_vec();
        m.push(kind);
        m.extend_from_slice(payload);
        m
    }

    /// A header, a nested format, a subscription and two data messages.
    fn tiny() -> Vec<u8> {
        let mut f = MAGIC.to_vec();
        f.push(1);
        f.extend_from_slice(&0u64.to_le_bytes());
        f.extend(msg(b'F', b"vec:float[3] v;"));
        f.extend(msg(
            b'F',
            b"topic:uint64_t timestamp;vec a;uint8_t k;uint8_t[3] _padding0;",
        ));
        f.extend(msg(b'A', &[0, 7, 0, b't', b'o', b'p', b'i', b'c']));
        for t in [1000u64, 2000] {
            let mut d = vec![7, 0];
            d.extend_from_slice(&t.to_le_bytes());
            for v in [1.0f32, 2.0, 3.0] {
                d.extend_from_slice(&v.to_le_bytes());
            }
            d.push(9);
            f.extend(msg(b'D', &d));
        }
        f
    }

    #[test]
    fn nested_arrays_and_missing_trailing_padding() {
        let bytes = tiny();
        let mut r = ULogReader::new(bytes.as_slice());
        let d: Vec<_> = r.by_ref().collect();
        assert_eq!(d.len(), 2);
        assert_eq!(d[1].timestamp(), Some(2000));
        assert_eq!(d[0].num("a.v[2]"), Some(3.0));
        assert_eq!(d[0].num("k"), Some(9.0));
        assert_eq!(d[0].sub.layout.size, 8 + 12 + 1 + 3);
        let s = r.stats();
        assert_eq!(s.skipped_bytes, 0);
        assert_eq!(s.message_bytes, bytes.len() as u64);
    }
}
