//! Aiding sources, one file each: what the measurement is, its model (h, H, R), its gate,
//! and how its status is kept. Each file adds an `on_<source>` handler to the estimator.
pub mod attitude;
pub mod baro;
pub mod flow;
pub mod gps;
pub mod gps_consistency;
pub mod gps_latency;
pub mod mag;
pub mod odometry;
pub mod range;
pub mod vision;
