//! Replay of a DataFlash (`.BIN`) or ULog (`.ulg`) flight log: its samples through the same
//! pipeline as a tlog's (estimator, output schedule), writing the same CSV and an output tlog of
//! mavins' own messages, and keeping what scoring needs.
//!
//! A log has no receive times: every sample's `rx_us` is its boot time, so truth is placed on
//! the autopilot clock exactly. The output tlog's records are stamped [`OUT_TLOG_EPOCH_US`] +
//! boot time (a tlog needs Unix-epoch stamps; the log's own date is not known to the mapper).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mavlink::MavHeader;

use crate::config::Config;
use crate::link::dataflash::DfImu;
use crate::link::flight_file::{FileStats, FlightFileError, FlightFormat, SampleFile};
use crate::link::tlog::{ReadStats, TlogWriter};
use crate::output::OutputStream;
use crate::pipeline::{Emitted, Pipeline};
use crate::replay::{ReplayOptions, ReplayResult};
use crate::report::csv::CsvWriter;
use crate::report::track::Track;

/// 2000-01-01T00:00:00Z in µs since the Unix epoch: the output tlog's time zero.
pub const OUT_TLOG_EPOCH_US: u64 = 946_684_800_000_000;
/// The system id mavins' output messages carry for a log (the autopilot's usual id).
const LOG_SYSTEM_ID: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum LogReplayError {
    #[error(transparent)]
    File(#[from] FlightFileError),
    #[error("reading {path} failed: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A log replay: the same result as a tlog replay, plus what the log reader saw.
#[derive(Debug, Clone)]
pub struct LogReplay {
    pub format: FlightFormat,
    pub file: FileStats,
    /// DataFlash only: the inertial record used (RISI replay records or IMU).
    pub dataflash_imu: Option<DfImu>,
    pub result: ReplayResult,
}

fn write_err(path: &Path) -> impl FnOnce(std::io::Error) -> LogReplayError + '_ {
    move |source| LogReplayError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Replay a DataFlash or ULog file (`format` from [`crate::link::flight_file::detect`]).
pub fn replay_log_file(
    path: &Path,
    format: FlightFormat,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<LogReplay, LogReplayError> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let mut src = SampleFile::open(path, format, &cfg.decode)?;
    let rate = if opts.csv_rate_hz > 0.0 {
        opts.csv_rate_hz
            .max(OutputStream::pipeline_rate_hz(&cfg.output))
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
    let header = MavHeader {
        system_id: LOG_SYSTEM_ID.into(),
        component_id: cfg.output.component_id,
        sequence: 0,
    };
    let mut outputs = OutputStream::new(&cfg.output);
    let mut track = Track::default();
    let mut events = Vec::new();
    let mut next_csv_us = 0u64;
    let mut estimates_written = 0u64;
    let mut messages_out = 0u64;
    let mut msgs = Vec::new();
    let mut samples = Vec::new();
    let mut io_err: Option<(PathBuf, std::io::Error)> = None;
    let mut next_progress = 0.25;
    while src.next_samples(&mut samples) {
        for s in &samples {
            msgs.clear();
            pipeline.push_sample(s, &mut |em| match em {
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
            });
            if let Some(w) = out_tlog.as_mut() {
                for m in &msgs {
                    messages_out += 1;
                    if let Err(e) = w.write_numbered(OUT_TLOG_EPOCH_US + s.t_us, &header, m) {
                        io_err.get_or_insert((opts.out_tlog.clone().unwrap_or_default(), e));
                    }
                }
            }
        }
        samples.clear();
        if let Some((path, source)) = io_err.take() {
            return Err(LogReplayError::Write { path, source });
        }
        if size > 0 && src.stats().bytes as f64 >= next_progress * size as f64 {
            tracing::info!("replay {:.0} %", next_progress * 100.0);
            next_progress += 0.25;
        }
    }
    if let Some(e) = src.io_error() {
        return Err(LogReplayError::Read {
            path: path.to_path_buf(),
            source: std::io::Error::new(e.kind(), e.to_string()),
        });
    }
    if let (Some(c), Some(p)) = (csv.as_mut(), &opts.csv) {
        c.flush().map_err(write_err(p))?;
    }
    if let (Some(w), Some(p)) = (out_tlog.as_mut(), &opts.out_tlog) {
        w.flush().map_err(write_err(p))?;
    }
    let file = src.stats();
    let est = pipeline.estimator();
    // The summary's "frames" and log span, in the tlog result's terms.
    let read = ReadStats {
        frames: file.records,
        bytes: file.bytes,
        record_bytes: file.bytes.saturating_sub(file.skipped_bytes),
        skipped_bytes: file.skipped_bytes,
        resyncs: file.resyncs,
        truncated_tail: file.truncated_tail,
        first_rx_us: file.first_us,
        last_rx_us: file.last_us,
        ..ReadStats::default()
    };
    Ok(LogReplay {
        format,
        dataflash_imu: src.dataflash_imu(),
        result: ReplayResult {
            read,
            decode: src.decode_stats().clone(),
            counters: est.counters(),
            aid: est.estimate().map(|e| e.aid),
            events,
            track,
            estimates_written,
            messages_out,
        },
        file,
    })
}

/// One line on what a log replay read: format, records, inertial source, skipped bytes.
pub fn log_line(log: &LogReplay) -> String {
    let f = &log.file;
    let imu = match (log.format, log.dataflash_imu) {
        (_, Some(DfImu::Replay)) => "IMU from the RISI replay records (loop rate)",
        (_, Some(DfImu::Imu)) => "IMU from the IMU records (first instance)",
        (FlightFormat::ULog, _) => "IMU from sensor_combined",
        _ => "",
    };
    format!(
        "{} log: {} records, {} bytes ({} skipped, {} resyncs{}); {imu}",
        log.format.name(),
        f.records,
        f.bytes,
        f.skipped_bytes,
        f.resyncs,
        if f.truncated_tail { ", truncated" } else { "" }
    )
}
