//! Accelerometer and gyro triads, body FRD. The IMU is sampled when RAW_IMU is sent (like
//! ArduPilot's RAW_IMU, a point sample of the filtered IMU), so Δt is the stream interval.

use nalgebra::Vector3;
use rand::Rng;

use crate::error_model::Triad;
use crate::truth::Truth;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImuModel {
    /// Specific force errors, m/s², per body axis.
    pub accel: Triad,
    /// Angular rate errors, rad/s, per body axis.
    pub gyro: Triad,
}

/// One IMU sample, body FRD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    pub accel_mps2: Vector3<f64>,
    pub gyro_rps: Vector3<f64>,
}

impl ImuModel {
    pub fn sample<R: Rng + ?Sized>(&mut self, truth: &Truth, dt_s: f64, rng: &mut R) -> ImuReading {
        ImuReading {
            accel_mps2: self.accel.measure(&truth.specific_force_mps2, dt_s, rng),
            gyro_rps: self.gyro.measure(&truth.gyro_rps, dt_s, rng),
        }
    }
}
