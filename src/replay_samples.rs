//! Replay of a DataFlash (`.BIN`) or ULog (`.ulg`) flight log: its samples through the same
//! pipeline as a tlog's (estimator, output schedule), writing the same CSV and an output tlog of
//! mavins' own messages, and keeping what scoring needs.
//!
//! A log has no receive times: every sample's `rx_us` is its boot time, so truth is placed on
//! the autopilot clock exactly. The output tlog's records are stamped [`OUT_TLOG_EPOCH_US`] +
//! boot time (a tlog needs Unix-epoch stamps; the log's own date is not known to the mapper).

use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::link::dataflash::DfImu;
use crate::link::flight_file::{FileStats, FlightFileError, FlightFormat, SampleFile};
use crate::link::tlog::ReadStats;
use crate::pipeline::Pipeline;
use crate::replay::{
    estimate_rate_hz, Hooks, Progress, ReplayError, ReplayOptions, ReplayResult, Scoring, Sinks,
};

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

impl From<ReplayError> for LogReplayError {
    fn from(e: ReplayError) -> Self {
        match e {
            ReplayError::Write { path, source } => Self::Write { path, source },
            other => Self::Read {
                path: PathBuf::new(),
                source: std::io::Error::other(other.to_string()),
            },
        }
    }
}

/// Replay a DataFlash or ULog file (`format` from [`crate::link::flight_file::detect`]).
pub fn replay_log_file(
    path: &Path,
    format: FlightFormat,
    cfg: &Config,
    opts: &ReplayOptions,
) -> Result<LogReplay, LogReplayError> {
    replay_log_file_with(path, format, cfg, opts, Hooks::default())
}

/// [`replay_log_file`] with hooks attached (the report page's observer, batch progress). The
/// samples go through the same sinks as a tlog's (CSV, output tlog, events, scoring); scoring
/// keeps the flight (a log's samples carry boot time as receive time, so no clock fit is needed).
pub fn replay_log_file_with(
    path: &Path,
    format: FlightFormat,
    cfg: &Config,
    opts: &ReplayOptions,
    hooks: Hooks<'_>,
) -> Result<LogReplay, LogReplayError> {
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    // The one timing table goes with the decode settings, as the pipeline hands it on.
    let decode = crate::link::DecodeConfig {
        delays: cfg.delays.clone(),
        ..cfg.decode.clone()
    };
    let mut src = SampleFile::open(path, format, &decode)?;
    let mut pipeline = Pipeline::new(cfg, estimate_rate_hz(cfg, opts));
    let scoring = Scoring::Collect(Box::default());
    let mut sinks = Sinks::new(cfg, opts, scoring, hooks.observer)?;
    let mut samples = Vec::new();
    let mut progress = Progress::new(size, hooks.bytes_read);
    while src.next_samples(&mut samples) {
        for s in &samples {
            pipeline.push_sample(s, &mut |em| sinks.emitted(em));
            sinks.after_input(OUT_TLOG_EPOCH_US + s.t_us, Some(LOG_SYSTEM_ID))?;
        }
        samples.clear();
        progress.update(src.stats().bytes);
    }
    if let Some(e) = src.io_error() {
        return Err(LogReplayError::Read {
            path: path.to_path_buf(),
            source: std::io::Error::new(e.kind(), e.to_string()),
        });
    }
    let file = src.stats();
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
    let result = sinks.into_result(read, src.decode_stats().clone(), &pipeline)?;
    Ok(LogReplay {
        format,
        dataflash_imu: src.dataflash_imu(),
        result,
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
