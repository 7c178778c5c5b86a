//! ArduPilot DataFlash (`.BIN`) record reader.
//!
//! The format (ArduPilot `libraries/AP_Logger/LogStructure.h`): a sequence of records, each
//! `0xA3 0x95 <type>` followed by that type's fixed-size payload, little-endian. Type 128 is FMT
//! (`BBnNZ`: type, total length incl. the 3 header bytes, 4-char name, 16-char format string,
//! 64-char comma-separated column names) and describes every other type; FMTU (type, unit ids,
//! multiplier ids), UNIT (id, label) and MULT (id, multiplier) give each column's unit.
//!
//! Guarantees of [`DataFlashReader`] (the same as the tlog reader's, for a format without
//! checksums):
//! - never panics, whatever the bytes;
//! - a record is yielded only when its header names a type with a valid FMT, its `TimeUS` is
//!   within a minute of the previous record's, no other record (a header with a plausible
//!   `TimeUS` whose record is followed by another header) starts inside it, and either the next
//!   record header follows it, or the file ends there, or records have followed each other
//!   without a gap up to it;
//! - FMT records are checked (known format characters, length equal to the sum of their sizes,
//!   one column per character, an alphanumeric name) before they define a type;
//! - after corrupt or truncated data it scans forward byte by byte for the next header followed
//!   by another header; what it skipped is counted in [`DfStats`], and
//!   `bytes == record_bytes + skipped_bytes` once it has ended.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::sync::Arc;

use crate::link::logbuf::LogBuf;

/// Record header bytes.
pub const HEAD: [u8; 2] = [0xA3, 0x95];
/// The FMT record's type id and total length (3 + 1 + 1 + 4 + 16 + 64).
const FMT_TYPE: u8 = 128;
const FMT_LEN: usize = 89;
/// Largest record: the header byte `Length` is a u8.
const MAX_LEN: usize = 255;
/// Largest step of `TimeUS` from the previous record that is plausible, µs. Records are logged
/// roughly in time order (IMU batches lag by well under a second); a value further off is
/// corruption (a header joined to another record's bytes).
const MAX_TIME_STEP_US: u64 = 60_000_000;
/// After this many bytes skipped in a row, the time check is dropped (the previous time may
/// itself have been a lucky corruption).
const TIME_CHECK_GIVE_UP: u64 = 1 << 16;

/// Size of one DataFlash format character (LogStructure.h "Format characters"), `None` if unknown.
fn char_size(c: u8) -> Option<usize> {
    Some(match c {
        b'b' | b'B' | b'M' => 1,
        b'h' | b'H' | b'c' | b'C' => 2,
        b'i' | b'I' | b'f' | b'e' | b'E' | b'L' | b'n' => 4,
        b'd' | b'q' | b'Q' => 8,
        b'N' => 16,
        b'Z' | b'a' => 64,
        _ => return None,
    })
}

/// One message type as its FMT record describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Format {
    pub type_id: u8,
    pub name: String,
    /// Format characters, one per column.
    pub format: Vec<u8>,
    pub columns: Vec<String>,
    /// Total record length including the 3 header bytes.
    pub len: usize,
    /// Byte offset of each column in the payload (after the header).
    offsets: Vec<usize>,
    /// Column of `TimeUS` (a `Q`), when the type has one.
    time_idx: Option<usize>,
}

impl Format {
    /// Parse and check an FMT payload (86 bytes after the header).
    fn parse(p: &[u8]) -> Option<Self> {
        if p.len() < FMT_LEN - 3 {
            return None;
        }
        let type_id = p[0];
        let len = usize::from(p[1]);
        let name = cstr(&p[2..6])?;
        let format = cstr(&p[6..22])?.into_bytes();
        let columns: Vec<String> = cstr(&p[22..86])?.split(',').map(str::to_owned).collect();
        let name_ok = !name.is_empty() && name.bytes().all(|c| c.is_ascii_alphanumeric());
        if !name_ok || format.is_empty() || columns.len() != format.len() {
            return None;
        }
        let mut offsets = Vec::with_capacity(format.len());
        let mut at = 0usize;
        for &c in &format {
            offsets.push(at);
            at += char_size(c)?;
        }
        if at + 3 != len || columns.iter().any(|c| c.is_empty()) {
            return None;
        }
        let time_idx = columns
            .iter()
            .position(|c| c == "TimeUS")
            .filter(|&i| format[i] == b'Q');
        Some(Self {
            type_id,
            name,
            format,
            columns,
            len,
            offsets,
            time_idx,
        })
    }

    /// The FMT record's own definition (it is needed to read the first FMT).
    fn fmt() -> Self {
        let mut f = Self {
            type_id: FMT_TYPE,
            name: "FMT".into(),
            format: b"BBnNZ".to_vec(),
            columns: ["Type", "Length", "Name", "Format", "Columns"]
                .map(String::from)
                .to_vec(),
            len: FMT_LEN,
            offsets: vec![0, 1, 2, 6, 22],
            time_idx: None,
        };
        f.offsets.truncate(f.format.len());
        f
    }

    /// `TimeUS` of a payload, when the type has it.
    pub fn time_us(&self, payload: &[u8]) -> Option<u64> {
        self.uint(payload, self.time_idx?)
    }

    /// Index of a column by name.
    pub fn index(&self, column: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == column)
    }

    /// Column `i` of `payload` as a number, with the format character's own scaling (`c`/`C`/`e`/`E`
    /// ×0.01, `L` ×1e-7: degrees); `None` for text columns or a short payload.
    pub fn num(&self, payload: &[u8], i: usize) -> Option<f64> {
        let c = *self.format.get(i)?;
        let at = *self.offsets.get(i)?;
        let b = payload.get(at..at + char_size(c)?)?;
        let le2 = || [b[0], b[1]];
        let le4 = || [b[0], b[1], b[2], b[3]];
        let le8 = || [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        Some(match c {
            b'b' => f64::from(b[0] as i8),
            b'B' | b'M' => f64::from(b[0]),
            b'h' => f64::from(i16::from_le_bytes(le2())),
            b'H' => f64::from(u16::from_le_bytes(le2())),
            b'c' => f64::from(i16::from_le_bytes(le2())) * 0.01,
            b'C' => f64::from(u16::from_le_bytes(le2())) * 0.01,
            b'i' => f64::from(i32::from_le_bytes(le4())),
            b'I' => f64::from(u32::from_le_bytes(le4())),
            b'e' => f64::from(i32::from_le_bytes(le4())) * 0.01,
            b'E' => f64::from(u32::from_le_bytes(le4())) * 0.01,
            b'L' => f64::from(i32::from_le_bytes(le4())) * 1e-7,
            b'f' => f64::from(f32::from_le_bytes(le4())),
            b'd' => f64::from_le_bytes(le8()),
            b'q' => i64::from_le_bytes(le8()) as f64,
            b'Q' => u64::from_le_bytes(le8()) as f64,
            _ => return None,
        })
    }

    /// Column `i` as an exact unsigned integer (`TimeUS` is `Q`: f64 would round above 2⁵³ µs).
    pub fn uint(&self, payload: &[u8], i: usize) -> Option<u64> {
        let c = *self.format.get(i)?;
        let at = *self.offsets.get(i)?;
        let b = payload.get(at..at + char_size(c)?)?;
        let mut w = [0u8; 8];
        match c {
            b'Q' | b'q' | b'I' | b'H' | b'B' | b'M' => {
                w[..b.len()].copy_from_slice(b);
                Some(u64::from_le_bytes(w))
            }
            _ => self.num(payload, i).filter(|v| *v >= 0.0).map(|v| v as u64),
        }
    }

    /// Column `i` as text (`n`/`N`/`Z`), NUL-trimmed.
    pub fn text(&self, payload: &[u8], i: usize) -> Option<String> {
        let c = *self.format.get(i)?;
        if !matches!(c, b'n' | b'N' | b'Z') {
            return None;
        }
        let at = *self.offsets.get(i)?;
        let b = payload.get(at..at + char_size(c)?)?;
        let end = b.iter().position(|&x| x == 0).unwrap_or(b.len());
        Some(String::from_utf8_lossy(&b[..end]).into_owned())
    }
}

/// NUL-terminated (or full-width) ASCII text; `None` if not printable.
fn cstr(b: &[u8]) -> Option<String> {
    let end = b.iter().position(|&x| x == 0).unwrap_or(b.len());
    let s = &b[..end];
    s.iter()
        .all(|c| c.is_ascii_graphic() || *c == b' ')
        .then(|| String::from_utf8_lossy(s).into_owned())
}

/// One record: its format and its payload (the bytes after the 3-byte header).
#[derive(Debug, Clone)]
pub struct DfRecord {
    pub format: Arc<Format>,
    pub payload: Vec<u8>,
    /// Absolute file offset of the record's header.
    pub offset: u64,
}

impl DfRecord {
    pub fn name(&self) -> &str {
        &self.format.name
    }

    /// A column by name as a number (see [`Format::num`]).
    pub fn num(&self, column: &str) -> Option<f64> {
        self.format.num(&self.payload, self.format.index(column)?)
    }

    /// `TimeUS`, µs since boot, when the type has it.
    pub fn time_us(&self) -> Option<u64> {
        self.format.time_us(&self.payload)
    }
}

/// A column's unit and multiplier from FMTU/UNIT/MULT.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Units {
    /// Per type id: unit-id and multiplier-id characters, one per column.
    pub per_type: HashMap<u8, (String, String)>,
    pub labels: HashMap<char, String>,
    pub multipliers: HashMap<char, f64>,
}

impl Units {
    /// (unit label, multiplier) of column `i` of type `type_id`, when described.
    pub fn of(&self, type_id: u8, i: usize) -> (Option<&str>, Option<f64>) {
        let Some((u, m)) = self.per_type.get(&type_id) else {
            return (None, None);
        };
        let unit = u
            .chars()
            .nth(i)
            .and_then(|c| self.labels.get(&c))
            .map(String::as_str);
        let mult = m
            .chars()
            .nth(i)
            .and_then(|c| self.multipliers.get(&c))
            .copied();
        (unit, mult)
    }
}

/// What the reader saw and skipped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DfStats {
    /// Records yielded (FMT included).
    pub records: u64,
    /// Bytes consumed from the source.
    pub bytes: u64,
    /// Bytes of yielded records.
    pub record_bytes: u64,
    /// Bytes that belonged to no yielded record.
    pub skipped_bytes: u64,
    /// Times the reader lost the record sequence and scanned for the next record.
    pub resyncs: u64,
    /// FMT records that failed their checks (not used).
    pub bad_formats: u64,
    /// The source ended inside a record.
    pub truncated_tail: bool,
    /// Records per type name.
    pub counts: BTreeMap<String, u64>,
    /// First and last `TimeUS` seen, µs since boot.
    pub first_time_us: Option<u64>,
    pub last_time_us: Option<u64>,
}

/// Streaming DataFlash reader: an iterator of [`DfRecord`]s with running [`DfStats`].
#[derive(Debug)]
pub struct DataFlashReader<R> {
    buf: LogBuf<R>,
    formats: Vec<Option<Arc<Format>>>,
    units: Units,
    synced: bool,
    /// Bytes skipped since the last yielded record.
    skipping: u64,
    last_time_us: Option<u64>,
    stats: DfStats,
}

impl<R: Read> DataFlashReader<R> {
    pub fn new(src: R) -> Self {
        let mut formats = vec![None; 256];
        formats[usize::from(FMT_TYPE)] = Some(Arc::new(Format::fmt()));
        Self {
            buf: LogBuf::new(src),
            formats,
            units: Units::default(),
            synced: true,
            skipping: 0,
            last_time_us: None,
            stats: DfStats::default(),
        }
    }

    /// Counters so far (final once the iterator returned `None`).
    pub fn stats(&self) -> &DfStats {
        &self.stats
    }

    /// Units and multipliers from the FMTU/UNIT/MULT records read so far.
    pub fn units(&self) -> &Units {
        &self.units
    }

    /// Every type defined so far.
    pub fn formats(&self) -> impl Iterator<Item = &Format> {
        self.formats.iter().flatten().map(|f| f.as_ref())
    }

    pub fn io_error(&self) -> Option<&std::io::Error> {
        self.buf.io_error()
    }

    /// The format of the record whose header starts at `at` in the window, if its type is known.
    fn format_at(&self, b: &[u8], at: usize) -> Option<&Format> {
        let h = b.get(at..at + 3)?;
        if h[..2] != HEAD {
            return None;
        }
        self.formats[usize::from(h[2])].as_deref()
    }

    /// Length of the record whose header starts at `at` in the window, if its type is known.
    fn len_at(&self, b: &[u8], at: usize) -> Option<usize> {
        self.format_at(b, at).map(|f| f.len)
    }

    /// `TimeUS` of the (complete) record at `at`, if it has one.
    fn time_at(&self, b: &[u8], at: usize) -> Option<u64> {
        let f = self.format_at(b, at)?;
        f.time_us(b.get(at + 3..at + f.len)?)
    }

    /// Is a record time plausible after the last yielded one?
    fn time_ok(&self, t: Option<u64>) -> bool {
        match (t, self.last_time_us) {
            (Some(t), Some(last)) if self.skipping < TIME_CHECK_GIVE_UP => {
                t.abs_diff(last) <= MAX_TIME_STEP_US
            }
            _ => true,
        }
    }

    /// Does a header of a known type (or the type `defines`, an FMT's) start at `at`, or does the
    /// data end exactly there?
    fn header_or_end(&self, b: &[u8], at: usize, defines: Option<u8>) -> bool {
        if at == b.len() {
            return self.buf.at_eof();
        }
        match b.get(at..at + 3) {
            Some(h) => {
                h[..2] == HEAD
                    && (self.formats[usize::from(h[2])].is_some() || Some(h[2]) == defines)
            }
            None => false,
        }
    }

    /// A record that is followed by another header (or the end) starts at `at`, with a plausible
    /// `TimeUS`; a type without `TimeUS` (its bytes cannot be checked, and a float inside a real
    /// record reads as such a header now and then) must be followed by two chained records.
    fn chained_at(&self, b: &[u8], at: usize) -> bool {
        let Some(len) = self.len_at(b, at) else {
            return false;
        };
        if at + len > b.len() {
            return false;
        }
        let t = self.time_at(b, at);
        let defines = (b[at + 2] == FMT_TYPE).then(|| b[at + 3]);
        if !self.time_ok(t) || !self.header_or_end(b, at + len, defines) {
            return false;
        }
        let next = at + len;
        t.is_some()
            || (next == b.len() && self.buf.at_eof())
            || self
                .len_at(b, next)
                .is_some_and(|l| next + l <= b.len() && self.header_or_end(b, next + l, None))
    }

    fn skip_byte(&mut self) {
        if self.synced {
            self.synced = false;
            self.stats.resyncs += 1;
            tracing::debug!("dataflash: lost sync at byte {}", self.buf.offset());
        }
        self.buf.advance(1);
        self.skipping += 1;
        self.stats.skipped_bytes += 1;
    }

    fn on_format_record(&mut self, payload: &[u8]) {
        match Format::parse(payload) {
            Some(f) if f.type_id != FMT_TYPE => {
                let slot = &mut self.formats[usize::from(f.type_id)];
                if slot.as_deref() != Some(&f) {
                    *slot = Some(Arc::new(f));
                }
            }
            Some(_) => {}
            None => self.stats.bad_formats += 1,
        }
    }

    /// FMTU / UNIT / MULT: the units of the columns.
    fn on_unit_record(&mut self, rec: &DfRecord) {
        let f = &rec.format;
        let p = &rec.payload;
        match f.name.as_str() {
            "FMTU" => {
                let t = f.index("FmtType").and_then(|i| f.num(p, i));
                let u = f.index("UnitIds").and_then(|i| f.text(p, i));
                let m = f.index("MultIds").and_then(|i| f.text(p, i));
                if let (Some(t), Some(u), Some(m)) = (t, u, m) {
                    self.units.per_type.insert(t as u8, (u, m));
                }
            }
            "UNIT" => {
                let id = f.index("Id").and_then(|i| f.num(p, i));
                let label = f.index("Label").and_then(|i| f.text(p, i));
                if let (Some(id), Some(l)) = (id, label) {
                    self.units.labels.insert(char::from(id as u8), l);
                }
            }
            "MULT" => {
                let id = f.index("Id").and_then(|i| f.num(p, i));
                let m = f.index("Mult").and_then(|i| f.num(p, i));
                if let (Some(id), Some(m)) = (id, m) {
                    self.units.multipliers.insert(char::from(id as u8), m);
                }
            }
            _ => {}
        }
    }
}

impl<R: Read> Iterator for DataFlashReader<R> {
    type Item = DfRecord;

    fn next(&mut self) -> Option<DfRecord> {
        loop {
            // A record, and room to look for a record (and the two after it) starting inside it.
            let avail = self.buf.fill(3 * MAX_LEN + 3);
            self.stats.bytes = self.buf.bytes_read();
            if avail == 0 {
                return None;
            }
            let b = self.buf.rest();
            let Some(len) = self.len_at(b, 0) else {
                if avail < 3 && self.buf.at_eof() {
                    self.stats.truncated_tail |= self.synced;
                    self.stats.skipped_bytes += avail as u64;
                    self.buf.advance(avail);
                    return None;
                }
                self.skip_byte();
                continue;
            };
            if len > avail {
                // Cut off at the end of the file (or a corrupt type): scan on.
                self.stats.truncated_tail |= self.synced;
                self.skip_byte();
                continue;
            }
            let defines = (b[2] == FMT_TYPE).then(|| b[3]);
            // Nothing that is itself a chained record may start inside it (a record whose length
            // happens to reach the next header across a deletion would swallow real records).
            // Not inside its own header: IMU's type id is 0xA3, so `A3 95 A3 95` is common.
            let inside = (3..len).any(|at| b[at] == HEAD[0] && self.chained_at(b, at));
            let ok = (self.synced || self.header_or_end(b, len, defines))
                && self.time_ok(self.time_at(b, 0))
                && !inside;
            if !ok {
                self.skip_byte();
                continue;
            }
            let type_id = b[2];
            let payload = b[3..len].to_vec();
            let offset = self.buf.offset();
            self.buf.advance(len);
            self.synced = true;
            self.skipping = 0;
            self.stats.records += 1;
            self.stats.record_bytes += len as u64;
            if type_id == FMT_TYPE {
                self.on_format_record(&payload);
            }
            let Some(format) = self.formats[usize::from(type_id)].clone() else {
                continue;
            };
            let rec = DfRecord {
                format,
                payload,
                offset,
            };
            if matches!(rec.name(), "FMTU" | "UNIT" | "MULT") {
                self.on_unit_record(&rec);
            }
            match self.stats.counts.get_mut(rec.name()) {
                Some(c) => *c += 1,
                None => {
                    self.stats.counts.insert(rec.name().to_owned(), 1);
                }
            }
            if let Some(t) = rec.time_us() {
                self.last_time_us = Some(t);
                self.stats.first_time_us.get_or_insert(t);
                self.stats.last_time_us = Some(t);
            }
            return Some(rec);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt_record(type_id: u8, name: &str, format: &str, cols: &str) -> Vec<u8> {
        let len: usize = 3 + format
            .bytes()
            .map(|c| char_size(c).unwrap_or(0))
            .sum::<usize>();
        let mut r = vec![0xA3, 0x95, FMT_TYPE, type_id, len as u8];
        let mut put = |s: &str, n: usize| {
            let mut f = s.as_bytes().to_vec();
            f.resize(n, 0);
            r.extend_from_slice(&f);
        };
        put(name, 4);
        put(format, 16);
        put(cols, 64);
        r
    }

    #[test]
    fn reads_formats_and_typed_columns() {
        let mut bytes = fmt_record(200, "TST", "QcLf", "TimeUS,Ang,Lat,F");
        bytes.extend_from_slice(&[0xA3, 0x95, 200]);
        bytes.extend_from_slice(&123_456_789u64.to_le_bytes());
        bytes.extend_from_slice(&(-4500i16).to_le_bytes());
        bytes.extend_from_slice(&(-353_632_621i32).to_le_bytes());
        bytes.extend_from_slice(&1.5f32.to_le_bytes());
        let mut r = DataFlashReader::new(bytes.as_slice());
        let recs: Vec<_> = r.by_ref().collect();
        assert_eq!(recs.len(), 2);
        let t = &recs[1];
        assert_eq!(t.name(), "TST");
        assert_eq!(t.time_us(), Some(123_456_789));
        assert!((t.num("Ang").unwrap_or(0.0) + 45.0).abs() < 1e-12);
        assert!((t.num("Lat").unwrap_or(0.0) + 35.363_262_1).abs() < 1e-12);
        assert_eq!(t.num("F"), Some(1.5));
        assert_eq!(r.stats().skipped_bytes, 0);
    }

    #[test]
    fn bad_format_is_refused() {
        // Length byte disagrees with the format string.
        let mut bytes = fmt_record(201, "BAD", "Qf", "TimeUS,F");
        bytes[4] = 40;
        let mut r = DataFlashReader::new(bytes.as_slice());
        assert_eq!(r.by_ref().count(), 1);
        assert_eq!(r.stats().bad_formats, 1);
        assert!(r.formats().all(|f| f.name != "BAD"));
    }
}
