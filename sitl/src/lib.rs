//! mavins-sitl: the built-in simulated vehicle (trajectories with exact truth, sensor error
//! models from the lecture notes, and a MAVLink emitter that speaks like ArduPilot).
//!
//! Layout: `smooth` (C⁴ progress ramps) → `path` (closed-form velocity/acceleration) →
//! `scenario` (the built-in flights) → `attitude` + `truth` (exact, mutually consistent truth on
//! WGS-84, `geo`), leaning into the `wind` and multirotor drag (`air`) when the air moves.
//! `error_model` (per-axis deterministic + stochastic errors) → `sensors` (IMU, GPS, baro, mag,
//! pitot, attitude report; `atmosphere`, `magfield`) with `faults` injected into GPS.
//! `messages` turns readings into MAVLink, `streams` schedules them and answers
//! SET_MESSAGE_INTERVAL, `simulator` ties it together, `tlog` and `udp` are the two ways out;
//! `fleet` derives several vehicles (system ids, seeds, homes) for one UDP stream.
//!
//! ```no_run
//! use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator};
//! let mut sim = Simulator::new(SimConfig::new(Scenario::Box, 7, NoiseProfile::Realistic))?;
//! for (t, _header, msg) in sim.step_until(1.0) {
//!     println!("{t:.3} {msg:?} truth alt {:.2}", sim.truth_at(t).alt_msl_m);
//! }
//! sim.write_tlog(std::path::Path::new("box.tlog"))?;
//! # Ok::<(), mavins_sitl::SitlError>(())
//! ```

pub mod air;
pub mod atmosphere;
pub mod attitude;
pub mod cli;
pub mod error;
pub mod error_model;
pub mod faults;
pub mod fleet;
pub mod geo;
pub mod magfield;
pub mod messages;
pub mod path;
pub mod scenario;
pub mod sensors;
pub mod simulator;
pub mod smooth;
pub mod streams;
pub mod tlog;
pub mod truth;
pub mod udp;
pub mod wind;

pub use air::{AirModel, DragModel};
pub use error::SitlError;
pub use error_model::{Deterministic, ErrorModel, Stochastic, Triad};
pub use faults::{Faults, GpsGlitch, SpoofRamp, TimeWindow};
pub use fleet::fleet_configs;
pub use magfield::MagneticField;
pub use scenario::{Scenario, Vehicle, GROUND_ALIGN_S};
pub use sensors::{CompassErrors, NoiseProfile, SensorModels};
pub use simulator::{Emitted, SimConfig, Simulator, DEFAULT_EPOCH_US};
pub use streams::{Stream, StreamRates};
pub use tlog::{encode_frame, TlogSummary};
pub use truth::{Origin, Truth, TruthModel};
pub use udp::{UdpOptions, UdpSummary};
pub use wind::{WindConfig, WindField};
