//! # mavins — a strapdown INS with a Kalman aiding filter beside a MAVLink autopilot
//!
//! The layout, edge to core to edge:
//! - [`link`]: the outside world's MAVLink — tlog read/write, decoding into [`sample::Sample`]s
//!   (SI units, one autopilot timeline), encoding [`estimate::Estimate`]s, connections, stream requests.
//! - [`sample`] / [`estimate`]: the vocabulary in and out of the core.
//! - [`ins`] (frames, rotations, WGS-84, mechanization), [`kalman`] (the notes' linear KF and the one
//!   gated Joseph update), [`filter`] (the aided-INS error-state filter, one file per aiding source):
//!   the pure estimator core — no I/O, no wall clock, deterministic.
//! - [`output`]: the outgoing MAVLink stream (estimate messages, status, heartbeat, STATUSTEXT).
//! - [`pipeline`]: decode → estimator → output schedule, the one path live and replay share.
//! - [`replay`] (tlog → core → CSV/tlog), [`daemon`] (live UDP), [`report`] (truth scoring, NEES, plots),
//!   [`calib`] (static fit, Allan deviation), [`config`] (the TOML settings).

pub mod calib;
pub mod config;
pub mod config_check;
pub mod daemon;
pub mod estimate;
pub mod filter;
pub mod ins;
pub mod kalman;
pub mod link;
pub mod output;
pub mod pipeline;
pub mod replay;
pub mod report;
pub mod sample;
pub mod simrun;
