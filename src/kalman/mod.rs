//! Kalman filtering building blocks, free of I/O.
//! - `update`: the one gated, Joseph-form measurement update (used by every filter here).
//! - `chi2`: chi-square CDF and quantiles for gates and NEES/NIS bounds.
//! - `wide`: the covariance kernels run with the CPU's wider vector instructions when it has them.
//! - `joseph_column`: one column of the update's Joseph sum with its health test, plain and AVX2.
pub mod chi2;
pub mod dare;
mod joseph_column;
pub mod linear;
pub mod simon;
pub mod update;
pub mod wide;
