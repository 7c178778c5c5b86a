//! Replay: a tlog through the pipeline as fast as the CPU allows, writing the CSV and the
//! output tlog (input frames plus our own messages) and keeping what scoring needs.

use crate::config::Config;
use crate::estimate::AidStatus;
use crate::filter::estimator::Counters;
use crate::filter::Event;
use crate::link::decode::DecodeStats;
use crate::link::tlog::{ReadStats, TlogError, TlogReader, TlogWriter};
use crate::output::OutputStream;
use crate::pipeline::{Emitted, Pipeline};
use crate::report::csv::CsvWriter;
use crate::report::track::Track;
use mavlink::MavHeader;
use std::fs::File;
use std::io::{BufWriter, Read};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// CSV output rate on the autopilot clock, Hz (0 = every IMU step).
    pub csv_rate_hz: f64,
    pub csv: Option<PathBuf>,
    pub out_tlog: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Open(#[from] TlogError),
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
    pub events: Vec<Event>,
    pub track: Track,
    pub estimates_written: u64,
    pub messages_out: u64,
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReplayError + '_ {
    move |source| ReplayError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Replay a tlog file.
pub fn replay_file(
    path: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<ReplayResult, ReplayError> {
    replay_file_observed(path, cfg, opts, &mut |_| {})
}

/// Replay a tlog file, handing every pipeline output to `ob` too (the report page's
/// [`crate::report::series::SeriesCollector`]).
pub fn replay_file_observed(
    path: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
    ob: &mut dyn FnMut(&Emitted<'_>),
) -> Result<ReplayResult, ReplayError> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let reader = TlogReader::open(path)?;
    replay_reader_observed(reader, size, cfg, opts, ob)
}

/// Replay from any tlog byte source (`size` only drives the progress log).
pub fn replay_reader<R: Read>(
    reader: TlogReader<R>,
    size: u64,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<ReplayResult, ReplayError> {
    replay_reader_observed(reader, size, cfg, opts, &mut |_| {})
}

/// Hand `em` to the observer `ob`, then on to the replay's own handling.
fn tap<'a>(ob: &mut dyn FnMut(&Emitted<'_>), em: Emitted<'a>) -> Emitted<'a> {
    ob(&em);
    em
}

/// [`replay_reader`] with every pipeline output also handed to the observer `ob`.
pub fn replay_reader_observed<R: Read>(
    mut reader: TlogReader<R>,
    size: u64,
    cfg: &Config,
    opts: &ReplayOptions,
    ob: &mut dyn FnMut(&Emitted<'_>),
) -> Result<ReplayResult, ReplayError> {
    let rate = if opts.csv_rate_hz > 0.0 {
        opts.csv_rate_hz
            .max(crate::output::OutputStream::pipeline_rate_hz(&cfg.output))
    } else {
        0.0
    };
    let mut pipeline = Pipeline::new(cfg, rate);
    let csv_period_us = if opts.csv_rate_hz > 0.0 {
        (1e6 / opts.csv_rate_hz).round() as u64
    } else {
        0
    };
    let mut csv = match &opts.csv {
        Some(p) => Some(
            CsvWriter::new(BufWriter::new(File::create(p).map_err(write_err(p))?))
                .map_err(write_err(p))?,
        ),
        None => None,
    };
    let mut out_tlog = match &opts.out_tlog {
        Some(p) => Some(TlogWriter::new(BufWriter::new(
            File::create(p).map_err(write_err(p))?,
        ))),
        None => None,
    };
    let mut outputs = OutputStream::new(&cfg.output);
    let mut track = Track::default();
    let mut events = Vec::new();
    let mut next_csv_us = 0u64;
    let mut estimates_written = 0u64;
    let mut messages_out = 0u64;
    let mut msgs = Vec::new();
    let mut io_err: Option<(PathBuf, std::io::Error)> = None;
    let mut next_progress = 0.25;
    while let Some(frame) = reader.next() {
        if let Some(w) = out_tlog.as_mut() {
            if let Err(e) = w.write_raw(frame.rx_us, &frame.raw) {
                io_err.get_or_insert((opts.out_tlog.clone().unwrap_or_default(), e));
            }
        }
        msgs.clear();
        pipeline.push(
            frame.rx_us,
            &frame.header,
            &frame.msg,
            &mut |em| match tap(ob, em) {
                Emitted::Sample(s) => track.add_sample(s),
                Emitted::Event(ev) => {
                    events.push(ev.clone());
                    outputs.on_event(ev, &mut msgs);
                }
                Emitted::Estimate(est) => {
                    if est.t_us >= next_csv_us {
                        track.add_estimate(est);
                        if let Some(c) = csv.as_mut() {
                            if let Err(e) = c.write(est) {
                                io_err.get_or_insert((opts.csv.clone().unwrap_or_default(), e));
                            }
                        }
                        estimates_written += 1;
                        next_csv_us = crate::output::next_multiple(est.t_us, csv_period_us);
                    }
                    outputs.on_estimate(est, &mut msgs);
                }
            },
        );
        if let (Some(w), Some(ap)) = (out_tlog.as_mut(), pipeline.decoder().autopilot()) {
            let header = MavHeader {
                system_id: ap.system_id.into(),
                component_id: cfg.output.component_id,
                sequence: 0,
            };
            for m in &msgs {
                messages_out += 1;
                if let Err(e) = w.write_numbered(frame.rx_us, &header, m) {
                    io_err.get_or_insert((opts.out_tlog.clone().unwrap_or_default(), e));
                }
            }
        }
        if let Some((path, source)) = io_err.take() {
            return Err(ReplayError::Write { path, source });
        }
        if size > 0 && reader.stats().bytes as f64 >= next_progress * size as f64 {
            tracing::info!("replay {:.0} %", next_progress * 100.0);
            next_progress += 0.25;
        }
    }
    if let (Some(c), Some(p)) = (csv.as_mut(), &opts.csv) {
        c.flush().map_err(write_err(p))?;
    }
    if let (Some(w), Some(p)) = (out_tlog.as_mut(), &opts.out_tlog) {
        w.flush().map_err(write_err(p))?;
    }
    let est = pipeline.estimator();
    Ok(ReplayResult {
        read: reader.stats().clone(),
        decode: pipeline.decoder().stats().clone(),
        counters: est.counters(),
        aid: est.estimate().map(|e| e.aid),
        events,
        track,
        estimates_written,
        messages_out,
    })
}
