//! The second thread of a file replay: the CSV rows and the truth scoring, beside the thread that
//! reads, decodes and runs the estimator.
//!
//! The replay thread hands what the sinks take from the pipeline — each sample's receipt time and
//! scored part ([`ScoredSample`]), each estimate due on the CSV schedule — to this thread in
//! batches over a bounded channel; emptied batches come back for reuse (no allocation per item
//! once the first batches exist). When the samples come from the decoding thread in batches
//! ([`crate::replay_decode::Batch`]), that batch itself travels on here once the estimator is
//! done with it ([`Offload::decoded`]): the estimator's thread then does nothing per sample for
//! the sinks, and this thread takes each sample's scored part from the batch, in the same
//! order; the emptied batch goes back to the decoding thread by way of the estimator's. The clock line the scoring needs before its first estimate is
//! fitted by a third, decode-only pass thread started at the same time; until it is in, the
//! scoring items wait in order here (bounded: past [`MAX_WAITING`] this thread waits for the fit),
//! while the CSV rows are written at once.
//!
//! Every consumer sees the same items in the same order as the one-thread replay gives them,
//! so the CSV bytes and the score are identical; the bounded channel keeps memory flat.

use crate::estimate::Estimate;
use crate::replay_decode::Batch as Decoded;
use crate::report::clock::ClockLine;
use crate::report::csv::CsvWriter;
use crate::report::score::{Score, ScoreStream};
use crate::report::track::{EstRow, ScoredSample};
use crate::sample::Sample;
use std::collections::VecDeque;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Items per batch (a sample item is ~100 bytes).
const BATCH_ITEMS: usize = 512;
/// Estimates per batch (~1.3 kB each with their covariance).
const BATCH_ESTIMATES: usize = 64;
/// Batches in flight: with the batch bounds above, at most ~0.6 MB queued.
const IN_FLIGHT: usize = 4;
/// Scoring items kept waiting for the clock fit before this thread blocks on it (~3 MB at most,
/// estimates being the largest items). The fit pass decodes only IMU and HEARTBEAT frames, several
/// times faster than the replay, so on the test logs it is in long before this fills.
const MAX_WAITING: usize = 4096;

/// One thing a sink takes, in the order the pipeline emitted it.
#[derive(Debug, Clone, Copy)]
enum Item {
    /// A decoded sample: its receipt time and what scoring takes from it.
    Sample(u64, Option<ScoredSample>),
    /// An estimate on the CSV schedule: index into [`Batch::estimates`].
    Estimate(usize),
    /// The samples `from..to` of [`Batch::decoded`], each as a [`Item::Sample`] would be.
    Decoded(usize, usize),
}

#[derive(Default)]
struct Batch {
    items: Vec<Item>,
    estimates: Vec<Estimate>,
    /// The decoding thread's batch the [`Item::Decoded`] ranges point into; on the way back,
    /// an emptied one for the decoding thread to reuse.
    decoded: Option<Decoded>,
}

impl Batch {
    fn full(&self) -> bool {
        self.items.len() >= BATCH_ITEMS || self.estimates.len() >= BATCH_ESTIMATES
    }

    fn clear(&mut self) {
        self.items.clear();
        self.estimates.clear();
        if let Some(d) = self.decoded.as_mut() {
            d.clear();
        }
    }
}

/// What the thread gives back: the streamed score (when truth was there) and the first CSV
/// write error.
type Outcome = (Option<Score>, Option<std::io::Error>);

/// The replay thread's end: collects items into batches and sends them.
pub(crate) struct Offload {
    batch: Batch,
    /// Samples of the current decoded batch already in `batch.items` (as a range or one by one).
    cursor: usize,
    tx: Option<SyncSender<Batch>>,
    empties: Receiver<Batch>,
    /// `None` once joined.
    worker: Option<JoinHandle<Outcome>>,
}

impl Offload {
    /// Start the thread. `csv`: the opened CSV (`None` = no CSV); `fit`: the clock-fit pass,
    /// already running on its own thread (`None` inside means no truth to score against).
    pub(crate) fn start(
        csv: Option<CsvWriter<BufWriter<File>>>,
        fit: JoinHandle<Option<ClockLine>>,
    ) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel::<Batch>(IN_FLIGHT);
        let (back_tx, empties) = sync_channel::<Batch>(IN_FLIGHT + 2);
        let worker = std::thread::Builder::new()
            .name("replay-sinks".into())
            .spawn(move || Worker::new(csv, fit).run(&rx, &back_tx))?;
        Ok(Self {
            batch: Batch::default(),
            cursor: 0,
            tx: Some(tx),
            empties,
            worker: Some(worker),
        })
    }

    pub(crate) fn sample(&mut self, s: &Sample) {
        self.batch
            .items
            .push(Item::Sample(s.rx_us, ScoredSample::of(s)));
        self.send_if_full();
    }

    pub(crate) fn estimate(&mut self, e: &Estimate) {
        self.push_estimate(e);
        self.send_if_full();
    }

    fn push_estimate(&mut self, e: &Estimate) {
        self.batch
            .items
            .push(Item::Estimate(self.batch.estimates.len()));
        self.batch.estimates.push(e.clone());
    }

    /// An estimate emitted after the first `done` samples of the decoded batch being fed to the
    /// estimator (`samples`, which [`Self::decoded`] hands over once they are all done).
    pub(crate) fn estimate_in(&mut self, e: &Estimate, done: usize, samples: &[Sample]) {
        self.cover(done);
        self.push_estimate(e);
        if self.batch.full() {
            // Sent before its decoded batch is done: the samples go one by one instead.
            self.itemize(samples);
            let _ = self.send();
        }
    }

    /// The samples of the current decoded batch up to `done` in order, as a range.
    fn cover(&mut self, done: usize) {
        if done > self.cursor {
            self.batch.items.push(Item::Decoded(self.cursor, done));
            self.cursor = done;
        }
    }

    /// Turn the ranges of `samples` in the batch into items of their own.
    fn itemize(&mut self, samples: &[Sample]) {
        let ranged = std::mem::take(&mut self.batch.items);
        let items = &mut self.batch.items;
        for item in ranged {
            match item {
                Item::Decoded(from, to) => items.extend(
                    samples
                        .get(from..to)
                        .unwrap_or_default()
                        .iter()
                        .map(|s| Item::Sample(s.rx_us, ScoredSample::of(s))),
                ),
                other => items.push(other),
            }
        }
    }

    /// The decoding thread's batch, all of whose samples the estimator has taken: it goes to the
    /// sink thread with the estimates made from it. Returns an emptied decoded batch to reuse,
    /// when one has come back.
    pub(crate) fn decoded(&mut self, decoded: Decoded) -> Option<Decoded> {
        self.cover(decoded.samples.len());
        self.cursor = 0;
        self.batch.decoded = Some(decoded);
        self.send()
    }

    /// Whether the thread stopped early (a CSV write error).
    pub(crate) fn stopped(&self) -> bool {
        self.tx.is_none()
    }

    fn send_if_full(&mut self) {
        if self.batch.full() {
            let _ = self.send();
        }
    }

    /// Send the batch; an emptied decoded batch that came back with the next one is returned.
    fn send(&mut self) -> Option<Decoded> {
        let Some(tx) = &self.tx else {
            self.batch.clear();
            return self.batch.decoded.take();
        };
        let mut next = self.empties.try_recv().unwrap_or_default();
        let recycled = next.decoded.take();
        let batch = std::mem::replace(&mut self.batch, next);
        if tx.send(batch).is_err() {
            // The thread has ended (write error): `finish` says why.
            self.tx = None;
        }
        recycled
    }

    /// Send the rest, wait for the thread, and return the score and the first CSV error;
    /// `None` when the thread panicked.
    pub(crate) fn finish(mut self) -> Option<Outcome> {
        if !self.batch.items.is_empty() {
            let _ = self.send();
        }
        self.tx = None;
        self.worker.take()?.join().ok()
    }
}

/// A scoring item waiting for the clock line.
enum Waiting {
    Sample(u64, Option<ScoredSample>),
    Estimate(Box<EstRow>),
}

/// The thread's state.
struct Worker {
    csv: Option<CsvWriter<BufWriter<File>>>,
    csv_err: Option<std::io::Error>,
    fit: Option<JoinHandle<Option<ClockLine>>>,
    /// `Some` once the fit is in and found truth.
    stream: Option<ScoreStream>,
    waiting: VecDeque<Waiting>,
}

impl Worker {
    fn new(csv: Option<CsvWriter<BufWriter<File>>>, fit: JoinHandle<Option<ClockLine>>) -> Self {
        Self {
            csv,
            csv_err: None,
            fit: Some(fit),
            stream: None,
            waiting: VecDeque::new(),
        }
    }

    fn run(mut self, rx: &Receiver<Batch>, back: &SyncSender<Batch>) -> Outcome {
        while let Ok(mut batch) = rx.recv() {
            for item in &batch.items {
                match *item {
                    Item::Sample(rx_us, scored) => self.score(Waiting::Sample(rx_us, scored)),
                    Item::Decoded(from, to) => {
                        let samples = batch.decoded.as_ref().and_then(|d| d.samples.get(from..to));
                        let samples = samples.unwrap_or_default();
                        if self.fit.is_some() {
                            for s in samples {
                                self.score(Waiting::Sample(s.rx_us, ScoredSample::of(s)));
                            }
                        } else if let Some(st) = self.stream.as_mut() {
                            // The fit is in and nothing waits: straight to the stream, as
                            // `score` would send them (without truth there is nothing to do).
                            for s in samples {
                                feed(st, Waiting::Sample(s.rx_us, ScoredSample::of(s)));
                            }
                        }
                    }
                    Item::Estimate(i) => {
                        let Some(e) = batch.estimates.get(i) else {
                            continue;
                        };
                        // Computed once for the CSV row and the scoring.
                        let euler = e.euler_rad();
                        if let Some(c) = self.csv.as_mut() {
                            if let Err(err) = c.write_with_euler(e, euler) {
                                self.csv_err = Some(err);
                                return (None, self.csv_err);
                            }
                        }
                        self.score_estimate(EstRow::with_euler(e, euler));
                    }
                }
            }
            batch.clear();
            // The sender may have stopped taking empties back: then the batch is dropped.
            let _ = back.try_send(batch);
        }
        if let Some(c) = self.csv.as_mut() {
            if let Err(err) = c.flush() {
                return (None, Some(err));
            }
        }
        self.wait_for_fit();
        (self.stream.and_then(ScoreStream::finish), None)
    }

    /// Whether scoring items must still wait for the clock line (taking it once the fit is in,
    /// or once too many wait).
    fn must_wait(&mut self) -> bool {
        if self.fit.as_ref().is_some_and(JoinHandle::is_finished)
            || self.waiting.len() >= MAX_WAITING
        {
            self.wait_for_fit();
        }
        self.fit.is_some()
    }

    /// One scoring item, in order: to the stream, or to the waiting list while the fit runs.
    fn score(&mut self, w: Waiting) {
        if self.must_wait() {
            self.waiting.push_back(w);
        } else if let Some(st) = self.stream.as_mut() {
            feed(st, w);
        }
    }

    /// An estimate's scoring row (boxed only while it waits).
    fn score_estimate(&mut self, row: EstRow) {
        if self.must_wait() {
            self.waiting.push_back(Waiting::Estimate(Box::new(row)));
        } else if let Some(st) = self.stream.as_mut() {
            st.estimate(row);
        }
    }

    /// Take the clock line (waiting for the fit if need be) and score what waited.
    fn wait_for_fit(&mut self) {
        let Some(fit) = self.fit.take() else {
            return;
        };
        let line = fit.join().unwrap_or_else(|_| {
            tracing::error!("the clock-fit pass panicked: no accuracy table");
            None
        });
        self.stream = line.map(ScoreStream::new);
        let waiting = std::mem::take(&mut self.waiting);
        if let Some(st) = self.stream.as_mut() {
            for w in waiting {
                feed(st, w);
            }
        }
    }
}

/// One item into the stream, as `replay::Sinks::emitted` does it on one thread.
fn feed(st: &mut ScoreStream, w: Waiting) {
    match w {
        Waiting::Sample(rx_us, scored) => {
            st.advance(rx_us);
            if let Some(x) = scored {
                st.add(x);
            }
        }
        Waiting::Estimate(e) => st.estimate(*e),
    }
}
