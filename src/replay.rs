//! Replay: a tlog through the pipeline as fast as the CPU allows, writing the CSV and the
//! output tlog (input frames plus our own messages) and scoring against truth on the fly.
//!
//! The loop is a source feeding the [`Pipeline`] and a set of [`Sinks`] taking what it emits:
//! - sources: [`replay_file`] / [`replay_file_with`] read tlog records ([`TlogReader`]); a reader
//!   of another format that yields [`crate::sample::Sample`]s drives the same sinks through
//!   [`Pipeline::push_sample`] (see [`Sinks::emitted`]);
//! - sinks: the CSV, the output tlog (messages are encoded only when one is asked for), the
//!   scorer, the event list, and [`Hooks::observer`], which sees every sample, estimate and
//!   event as it is emitted (e.g. to build a report's decimated time series).
//!
//! Memory does not grow with the log: records are lent from the reader's buffer, and a file
//! replay scores with [`ScoreStream`] after a first, decode-only pass that fits the clock line
//! (the scoring needs it before the first estimate). Without an output tlog the reader steps
//! over frames no sample needs without checking them ([`TlogReader::only`]).

use crate::config::Config;
use crate::estimate::AidStatus;
use crate::filter::estimator::Counters;
use crate::filter::Event;
use crate::link::decode::DecodeStats;
use crate::link::tlog::{ReadStats, TlogError, TlogReader, TlogWriter};
use crate::link::wanted::{decoder_wants, imu_clock_wants};
use crate::output::OutputStream;
use crate::pipeline::{Emitted, Pipeline};
use crate::report::clock::{ClockLine, ClockSums};
use crate::report::csv::CsvWriter;
use crate::report::score::ScoreStream;
use crate::report::track::{EstRow, ScoredSample, Track};
use crate::sample::SampleData;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Events kept in [`ReplayResult::events`]; later ones are only counted (a long glitchy log
/// must not grow memory without bound).
pub const MAX_KEPT_EVENTS: usize = 10_000;

#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// CSV output rate on the autopilot clock, Hz (0 = every IMU step).
    pub csv_rate_hz: f64,
    pub csv: Option<PathBuf>,
    pub out_tlog: Option<PathBuf>,
}

/// Optional attachments to a replay.
#[derive(Default)]
pub struct Hooks<'a> {
    /// Sees every sample, estimate (at the pipeline's output rate) and event as emitted.
    pub observer: Option<&'a mut dyn FnMut(&Emitted<'_>)>,
    /// Bytes read are added here as the replay goes (progress across a batch of files).
    pub bytes_read: Option<&'a AtomicU64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Open(#[from] TlogError),
    #[error("{0} is a directory, not a tlog")]
    Directory(PathBuf),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Everything a replay produced besides its files.
#[derive(Debug, Clone)]
pub struct ReplayResult {
    pub read: ReadStats,
    pub decode: DecodeStats,
    pub counters: Counters,
    pub aid: Option<[AidStatus; 10]>,
    /// The first [`MAX_KEPT_EVENTS`] events.
    pub events: Vec<Event>,
    /// Events emitted in all.
    pub events_total: u64,
    /// Scoring material; a file replay leaves the lists empty and carries the score itself
    /// (`report::score::score` reads either).
    pub track: Track,
    pub estimates_written: u64,
    pub messages_out: u64,
    /// The compass's learnt offsets at the end, once aligned.
    pub compass: Option<crate::filter::estimator::CompassLearnt>,
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReplayError + '_ {
    move |source| ReplayError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Replay a tlog file (scoring on the fly, in constant memory).
pub fn replay_file(
    path: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<ReplayResult, ReplayError> {
    replay_file_with(path, cfg, opts, Hooks::default())
}

/// [`replay_file`] with hooks attached.
pub fn replay_file_with(
    path: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
    hooks: Hooks<'_>,
) -> Result<ReplayResult, ReplayError> {
    if path.is_dir() {
        return Err(ReplayError::Directory(path.to_path_buf()));
    }
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let open = || -> Result<_, ReplayError> {
        let r = TlogReader::open(path)?;
        Ok(if opts.out_tlog.is_some() {
            r
        } else {
            r.only(decoder_wants)
        })
    };
    let scoring = match fit_clock(open()?, cfg) {
        Some(line) => Scoring::Stream(Box::new(ScoreStream::new(line))),
        None => Scoring::Off,
    };
    run(open()?, size, cfg, opts, scoring, hooks)
}

/// Replay from any tlog byte source in one pass (`size` only drives the progress log). The
/// scoring material is kept whole in [`ReplayResult::track`] (memory grows with the log): for
/// in-memory logs; files go through [`replay_file`].
pub fn replay_reader<R: Read>(
    reader: TlogReader<R>,
    size: u64,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<ReplayResult, ReplayError> {
    run(
        reader,
        size,
        cfg,
        opts,
        Scoring::Collect(Box::default()),
        Hooks::default(),
    )
}

/// First pass: decode only, and fit the autopilot-time → receipt-time line through the IMU
/// samples (the same samples, in the same order, as the replay proper will see). Once the
/// first IMU sample and the first truth are in, only HEARTBEAT and IMU frames are decoded
/// ([`imu_clock_wants`]); `tests/replay_fast.rs` checks the result against scoring the whole
/// kept track.
fn fit_clock<R: Read>(mut reader: TlogReader<R>, cfg: &Config) -> Option<ClockLine> {
    let mut pipeline = Pipeline::new(cfg, 0.0);
    let mut sums = ClockSums::default();
    let (mut imu, mut truth, mut narrowed) = (false, false, false);
    while let Some(rec) = reader.next_record() {
        for s in pipeline.decode(rec.rx_us, &rec.header, rec.msg) {
            match s.data {
                SampleData::Imu(_) => {
                    sums.add(s.t_us, s.rx_us);
                    imu = true;
                }
                SampleData::Truth(_) => truth = true,
                _ => {}
            }
        }
        if imu && truth && !narrowed {
            reader.set_only(imu_clock_wants);
            narrowed = true;
        }
    }
    // No truth, nothing to score against.
    truth.then(|| sums.line()).flatten()
}

/// How a replay scores.
pub(crate) enum Scoring {
    Off,
    /// Keep everything, score at the end.
    Collect(Box<Track>),
    /// Score on the fly.
    Stream(Box<ScoreStream>),
}

/// The output tlog, its message schedule, and the messages due after the current input.
struct OutTlog {
    writer: TlogWriter<BufWriter<File>>,
    path: PathBuf,
    outputs: OutputStream,
    msgs: Vec<MavMessage>,
}

/// What takes the pipeline's output: files, scoring, events, the observer.
pub struct Sinks<'a> {
    csv: Option<(CsvWriter<BufWriter<File>>, PathBuf)>,
    csv_period_us: u64,
    next_csv_us: u64,
    out: Option<OutTlog>,
    component_id: u8,
    scoring: Scoring,
    events: Vec<Event>,
    events_total: u64,
    estimates_written: u64,
    messages_out: u64,
    observer: Option<&'a mut dyn FnMut(&Emitted<'_>)>,
    io_err: Option<(PathBuf, std::io::Error)>,
}

impl<'a> Sinks<'a> {
    pub(crate) fn new(
        cfg: &Config,
        opts: &ReplayOptions,
        scoring: Scoring,
        observer: Option<&'a mut dyn FnMut(&Emitted<'_>)>,
    ) -> Result<Self, ReplayError> {
        let csv = match &opts.csv {
            Some(p) => Some((
                CsvWriter::new(BufWriter::new(File::create(p).map_err(write_err(p))?))
                    .map_err(write_err(p))?,
                p.clone(),
            )),
            None => None,
        };
        let out = match &opts.out_tlog {
            Some(p) => Some(OutTlog {
                writer: TlogWriter::new(BufWriter::new(File::create(p).map_err(write_err(p))?)),
                path: p.clone(),
                outputs: OutputStream::new(&cfg.output),
                msgs: Vec::new(),
            }),
            None => None,
        };
        Ok(Self {
            csv,
            csv_period_us: if opts.csv_rate_hz > 0.0 {
                (1e6 / opts.csv_rate_hz).round() as u64
            } else {
                0
            },
            next_csv_us: 0,
            out,
            component_id: cfg.output.component_id,
            scoring,
            events: Vec::new(),
            events_total: 0,
            estimates_written: 0,
            messages_out: 0,
            observer,
            io_err: None,
        })
    }

    /// An input frame, copied verbatim into the output tlog.
    fn input_frame(&mut self, rx_us: u64, raw: &[u8]) {
        if let Some(o) = self.out.as_mut() {
            if let Err(e) = o.writer.write_raw(rx_us, raw) {
                self.io_err.get_or_insert((o.path.clone(), e));
            }
        }
    }

    /// One thing the pipeline emitted.
    pub fn emitted(&mut self, em: Emitted<'_>) {
        if let Some(f) = self.observer.as_mut() {
            f(&em);
        }
        match em {
            Emitted::Sample(s) => match &mut self.scoring {
                Scoring::Off => {}
                Scoring::Collect(track) => track.add_sample(s),
                Scoring::Stream(st) => {
                    st.advance(s.rx_us);
                    if let Some(x) = ScoredSample::of(s) {
                        st.add(x);
                    }
                }
            },
            Emitted::Event(ev) => {
                self.events_total += 1;
                if self.events.len() < MAX_KEPT_EVENTS {
                    self.events.push(ev.clone());
                }
                if let Some(o) = self.out.as_mut() {
                    o.outputs.on_event(ev, &mut o.msgs);
                }
            }
            Emitted::Estimate(est) => {
                if est.t_us >= self.next_csv_us {
                    match &mut self.scoring {
                        Scoring::Off => {}
                        Scoring::Collect(track) => track.add_estimate(est),
                        Scoring::Stream(st) => st.estimate(EstRow::of(est)),
                    }
                    if let Some((c, p)) = self.csv.as_mut() {
                        if let Err(e) = c.write(est) {
                            self.io_err.get_or_insert((p.clone(), e));
                        }
                    }
                    self.estimates_written += 1;
                    self.next_csv_us = crate::output::next_multiple(est.t_us, self.csv_period_us);
                }
                if let Some(o) = self.out.as_mut() {
                    o.outputs.on_estimate(est, &mut o.msgs);
                }
            }
        }
    }

    /// After an input: write the messages it made due (stamped with its receive time), and
    /// report the first write error.
    pub(crate) fn after_input(
        &mut self,
        rx_us: u64,
        autopilot_sysid: Option<u8>,
    ) -> Result<(), ReplayError> {
        if let Some(o) = self.out.as_mut() {
            if let Some(sys) = autopilot_sysid {
                let header = MavHeader {
                    system_id: sys.into(),
                    component_id: self.component_id,
                    sequence: 0,
                };
                for m in &o.msgs {
                    self.messages_out += 1;
                    if let Err(e) = o.writer.write_numbered(rx_us, &header, m) {
                        self.io_err.get_or_insert((o.path.clone(), e));
                    }
                }
            }
            o.msgs.clear();
        }
        match self.io_err.take() {
            Some((path, source)) => Err(ReplayError::Write { path, source }),
            None => Ok(()),
        }
    }

    /// Flush the files and make the replay's result: what was `read` and decoded, the
    /// estimator's final counters and status, and what the sinks kept.
    pub(crate) fn into_result(
        self,
        read: ReadStats,
        decode: DecodeStats,
        pipeline: &Pipeline,
    ) -> Result<ReplayResult, ReplayError> {
        let (track, events, events_total, estimates_written, messages_out) = self.finish()?;
        let est = pipeline.estimator();
        Ok(ReplayResult {
            read,
            decode,
            counters: est.counters(),
            aid: est.estimate().map(|e| e.aid),
            events,
            events_total,
            track,
            estimates_written,
            messages_out,
            compass: est.is_aligned().then(|| est.compass()),
        })
    }

    /// Flush the files; the track (or the streamed score) and the counts.
    fn finish(mut self) -> Result<(Track, Vec<Event>, u64, u64, u64), ReplayError> {
        if let Some((c, p)) = self.csv.as_mut() {
            c.flush().map_err(write_err(p))?;
        }
        if let Some(o) = self.out.as_mut() {
            o.writer.flush().map_err(write_err(&o.path))?;
        }
        let track = match self.scoring {
            Scoring::Off => Track::default(),
            Scoring::Collect(t) => *t,
            Scoring::Stream(st) => Track {
                streamed: st.finish(),
                ..Track::default()
            },
        };
        Ok((
            track,
            self.events,
            self.events_total,
            self.estimates_written,
            self.messages_out,
        ))
    }
}

/// The replay loop over tlog records.
fn run<R: Read>(
    mut reader: TlogReader<R>,
    size: u64,
    cfg: &Config,
    opts: &ReplayOptions,
    scoring: Scoring,
    hooks: Hooks<'_>,
) -> Result<ReplayResult, ReplayError> {
    let rate = if opts.csv_rate_hz > 0.0 {
        opts.csv_rate_hz
            .max(crate::output::OutputStream::pipeline_rate_hz(&cfg.output))
    } else {
        0.0
    };
    let mut pipeline = Pipeline::new(cfg, rate);
    let mut sinks = Sinks::new(cfg, opts, scoring, hooks.observer)?;
    let mut progress = Progress::new(size, hooks.bytes_read);
    while let Some(rec) = reader.next_record() {
        sinks.input_frame(rec.rx_us, rec.raw);
        let rx_us = rec.rx_us;
        pipeline.push(rx_us, &rec.header, rec.msg, &mut |em| sinks.emitted(em));
        sinks.after_input(rx_us, pipeline.decoder().autopilot().map(|a| a.system_id))?;
        progress.update(reader.stats().bytes);
    }
    let decode = pipeline.decoder().stats().clone();
    sinks.into_result(reader.stats().clone(), decode, &pipeline)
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
