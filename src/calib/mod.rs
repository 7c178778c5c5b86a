//! Sensor calibration and the notes' thermometer example, free of I/O:
//! - `static_fit`: least-squares bias + linear drift with standard errors (static case).
//! - `thermometers`: the notes' biased vs noisy thermometers, static fit and a bias-tracking KF.
pub mod static_fit;
pub mod thermometers;
