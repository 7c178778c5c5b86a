//! mavins-sitl: the built-in simulated vehicle (trajectories with exact truth, sensor error
//! models from the lecture notes, and a MAVLink emitter that speaks like ArduPilot).
//!
//! Layout: `smooth` (C⁴ progress ramps) → `path` (closed-form velocity/acceleration) →
//! `scenario` (the built-in flights) → `attitude` + `truth` (exact, mutually consistent truth on
//! WGS-84). `error_model` (per-axis deterministic + stochastic errors) → `sensors` (IMU, GPS,
//! baro, mag, attitude report). `messages` turns readings into MAVLink, `streams` schedules them
//! and answers SET_MESSAGE_INTERVAL, `simulator` ties it together, `tlog` and `udp` are the two
//! ways out.

pub mod attitude;
pub mod geo;
pub mod path;
pub mod scenario;
pub mod smooth;
pub mod truth;

pub use scenario::{Scenario, Vehicle};
pub use truth::{Origin, Truth, TruthModel};
