//! Sensor calibration and the notes' thermometer example, free of I/O:
//! - `series`: an IMU stretch as columns, from decoded samples or a CSV file.
//! - `stationary`: the longest still stretch (windowed variance thresholds).
//! - `static_fit`: least-squares bias + linear drift with standard errors (static case).
//! - `allan`: overlapping Allan deviation and the noise terms read from its slopes.
//! - `imu_calibration`: all of the above per axis, and the filter's `[filter]` noise keys.
//! - `drag_fit`: the multirotor drag coefficients and a constant wind from a GPS-aided flight
//!   (`mavins calibrate drag`).
//! - `thermometers`: the notes' biased vs noisy thermometers, static fit and a bias-tracking KF.
pub mod allan;
pub mod drag_fit;
pub mod imu_calibration;
pub mod series;
pub mod static_fit;
pub mod stationary;
pub mod thermometers;
