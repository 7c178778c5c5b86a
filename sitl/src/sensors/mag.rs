//! Magnetometer, body FRD, gauss: B_m = S (C_n^b B^n) + h + e, with soft-iron matrix S,
//! hard-iron offset h, and per-axis errors e (noise, and any of the notes' deterministic terms).

use nalgebra::{Matrix3, Vector3};
use rand::Rng;

use crate::error_model::Triad;
use crate::truth::Truth;

#[derive(Debug, Clone, PartialEq)]
pub struct MagModel {
    /// Hard iron h, gauss, body FRD.
    pub hard_iron_gauss: Vector3<f64>,
    /// Soft iron S (identity = none).
    pub soft_iron: Matrix3<f64>,
    /// Per-axis errors, gauss.
    pub noise: Triad,
}

impl Default for MagModel {
    fn default() -> Self {
        Self {
            hard_iron_gauss: Vector3::zeros(),
            soft_iron: Matrix3::identity(),
            noise: Triad::default(),
        }
    }
}

impl MagModel {
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        truth: &Truth,
        field_ned_gauss: &Vector3<f64>,
        dt_s: f64,
        rng: &mut R,
    ) -> Vector3<f64> {
        let b_body = truth.q_nb.inverse() * field_ned_gauss;
        let distorted = self.soft_iron * b_body + self.hard_iron_gauss;
        self.noise.measure(&distorted, dt_s, rng)
    }
}
