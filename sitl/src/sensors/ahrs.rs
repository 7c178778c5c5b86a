//! The autopilot's own attitude estimate (ATTITUDE): truth plus a slowly wandering error per Euler
//! angle (the Gauss–Markov of the error models), standing in for an EKF's residual error. Body
//! rates are reported as the ideal gyro (an EKF sends bias-corrected gyro).

use rand::Rng;

use crate::error_model::ErrorModel;
use crate::truth::Truth;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct AhrsModel {
    /// Errors on roll, pitch, yaw, rad.
    pub roll: ErrorModel,
    pub pitch: ErrorModel,
    pub yaw: ErrorModel,
}

/// Reported attitude: Euler 3-2-1 angles (rad, yaw wrapped to (−π, π]) and body rates (rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeReport {
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    pub rates_rps: nalgebra::Vector3<f64>,
}

impl AhrsModel {
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        truth: &Truth,
        dt_s: f64,
        rng: &mut R,
    ) -> AttitudeReport {
        let (r, p, y) = truth.euler_rpy();
        let yaw = self.yaw.measure(y, dt_s, rng);
        AttitudeReport {
            roll_rad: self.roll.measure(r, dt_s, rng),
            pitch_rad: self.pitch.measure(p, dt_s, rng),
            yaw_rad: (yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI,
            rates_rps: truth.gyro_rps,
        }
    }
}
