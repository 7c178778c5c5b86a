//! `.tlog` reading and writing.
//!
//! A tlog is a plain sequence of records, each an 8-byte big-endian receive time (µs since the Unix
//! epoch) followed by one MAVLink 1 or MAVLink 2 frame (see [`super::frame`]). rust-mavlink's `file:`
//! connection drops those stamps; this reader keeps them.
//!
//! Guarantees of [`TlogReader`]:
//! - never panics, whatever the bytes;
//! - every frame it yields had a valid magic, length, CRC (with CRC_EXTRA) and a plausible timestamp
//!   (between 2000 and 2100, and within a day of the previous record unless that record and the
//!   next both check out — a log appended across recording sessions);
//! - after corrupt or truncated data it scans forward byte by byte to the next plausible
//!   timestamp + magic + valid CRC and carries on; what it skipped is counted in [`ReadStats`];
//! - frames with a message id outside the `ardupilotmega` dialect are stepped over whole when the
//!   record after them also looks right, and counted per id (PX4's ids 8, 380, 410, 411, 436, unknown
//!   to pymavlink, are in this crate's newer dialect and decode);
//! - an I/O error other than end-of-file ends the iteration and is kept for [`TlogReader::io_error`];
//! - with [`TlogReader::only`], frames whose message id the caller does not want are stepped over
//!   by their length — no checksum, no decode — while the stream is in sync and the next record
//!   checks out (stamp + magic, or the end of the data); otherwise they are checked as usual.
//!   Wanted frames are always checked, so a corrupt frame still never comes out;
//! - two readers of the same file may share their checksums ([`TlogReader::publish_checks`],
//!   [`TlogReader::trust_checks`]): one that runs ahead and checks every frame of some ids
//!   publishes how far it has read without ever losing the record sequence; the other takes a
//!   frame of those ids below that mark as checked. While neither has lost the sequence since
//!   the start, both have split the same bytes into the same records (the split depends on
//!   nothing but the bytes), so the frame at that place is the one the first reader checked.
//!   Either reader losing the sequence ends the sharing for good: from there each checks alone.
//!
//! [`TlogReader::next_record`] lends each record from the reader's buffer (no allocation per
//! frame); the `Iterator` impl copies it into an owned [`TlogFrame`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};

use super::frame::{self, FrameError, MAGIC_V1, MAGIC_V2, MAX_FRAME_LEN};
use super::logbuf::read_into;

/// Length of the receive-time stamp in front of each frame.
const STAMP_LEN: usize = 8;
/// 2000-01-01T00:00:00Z in µs since the Unix epoch: older stamps are taken as corruption.
const MIN_PLAUSIBLE_US: u64 = 946_684_800_000_000;
/// 2100-01-01T00:00:00Z in µs since the Unix epoch: later stamps are taken as corruption.
const MAX_PLAUSIBLE_US: u64 = 4_102_444_800_000_000;
/// Largest step between consecutive records' stamps that still counts as plausible (1 day).
const MAX_STAMP_STEP_US: u64 = 86_400_000_000;
/// After this many bytes skipped in a row, the "within a day of the previous stamp" rule is dropped
/// (the previous stamp may itself have been a lucky corruption).
const RELATIVE_CHECK_GIVE_UP: u64 = 1 << 16;
/// Size of the reader's window: reads go into its free end, so each read brings up to this
/// much less the few unread bytes kept.
const WINDOW: usize = 1 << 17;
/// Bytes wanted in the buffer before parsing a record: a stamp, the largest frame, and the next
/// record's stamp + magic (looked at to accept frames with unknown message ids).
const LOOKAHEAD: usize = STAMP_LEN + MAX_FRAME_LEN + STAMP_LEN + 1;

/// One record of a tlog.
#[derive(Debug, Clone)]
pub struct TlogFrame {
    /// Receive time, µs since the Unix epoch (the recorder's clock).
    pub rx_us: u64,
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub msg: MavMessage,
    /// The exact frame bytes (magic to CRC, plus signature when signed).
    pub raw: Vec<u8>,
}

/// What the reader saw and skipped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Frames yielded (valid CRC, decoded).
    pub frames: u64,
    /// Of those, MAVLink 1 frames.
    pub v1_frames: u64,
    /// Of those, signed MAVLink 2 frames.
    pub signed_frames: u64,
    /// Bytes consumed from the source.
    pub bytes: u64,
    /// Bytes of accepted records (stamp + frame): yielded, unknown-id and undecodable ones.
    pub record_bytes: u64,
    /// Bytes that belonged to no accepted record (corruption, garbage, a cut-off last record).
    /// Once the iterator has ended, `bytes == record_bytes + skipped_bytes`.
    pub skipped_bytes: u64,
    /// Records at an expected position whose frame failed its checksum.
    pub crc_errors: u64,
    /// Times the reader lost the record sequence and had to scan for the next record.
    pub resyncs: u64,
    /// Well-formed frames with a message id outside the dialect (stepped over, not corruption).
    pub unknown_ids: u64,
    /// The same, per message id.
    pub unknown_id_counts: BTreeMap<u32, u64>,
    /// Frames with a valid checksum whose payload did not decode (e.g. an enum out of range).
    pub undecodable: u64,
    /// Frames of unwanted message ids stepped over by their length, unchecked
    /// ([`TlogReader::only`]); not in `frames`.
    pub stepped_over: u64,
    /// Of `frames`, those whose checksum another reader of the same file had checked
    /// ([`TlogReader::trust_checks`]).
    pub checked_elsewhere: u64,
    /// The source ended in the middle of a record.
    pub truncated_tail: bool,
    /// Receive time of the first and last yielded frame, µs since the Unix epoch.
    pub first_rx_us: Option<u64>,
    pub last_rx_us: Option<u64>,
}

/// Errors opening a tlog.
#[derive(Debug, thiserror::Error)]
pub enum TlogError {
    #[error("cannot open {path}: {source}")]
    Open { path: PathBuf, source: io::Error },
}

/// One record lent by [`TlogReader::next_record`]: valid until the next call.
#[derive(Debug, Clone, Copy)]
pub struct TlogRecord<'a> {
    /// Receive time, µs since the Unix epoch (the recorder's clock).
    pub rx_us: u64,
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub msg: &'a MavMessage,
    /// The exact frame bytes (magic to CRC, plus signature when signed).
    pub raw: &'a [u8],
}

/// Streaming tlog reader: an iterator of [`TlogFrame`]s with running [`ReadStats`].
#[derive(Debug)]
pub struct TlogReader<R> {
    src: R,
    /// The read window, allocated and zeroed once; `buf[pos..end]` is the data not yet parsed.
    buf: Box<[u8]>,
    pos: usize,
    end: usize,
    eof: bool,
    /// True while records follow each other without a gap.
    synced: bool,
    /// Bytes skipped since the last accepted record.
    skipping: u64,
    prev_rx_us: Option<u64>,
    stats: ReadStats,
    io_error: Option<io::Error>,
    /// Message ids worth checking and decoding; `None` = every frame.
    wanted: Option<Wanted>,
    /// The last yielded frame's message (lent by `next_record`), decoded in place
    /// ([`super::parse_in_place`]); after a payload that did not decode it is stale, and not
    /// lent.
    msg: MavMessage,
    /// Checksums shared with another reader of the same file.
    share: Option<Share>,
    /// File offset from which [`Self::publish`] has something to do on an accepted record
    /// (`u64::MAX`: never, not publishing or the sequence was lost).
    publish_at: u64,
}

/// A reader's side of shared checksums: the mark is the file offset up to which the publishing
/// reader has read without losing the record sequence, checking every frame of the trusted ids.
///
/// Both sides keep a local copy of the mark and touch the shared one rarely (every
/// [`PUBLISH_STEP`] bytes, or when a frame lies past the copy), so the two threads do not pass
/// its cache line back and forth on every frame.
#[derive(Debug)]
enum Share {
    Publish {
        mark: Arc<AtomicU64>,
        published: u64,
    },
    Trust {
        mark: Arc<AtomicU64>,
        seen: u64,
        ids: Wanted,
    },
}

/// Bytes read between two publications of the mark.
const PUBLISH_STEP: u64 = 16 * 1024;

/// The ids a reader yields: the caller's predicate, answered from a bit table for the ids below
/// [`Wanted::TABLE_IDS`] (asked once per id when the predicate is set); with a second table of
/// the ids that may be stepped over unchecked (not wanted, and in the dialect: unknown ids keep
/// their own accounting).
#[derive(Debug, Clone, Copy)]
struct Wanted {
    pred: fn(u32) -> bool,
    table: [u64; Wanted::TABLE_IDS / 64],
    step: [u64; Wanted::TABLE_IDS / 64],
}

impl Wanted {
    /// Ids answered from the table (the `common` set and ArduPilot's own are below 512).
    const TABLE_IDS: usize = 512;

    fn new(pred: fn(u32) -> bool) -> Self {
        let mut table = [0_u64; Self::TABLE_IDS / 64];
        let mut step = [0_u64; Self::TABLE_IDS / 64];
        for id in 0..Self::TABLE_IDS {
            let bit = 1 << (id % 64);
            if pred(id as u32) {
                table[id / 64] |= bit;
            } else if frame::crc_extra(id as u32).is_some() {
                step[id / 64] |= bit;
            }
        }
        Self { pred, table, step }
    }

    #[inline]
    fn wants(&self, msg_id: u32) -> bool {
        let id = msg_id as usize;
        match self.table.get(id / 64) {
            Some(bits) => bits & (1 << (id % 64)) != 0,
            None => (self.pred)(msg_id),
        }
    }

    /// Not wanted, and in the dialect.
    #[inline]
    fn steps_over(&self, msg_id: u32) -> bool {
        let id = msg_id as usize;
        match self.step.get(id / 64) {
            Some(bits) => bits & (1 << (id % 64)) != 0,
            None => !(self.pred)(msg_id) && frame::crc_extra(msg_id).is_some(),
        }
    }
}

impl TlogReader<File> {
    /// Open a tlog file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, TlogError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| TlogError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(file))
    }
}

impl<R: Read> TlogReader<R> {
    pub fn new(src: R) -> Self {
        Self {
            src,
            buf: vec![0; WINDOW].into_boxed_slice(),
            pos: 0,
            end: 0,
            eof: false,
            synced: true,
            skipping: 0,
            prev_rx_us: None,
            stats: ReadStats::default(),
            io_error: None,
            wanted: None,
            msg: super::parse_in_place::empty_slot(),
            share: None,
            publish_at: u64::MAX,
        }
    }

    /// Yield only frames whose message id `wanted` accepts; step over the others unchecked while
    /// the stream is healthy (counted in [`ReadStats::stepped_over`]).
    #[must_use]
    pub fn only(mut self, wanted: fn(u32) -> bool) -> Self {
        self.wanted = Some(Wanted::new(wanted));
        self
    }

    /// Change the wanted ids from the next record on (see [`Self::only`]).
    pub fn set_only(&mut self, wanted: fn(u32) -> bool) {
        self.wanted = Some(Wanted::new(wanted));
    }

    /// Publish into `mark` the file offset up to which this reader has read without losing the
    /// record sequence. The reader must check every frame of the ids another reader will trust
    /// (they are wanted here from the start, see [`Self::only`]).
    #[must_use]
    pub fn publish_checks(mut self, mark: Arc<AtomicU64>) -> Self {
        self.share = Some(Share::Publish { mark, published: 0 });
        self.publish_at = PUBLISH_STEP;
        self
    }

    /// Take frames of the ids `trusted` accepts as checked when another reader of the same file
    /// has published ([`Self::publish_checks`]) that it read past them, and neither reader has
    /// lost the record sequence.
    #[must_use]
    pub fn trust_checks(mut self, mark: Arc<AtomicU64>, trusted: fn(u32) -> bool) -> Self {
        self.share = Some(Share::Trust {
            mark,
            seen: 0,
            ids: Wanted::new(trusted),
        });
        self
    }

    /// File offset of `buf[at]`.
    fn offset_of(&self, at: usize) -> u64 {
        self.stats.bytes - (self.end - at) as u64
    }

    /// Whether the frame at `at` (header `head`) was checked by the publishing reader.
    #[inline(always)]
    fn checked_elsewhere(&mut self, at: usize, head: &frame::FrameHead) -> bool {
        let frame_end = self.offset_of(at + head.len);
        let Some(Share::Trust { mark, seen, ids }) = &mut self.share else {
            return false;
        };
        if self.stats.resyncs != 0 || !ids.wants(head.msg_id) {
            return false;
        }
        if frame_end > *seen {
            *seen = mark.load(Ordering::Acquire);
        }
        frame_end <= *seen
    }

    /// Counters so far (final once the iterator returned `None`).
    pub fn stats(&self) -> &ReadStats {
        &self.stats
    }

    /// The I/O error that ended reading early, if any.
    pub fn io_error(&self) -> Option<&io::Error> {
        self.io_error.as_ref()
    }

    /// Make at least `LOOKAHEAD` bytes available from `pos`, unless the source ends first.
    #[inline(always)]
    fn fill(&mut self) {
        if !self.eof && self.end - self.pos < LOOKAHEAD {
            self.refill();
        }
    }

    /// [`Self::fill`] when a read is due (once per most of the window).
    #[inline(never)]
    fn refill(&mut self) {
        // Move the few unread bytes to the front only when a read is due: at most LOOKAHEAD
        // bytes are copied per read of most of the window.
        if self.pos > 0 {
            self.buf.copy_within(self.pos..self.end, 0);
            self.end -= self.pos;
            self.pos = 0;
        }
        while !self.eof && self.end - self.pos < LOOKAHEAD {
            let got = read_into(
                &mut self.src,
                &mut self.buf[self.end..],
                &mut self.stats.bytes,
                &mut self.io_error,
                "tlog ",
            );
            match got {
                Some(n) => self.end += n,
                None => self.eof = true,
            }
        }
    }

    /// The bytes read and not yet consumed start at `pos`; this is all of them from `at`.
    #[inline(always)]
    fn data(&self, at: usize) -> &[u8] {
        self.buf.get(at..self.end).unwrap_or(&[])
    }

    #[inline(always)]
    fn plausible_stamp(&self, stamp: u64) -> bool {
        if !(MIN_PLAUSIBLE_US..MAX_PLAUSIBLE_US).contains(&stamp) {
            return false;
        }
        match self.prev_rx_us {
            Some(prev) if self.skipping < RELATIVE_CHECK_GIVE_UP => {
                stamp.abs_diff(prev) <= MAX_STAMP_STEP_US
            }
            _ => true,
        }
    }

    /// A stamp more than a day from the previous one is believed (a log appended across sessions)
    /// when its record and the one after it both have valid checksums and stamps within a day of
    /// each other.
    fn new_session_at(&self, at: usize) -> bool {
        let Some((stamp, len)) = self.checked_record_at(at) else {
            return false;
        };
        let confirmed = self
            .checked_record_at(at + len)
            .is_some_and(|(next, _)| next.abs_diff(stamp) <= MAX_STAMP_STEP_US);
        if confirmed {
            tracing::info!(
                "tlog: receive time jumps from {:?} to {stamp} µs: new recording session",
                self.prev_rx_us
            );
        }
        confirmed
    }

    /// Does a record plausibly start at `at` (stamp + magic), or does the data end exactly there?
    #[inline(always)]
    fn record_or_end_at(&self, at: usize) -> bool {
        let rest = self.end.saturating_sub(at);
        if rest == 0 {
            return self.eof;
        }
        let Some(next) = self.buf.get(at..self.end).and_then(|b| b.get(..=STAMP_LEN)) else {
            return false;
        };
        let magic = next[STAMP_LEN];
        (magic == MAGIC_V1 || magic == MAGIC_V2) && self.plausible_stamp(read_stamp(next))
    }

    /// Does a whole record with a valid checksum start anywhere in `from..to`? An id this reader
    /// cannot check is stepped over by its stated length only when it would swallow no such
    /// record: a header cut by damage reads as an unknown id whose length may happen to end on a
    /// real record, and the good records inside it must not be lost. Unknown ids are rare on a
    /// healthy stream, so the scan costs nothing there.
    #[cold]
    fn checked_record_inside(&self, from: usize, to: usize) -> bool {
        (from..to).any(|p| self.checked_record_at(p).is_some())
    }

    /// The stamp and length of a whole record at `at` whose stamp is in the plausible range and
    /// whose frame passes its checksum.
    fn checked_record_at(&self, at: usize) -> Option<(u64, usize)> {
        let b = self.buf.get(at..self.end)?;
        let stamp = read_stamp(b.get(..STAMP_LEN)?);
        if !(MIN_PLAUSIBLE_US..MAX_PLAUSIBLE_US).contains(&stamp) {
            return None;
        }
        let raw = frame::split_frame(&b[STAMP_LEN..]).ok()?;
        Some((stamp, STAMP_LEN + raw.bytes.len()))
    }

    /// The record at `pos` is bad: count it and move one byte on.
    fn skip_byte(&mut self, was_crc_error: bool) {
        if self.synced {
            self.synced = false;
            self.stats.resyncs += 1;
            if was_crc_error {
                self.stats.crc_errors += 1;
            }
            tracing::debug!(
                "tlog: lost sync at byte {}",
                self.stats.bytes as usize - (self.end - self.pos)
            );
        }
        self.pos += 1;
        self.skipping += 1;
        self.stats.skipped_bytes += 1;
    }

    /// Publish how far this reader got, if it shares its checks and never lost the sequence:
    /// every [`PUBLISH_STEP`] bytes, and at the end of the data (`last`).
    fn publish(&mut self, last: bool) {
        let offset = self.offset_of(self.pos);
        if let Some(Share::Publish { mark, published }) = &mut self.share {
            // Never lost the sequence: every record so far split as any other reader splits it.
            if self.stats.resyncs != 0 {
                self.publish_at = u64::MAX;
            } else if last || offset >= *published + PUBLISH_STEP {
                mark.store(offset, Ordering::Release);
                *published = offset;
                self.publish_at = offset + PUBLISH_STEP;
            }
        }
    }

    #[inline(always)]
    fn accept(&mut self, len: usize, stamp: u64) {
        self.pos += len;
        if self.offset_of(self.pos) >= self.publish_at {
            self.publish(false);
        }
        self.stats.record_bytes += len as u64;
        self.synced = true;
        self.skipping = 0;
        self.prev_rx_us = Some(stamp);
    }
}

/// The big-endian stamp at the start of `b` (0, an implausible stamp, if `b` is shorter).
#[inline(always)]
fn read_stamp(b: &[u8]) -> u64 {
    b.first_chunk::<STAMP_LEN>()
        .map_or(0, |s| u64::from_be_bytes(*s))
}

impl<R: Read> TlogReader<R> {
    /// A frame of an unwanted id at `at` (its header `head`) that can be stepped over without a
    /// check: in sync, the id is in the dialect (unknown ids keep their own accounting), and a
    /// record (or the end of the data) follows right after it.
    #[inline(always)]
    fn can_step_over(&self, at: usize, head: &frame::FrameHead) -> bool {
        let Some(wanted) = &self.wanted else {
            return false;
        };
        if !self.synced || !wanted.steps_over(head.msg_id) {
            return false;
        }
        let end = at + head.len;
        end <= self.end && self.record_or_end_at(end)
    }

    /// The next good record, lent from the reader's buffer; `None` at the end of the data.
    pub fn next_record(&mut self) -> Option<TlogRecord<'_>> {
        let (at, len, stamp, header, version) = self.advance()?;
        Some(TlogRecord {
            rx_us: stamp,
            header,
            version,
            msg: &self.msg,
            raw: &self.buf[at..at + len],
        })
    }

    /// Find the next good record; its frame is `buf[at..at + len]`, its message in `self.msg`.
    fn advance(&mut self) -> Option<(usize, usize, u64, MavHeader, MavlinkVersion)> {
        loop {
            self.fill();
            let avail = self.end - self.pos;
            if avail == 0 {
                self.publish(true);
                return None;
            }
            if avail < STAMP_LEN + 1 {
                // The source ended inside a stamp.
                self.stats.truncated_tail = true;
                self.stats.skipped_bytes += avail as u64;
                self.pos = self.end;
                return None;
            }
            let stamp = read_stamp(self.data(self.pos));
            if !self.plausible_stamp(stamp) && !self.new_session_at(self.pos) {
                self.skip_byte(false);
                continue;
            }
            let at = self.pos + STAMP_LEN;
            let head = frame::peek_frame(self.data(at));
            if let Ok(h) = &head {
                if self.can_step_over(at, h) {
                    self.accept(STAMP_LEN + h.len, stamp);
                    self.stats.stepped_over += 1;
                    continue;
                }
            }
            let elsewhere = match &head {
                Ok(h) => self.checked_elsewhere(at, h),
                Err(_) => false,
            };
            let checked = head.and_then(|h| {
                let b = &self.buf[at..self.end];
                if elsewhere {
                    frame::checked_frame(b, h)
                } else {
                    frame::check_frame(b, h)
                }
            });
            match checked {
                Ok(raw) => {
                    let len = raw.bytes.len();
                    if self.wanted.as_ref().is_some_and(|w| !w.wants(raw.msg_id)) {
                        // Checked (the stream was out of sync) but not wanted: not decoded.
                        self.accept(STAMP_LEN + len, stamp);
                        self.stats.stepped_over += 1;
                        continue;
                    }
                    let (header, version, signed) = (raw.header, raw.version, raw.is_signed());
                    let msg_id = raw.msg_id;
                    // Straight into the lent slot (a message is a few hundred bytes).
                    let parsed = super::parse_in_place::parse_into(
                        &mut self.msg,
                        raw.version,
                        raw.msg_id,
                        raw.payload(),
                    );
                    self.accept(STAMP_LEN + len, stamp);
                    match &parsed {
                        Ok(_) => {
                            let s = &mut self.stats;
                            s.frames += 1;
                            s.checked_elsewhere += u64::from(elsewhere);
                            s.v1_frames += u64::from(version == MavlinkVersion::V1);
                            s.signed_frames += u64::from(signed);
                            s.first_rx_us.get_or_insert(stamp);
                            s.last_rx_us = Some(stamp);
                            return Some((at, len, stamp, header, version));
                        }
                        Err(e) => {
                            tracing::debug!("tlog: {}", frame::payload_error(msg_id, len, e));
                            self.stats.undecodable += 1;
                        }
                    }
                }
                Err(FrameError::UnknownId { msg_id, frame_len }) => {
                    let end = at + frame_len;
                    if end <= self.end
                        && self.record_or_end_at(end)
                        && !self.checked_record_inside(self.pos + 1, end)
                    {
                        self.accept(STAMP_LEN + frame_len, stamp);
                        self.stats.unknown_ids += 1;
                        *self.stats.unknown_id_counts.entry(msg_id).or_insert(0) += 1;
                    } else {
                        self.skip_byte(false);
                    }
                }
                Err(FrameError::Incomplete { .. }) if self.eof => {
                    // Either the last record is cut off, or a corrupt length points past the end;
                    // scan on in case a whole record still follows.
                    if self.synced {
                        self.stats.truncated_tail = true;
                    }
                    self.skip_byte(false);
                }
                Err(FrameError::Crc { .. }) => self.skip_byte(true),
                Err(_) => self.skip_byte(false),
            }
        }
    }
}

impl<R: Read> Iterator for TlogReader<R> {
    type Item = TlogFrame;

    fn next(&mut self) -> Option<TlogFrame> {
        let (at, len, rx_us, header, version) = self.advance()?;
        Some(TlogFrame {
            rx_us,
            header,
            version,
            msg: self.msg.clone(),
            raw: self.buf[at..at + len].to_vec(),
        })
    }
}

/// Tlog writer: stamps each frame with its receive time.
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    out: W,
    scratch: Vec<u8>,
    /// Next sequence number of [`Self::write_numbered`].
    sequence: u8,
}

impl TlogWriter<io::BufWriter<File>> {
    /// Create (truncate) a tlog file.
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        Ok(Self::new(io::BufWriter::new(File::create(path)?)))
    }
}

impl<W: Write> TlogWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            out,
            scratch: Vec::with_capacity(MAX_FRAME_LEN),
            sequence: 0,
        }
    }

    /// Write one record from already-framed bytes (copied verbatim).
    pub fn write_raw(&mut self, rx_us: u64, frame: &[u8]) -> io::Result<()> {
        self.out.write_all(&rx_us.to_be_bytes())?;
        self.out.write_all(frame)
    }

    /// Write one record holding `msg` as an unsigned MAVLink 2 frame with `header`'s ids and
    /// sequence number.
    pub fn write_message(
        &mut self,
        rx_us: u64,
        header: &MavHeader,
        msg: &MavMessage,
    ) -> io::Result<()> {
        let mut scratch = std::mem::take(&mut self.scratch);
        frame::encode_v2(header, msg, &mut scratch);
        let r = self.write_raw(rx_us, &scratch);
        self.scratch = scratch;
        r
    }

    /// As [`Self::write_message`], but with the writer's own sequence number (0, 1, …, 255, 0, …)
    /// in place of `header.sequence`: for a stream of frames this program originates.
    pub fn write_numbered(
        &mut self,
        rx_us: u64,
        header: &MavHeader,
        msg: &MavMessage,
    ) -> io::Result<()> {
        let h = MavHeader {
            sequence: self.sequence,
            ..*header
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.write_message(rx_us, &h, msg)
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// The underlying writer (not flushed: call [`Self::flush`] first).
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{RAW_IMU_DATA, SYSTEM_TIME_DATA};

    const T0: u64 = 1_700_000_000_000_000;

    fn sample_log(n: u64) -> Vec<u8> {
        let mut w = TlogWriter::new(Vec::new());
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        for i in 0..n {
            let msg = MavMessage::RAW_IMU(RAW_IMU_DATA {
                time_usec: 5000 * i,
                zacc: -1000,
                xmag: i as i16,
                ..Default::default()
            });
            w.write_message(T0 + 5000 * i, &h, &msg).expect("vec write");
        }
        w.into_inner()
    }

    #[test]
    fn reads_back_what_it_wrote() {
        let bytes = sample_log(50);
        let mut r = TlogReader::new(bytes.as_slice());
        let frames: Vec<_> = r.by_ref().collect();
        assert_eq!(frames.len(), 50);
        assert_eq!(frames[7].rx_us, T0 + 35_000);
        assert_eq!(r.stats().skipped_bytes, 0);
        assert!(!r.stats().truncated_tail);
    }

    #[test]
    fn garbage_in_the_middle_is_skipped_and_counted() {
        let mut bytes = sample_log(20);
        let cut = bytes.len() / 2;
        let garbage = [0xFD_u8, 0x00, 0x01, 0x02, 0xFE, 0xFE, 0x33];
        bytes.splice(cut..cut, garbage);
        let mut r = TlogReader::new(bytes.as_slice());
        let n = r.by_ref().count();
        // The record the garbage landed in is lost, the rest recovered.
        assert!(n >= 19, "recovered {n}");
        assert!(r.stats().skipped_bytes >= garbage.len() as u64);
        assert_eq!(r.stats().resyncs, 1);
    }

    /// A source that hands out `data` in small pieces, is interrupted once, then fails.
    struct Flaky {
        data: Vec<u8>,
        pos: usize,
        interrupted: bool,
    }

    impl Read for Flaky {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if !self.interrupted {
                self.interrupted = true;
                return Err(io::Error::from(io::ErrorKind::Interrupted));
            }
            if self.pos >= self.data.len() {
                return Err(io::Error::other("device gone"));
            }
            let n = buf.len().min(7).min(self.data.len() - self.pos);
            buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
            self.pos += n;
            Ok(n)
        }
    }

    #[test]
    fn io_error_ends_reading_after_the_data_it_delivered() {
        let mut r = TlogReader::new(Flaky {
            data: sample_log(10),
            pos: 0,
            interrupted: false,
        });
        assert_eq!(
            r.by_ref().count(),
            10,
            "interruption retried, short reads reassembled"
        );
        assert_eq!(
            r.io_error().map(|e| e.to_string()),
            Some("device gone".to_owned())
        );
        assert_eq!(r.stats().skipped_bytes, 0);
    }

    #[test]
    fn a_log_appended_days_later_is_read_through() {
        let mut bytes = sample_log(30);
        let later: Vec<u8> = {
            let mut w = TlogWriter::new(Vec::new());
            for f in TlogReader::new(bytes.as_slice()) {
                w.write_raw(f.rx_us + 10 * 86_400_000_000, &f.raw)
                    .expect("vec write");
            }
            w.into_inner()
        };
        bytes.extend_from_slice(&later);
        let mut r = TlogReader::new(bytes.as_slice());
        assert_eq!(r.by_ref().count(), 60);
        assert_eq!(r.stats().skipped_bytes, 0);
        // A lone record with a stamp flipped days away is still refused.
        let mut flipped = sample_log(30);
        let lens: Vec<usize> = TlogReader::new(flipped.as_slice())
            .map(|f| STAMP_LEN + f.raw.len())
            .collect();
        let start_10: usize = lens[..10].iter().sum();
        flipped[start_10 + 2] ^= 0x01; // bit 40 of record 10's stamp: +12.7 days
        let mut r = TlogReader::new(flipped.as_slice());
        assert_eq!(r.by_ref().count(), 29);
        assert_eq!(r.stats().skipped_bytes, lens[10] as u64);
    }

    /// The receive times a reader yields, and its stats.
    fn read_all(mut r: TlogReader<&[u8]>) -> (Vec<u64>, ReadStats) {
        let mut stamps = Vec::new();
        while let Some(rec) = r.next_record() {
            stamps.push(rec.rx_us);
        }
        (stamps, r.stats().clone())
    }

    #[test]
    fn shared_checks_are_taken_only_up_to_where_the_publisher_kept_the_sequence() {
        let raw_imu = |id: u32| id == 27;
        const N: usize = 3000;
        let mut bytes = sample_log(N as u64);
        let plain_clean = read_all(TlogReader::new(bytes.as_slice()));
        // A publisher that read it all: every frame is taken as checked.
        let mark = Arc::new(AtomicU64::new(0));
        let publisher = TlogReader::new(bytes.as_slice()).publish_checks(Arc::clone(&mark));
        let _ = read_all(publisher);
        assert_eq!(mark.load(Ordering::Relaxed), bytes.len() as u64);
        let (stamps, stats) =
            read_all(TlogReader::new(bytes.as_slice()).trust_checks(mark, raw_imu));
        assert_eq!(stamps, plain_clean.0);
        assert_eq!(stats.checked_elsewhere, N as u64);
        // Damage one payload byte of record K: the publisher loses the sequence there, the
        // trusting reader checks from (at the latest) record K on itself and drops exactly what
        // a lone reader drops.
        const K: usize = 2000;
        let lens: Vec<usize> = TlogReader::new(bytes.as_slice())
            .map(|f| STAMP_LEN + f.raw.len())
            .collect();
        let start_k: usize = lens[..K].iter().sum();
        assert!(
            start_k as u64 > 2 * PUBLISH_STEP,
            "the mark moves before the damage"
        );
        bytes[start_k + STAMP_LEN + 12] ^= 0x40;
        let plain = read_all(TlogReader::new(bytes.as_slice()));
        assert_eq!(plain.0.len(), N - 1, "the damaged frame is lost");
        let mark = Arc::new(AtomicU64::new(0));
        let _ = read_all(TlogReader::new(bytes.as_slice()).publish_checks(Arc::clone(&mark)));
        let published = mark.load(Ordering::Relaxed);
        assert!(
            published <= start_k as u64 && published + PUBLISH_STEP > start_k as u64,
            "published {published}, damage at {start_k}"
        );
        let (stamps, stats) =
            read_all(TlogReader::new(bytes.as_slice()).trust_checks(mark, raw_imu));
        assert_eq!(stamps, plain.0);
        assert!(
            stats.checked_elsewhere > 0 && stats.checked_elsewhere <= K as u64,
            "only records before the damage: {}",
            stats.checked_elsewhere
        );
        assert_eq!(stats.crc_errors, 1);
        // Ahead of the publisher (nothing published yet), a reader checks everything itself.
        let idle = Arc::new(AtomicU64::new(0));
        let (stamps, stats) =
            read_all(TlogReader::new(bytes.as_slice()).trust_checks(idle, raw_imu));
        assert_eq!((stamps, stats.checked_elsewhere), (plain.0, 0));
    }

    #[test]
    fn truncated_last_record_is_flagged() {
        let bytes = sample_log(3);
        let mut r = TlogReader::new(&bytes[..bytes.len() - 4]);
        assert_eq!(r.by_ref().count(), 2);
        assert!(r.stats().truncated_tail);
    }

    #[test]
    fn numbered_writes_count_up_and_wrap() {
        let mut w = TlogWriter::new(Vec::new());
        let msg = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: T0,
            time_boot_ms: 1,
        });
        for _ in 0..258 {
            w.write_numbered(T0, &MavHeader::default(), &msg)
                .expect("vec write");
        }
        let bytes = w.into_inner();
        let seq: Vec<u8> = TlogReader::new(bytes.as_slice())
            .map(|f| f.header.sequence)
            .collect();
        assert_eq!(
            (seq[0], seq[1], seq[255], seq[256], seq[257]),
            (0, 1, 255, 0, 1)
        );
    }

    #[test]
    fn system_time_round_trip_keeps_fields() {
        let mut w = TlogWriter::new(Vec::new());
        let msg = MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: T0,
            time_boot_ms: 1234,
        });
        w.write_message(T0, &MavHeader::default(), &msg)
            .expect("vec write");
        let bytes = w.into_inner();
        let f = TlogReader::new(bytes.as_slice()).next().expect("one frame");
        assert_eq!(f.msg, msg);
        assert_eq!(f.header.system_id, 255);
    }
}
