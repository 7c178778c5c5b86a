//! # mavins — a strapdown INS with a Kalman aiding filter beside a MAVLink autopilot
//!
//! The layout, edge to core to edge:
//! - [`link`]: the outside world's MAVLink — framing, tlog read/write, decoding into
//!   [`sample::Sample`]s (SI units, one autopilot timeline; `link/decode/` holds one file per message
//!   family: IMU, GNSS, air data and compass, external aiding, the autopilot's own estimate, truth),
//!   encoding [`estimate::Estimate`]s.
//! - [`sample`] / [`estimate`]: the vocabulary in and out of the core.
//! - [`ins`] (frames, rotations, WGS-84, mechanization), [`kalman`] (the notes' linear KF and the one
//!   gated Joseph update), [`filter`] (the aided-INS error-state filter, one file per aiding source):
//!   the pure estimator core — no I/O, no wall clock, never reads truth, deterministic; it names
//!   nothing of the edge (`tests/core_isolation.rs` checks this and that the top-level modules
//!   import each other without circles).
//! - [`output`]: the outgoing MAVLink stream (estimate messages, status, heartbeat, STATUSTEXT).
//! - [`pipeline`]: decode → estimator → output schedule, the one path live and replay share.
//! - [`replay`] (tlog → core → CSV/tlog; [`replay_samples`] the same from DataFlash/ULog logs;
//!   `replay_decode` and `replay_offload` the file replay's reading-and-decoding and
//!   CSV-and-scoring threads beside the estimator's), [`daemon`] (live links: UDP, TCP, serial; stream
//!   requests; one pipeline per vehicle seen; `--route` forwarding; our component's parameters and
//!   commands), [`report`] (truth scoring, NEES, plots), [`calib`] (static fit, Allan deviation),
//!   [`config`] (the TOML settings, one table per part; `[daemon]`'s type lives in `config/daemon.rs`).
//! - `simrun` (cargo feature `sim`, on by default): the built-in simulated vehicle (`mavins-sitl`)
//!   flown through the daemon or a replay and scored against exact truth (`mavins sim`). The flight
//!   daemon builds without it: `cargo build --release --no-default-features --bin mavins`.
//!
//! `docs/architecture-edge.md` describes the edge's files, how to add a message or a log format,
//! and the feature flags.

pub mod calib;
pub mod config;
pub mod daemon;
pub mod estimate;
pub mod filter;
pub mod ins;
pub mod kalman;
pub mod link;
pub mod output;
pub mod pipeline;
pub mod replay;
mod replay_decode;
mod replay_offload;
pub mod replay_samples;
pub mod report;
pub mod sample;
#[cfg(feature = "sim")]
pub mod simrun;
