//! The aided INS: an error-state Kalman filter around the strapdown mechanization.
//! - `state`: the error-state index table (the only place indices are defined).
//! - `config`: noise densities, floors, gates, delays ([filter] in the TOML config).
//! - `nominal`: the whole state and the injection of an estimated error.
//! - `predict`: the error dynamics F, Q and the block-sparse covariance prediction.
//! - `fuse`: the estimator's use of the one gated Joseph update, and the status records.
//! - `history`: the short state history that delayed measurements are compared against.
//! - `align`: levelling, magnetic heading, initial covariance.
//! - `aiding/`: one file per aiding source.
//! - `guard/`: alignment in motion, GPS recovery, IMU clipping, covariance health.
//! - `estimator`: the `Estimator` that ties them together; `events`: what it tells people.
pub mod aiding;
pub mod align;
pub mod config;
pub mod estimator;
pub mod events;
pub mod fuse;
pub mod guard;
pub mod history;
pub mod nominal;
pub mod predict;
pub mod state;

pub use config::{FilterConfig, FilterKind};
pub use estimator::Estimator;
pub use events::{Event, Severity};
