//! The reading and decoding thread of a file replay without an output tlog: tlog records →
//! samples, handed in batches over a bounded channel to the estimator's thread
//! ([`crate::pipeline::Pipeline::push_decoded`]), emptied batches coming back for reuse.
//!
//! The decoder is the same one, fed the same records in the same order, as on one thread
//! ([`crate::pipeline::Pipeline::decode_epoch`], here appending straight to the batch); the estimator gets each message's samples and
//! its new-epoch flag in order, so the replay's results are identical. The batch counter of
//! bytes read is advanced from here ([`Progress`], which the one-thread replays share).

use crate::config::Config;
use crate::link::decode::DecodeStats;
use crate::link::tlog::{ReadStats, TlogReader};
use crate::link::wanted::decoder_ids_for;
use crate::pipeline::{MessageFacts, Pipeline};
use crate::sample::Sample;
use std::io::Read;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

/// Samples per batch (a sample is ~200 bytes): ~150 IMU steps of the estimator's work, so one
/// hand-over (and at most one thread switch) per batch costs next to nothing, and a batch is
/// still in the cache when the estimator's thread reads it.
const BATCH_SAMPLES: usize = 512;
/// Batches in flight: at most ~0.5 MB queued.
const IN_FLIGHT: usize = 4;

/// The samples of consecutive messages.
pub(crate) struct Batch {
    pub(crate) samples: Vec<Sample>,
    /// Per message with samples: where its samples end in `samples`, and what the estimator
    /// hears of the decoder with them (a new epoch of the autopilot's clock, the vehicle type).
    pub(crate) messages: Vec<(usize, MessageFacts)>,
}

impl Default for Batch {
    /// Room for a full batch from the start (a message yields at most a few samples past
    /// [`BATCH_SAMPLES`]), so filling one never reallocates.
    fn default() -> Self {
        Self {
            samples: Vec::with_capacity(BATCH_SAMPLES + 16),
            messages: Vec::with_capacity(BATCH_SAMPLES),
        }
    }
}

impl Batch {
    /// Each message's samples and facts, in order.
    pub(crate) fn messages(&self) -> impl Iterator<Item = (MessageFacts, &[Sample])> {
        let starts = std::iter::once(0).chain(self.messages.iter().map(|m| m.0));
        self.messages
            .iter()
            .zip(starts)
            .filter_map(|(&(end, epoch), start)| Some((epoch, self.samples.get(start..end)?)))
    }

    pub(crate) fn clear(&mut self) {
        self.samples.clear();
        self.messages.clear();
    }
}

/// The channels between the threads: decoded batches one way, empties back.
pub(crate) struct Channels {
    pub(crate) rx: Receiver<Batch>,
    pub(crate) back: SyncSender<Batch>,
}

/// The decoding thread's ends of the channels.
pub(crate) struct DecodeEnds {
    tx: SyncSender<Batch>,
    empties: Receiver<Batch>,
}

pub(crate) fn channels() -> (Channels, DecodeEnds) {
    let (tx, rx) = sync_channel(IN_FLIGHT);
    let (back, empties) = sync_channel(IN_FLIGHT + 2);
    (Channels { rx, back }, DecodeEnds { tx, empties })
}

/// The thread's body: read and decode the whole log (or until the estimator's end hangs up),
/// then return what was read and decoded. `size` and `bytes_read` drive the progress. `reader`
/// yields only the decoder's ids ([`crate::link::wanted::decoder_wants`]); once the autopilot's
/// firmware is known it is narrowed further to the primary IMU stream's
/// ([`decoder_ids_for`]).
pub(crate) fn decode_all<R: Read>(
    mut reader: TlogReader<R>,
    cfg: &Config,
    size: u64,
    bytes_read: Option<&AtomicU64>,
    ends: DecodeEnds,
) -> (ReadStats, DecodeStats) {
    // The decoding half of a pipeline (its estimator stays idle).
    let mut pipeline = Pipeline::new(cfg, 0.0);
    let mut progress = Progress::new(size, bytes_read);
    let mut batch = Batch::default();
    let mut narrowed = false;
    while let Some(rec) = reader.next_record() {
        let before = batch.samples.len();
        let facts = pipeline.decode_epoch_into(rec.rx_us, &rec.header, rec.msg, &mut batch.samples);
        if batch.samples.len() > before {
            batch.messages.push((batch.samples.len(), facts));
        }
        if !narrowed
            && pipeline
                .decoder()
                .autopilot()
                .is_some_and(|a| a.kind.is_some())
        {
            // The firmware is known, so is the primary IMU stream for good: the other IMU
            // messages would yield nothing (neither emitted nor placed), step over them.
            let primary = pipeline.decoder().primary_imu();
            reader.set_only(decoder_ids_for(primary, cfg.decode.emit_secondary_imus));
            narrowed = true;
        }
        if batch.samples.len() >= BATCH_SAMPLES {
            let next = ends.empties.try_recv().unwrap_or_default();
            if ends.tx.send(std::mem::replace(&mut batch, next)).is_err() {
                // The estimator's thread stopped (an error there): it reports why.
                break;
            }
            batch.clear();
        }
        progress.update(reader.stats().bytes);
    }
    if !batch.messages.is_empty() {
        let _ = ends.tx.send(batch);
    }
    let read = reader.stats();
    tracing::debug!(
        "decoding thread: {} of {} frames' checksums taken from the clock-fit pass",
        read.checked_elsewhere,
        read.frames
    );
    (read.clone(), pipeline.decoder().stats().clone())
}

/// Progress of a file replay: bytes read go to the batch counter, and a log line at every
/// quarter of the file.
pub(crate) struct Progress<'a> {
    size: u64,
    next: f64,
    seen: u64,
    bytes_read: Option<&'a AtomicU64>,
}

impl<'a> Progress<'a> {
    pub(crate) fn new(size: u64, bytes_read: Option<&'a AtomicU64>) -> Self {
        Self {
            size,
            next: 0.25,
            seen: 0,
            bytes_read,
        }
    }

    /// `bytes` of the file read so far.
    pub(crate) fn update(&mut self, bytes: u64) {
        if bytes == self.seen {
            return;
        }
        if let Some(b) = self.bytes_read {
            b.fetch_add(bytes - self.seen, Ordering::Relaxed);
        }
        self.seen = bytes;
        if self.size > 0 && bytes as f64 >= self.next * self.size as f64 {
            tracing::info!("replay {:.0} %", self.next * 100.0);
            self.next += 0.25;
        }
    }
}
