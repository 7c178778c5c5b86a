//! Kalman filtering building blocks, free of I/O.
//! - `update`: the one gated, Joseph-form measurement update (used by every filter here).
//! - `chi2`: chi-square CDF and quantiles for gates and NEES/NIS bounds.
pub mod chi2;
pub mod dare;
pub mod linear;
pub mod simon;
pub mod update;
