//! Guards that keep the estimator uncertain rather than confidently wrong, and never stuck.
//! Each depends only on the state layout, the nominal state, `ins` and `sample`:
//! - `motion_align`: attitude and velocity from GPS, specific force and compass in motion.
//! - `gps_recovery`: when to reset onto a GPS the filter has been rejecting.
pub mod gps_recovery;
pub mod motion_align;
