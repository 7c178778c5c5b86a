//! Format-free unit conversions shared by the family decoders (and by any other log format's
//! decoder): degE7 angles, MAVLink quaternions and Euler angles, covariance diagonals, g.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::ins::rotation;
use crate::link::covariance::upper_index;

/// Standard gravity, m/s² per g (CGPM 1901; the MAVLink "mG" unit).
pub const STANDARD_GRAVITY: f64 = 9.80665;
/// A `time_usec` above this is Unix time, not time since boot (2001-09-09 in Unix µs).
pub const UNIX_TIME_US: u64 = 1_000_000_000_000_000;

/// degE7 → rad.
pub fn deg_e7_to_rad(v: i32) -> f64 {
    (f64::from(v) * 1e-7).to_radians()
}

/// MAVLink quaternion [w, x, y, z] → unit quaternion; NaN when its norm is not usable.
pub fn quat_wxyz(q: [f32; 4]) -> UnitQuaternion<f64> {
    let q = Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    );
    if (q.norm() - 1.0).abs() < 0.1 {
        UnitQuaternion::from_quaternion(q)
    } else {
        UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0))
    }
}

/// ATTITUDE / SIMSTATE Euler 3-2-1 angles (f32 rad) → body → NED quaternion.
pub fn quat_from_euler(roll: f32, pitch: f32, yaw: f32) -> UnitQuaternion<f64> {
    rotation::quat_from_euler(f64::from(roll), f64::from(pitch), f64::from(yaw))
}

pub fn v3(x: impl Into<f64>, y: impl Into<f64>, z: impl Into<f64>) -> Vector3<f64> {
    Vector3::new(x.into(), y.into(), z.into())
}

/// 1-σ of the first three states from a row-major upper-triangle covariance, `None` when unknown
/// (NaN first element) or not positive.
pub fn diagonal_sigma(packed: &[f32], n: usize) -> Option<Vector3<f64>> {
    let var = Vector3::from_fn(|i, _| f64::from(packed[upper_index(n, i, i)]));
    var.iter()
        .all(|v| v.is_finite() && *v > 0.0)
        .then(|| var.map(f64::sqrt))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deg_e7_is_degrees_times_ten_million() {
        // Canberra SITL home, −35.3632621° (ArduPilot's default location).
        let r = deg_e7_to_rad(-353_632_621);
        assert!((r.to_degrees() + 35.363_262_1).abs() < 1e-12);
        assert_eq!(deg_e7_to_rad(1_800_000_000), std::f64::consts::PI);
    }

    #[test]
    fn euler_to_quaternion_is_body_to_ned_321() {
        // Yaw 90° only: body x (forward) points east.
        let q = quat_from_euler(0.0, 0.0, std::f32::consts::FRAC_PI_2);
        let east = q * Vector3::x();
        assert!((east - Vector3::y()).norm() < 1e-6);
        // Pitch 90° (nose up): body x points up = −D.
        let q = quat_from_euler(0.0, std::f32::consts::FRAC_PI_2, 0.0);
        assert!((q * Vector3::x() + Vector3::z()).norm() < 1e-6);
    }

    #[test]
    fn quaternion_is_w_first_and_rejected_when_not_unit() {
        // 90° about body z, [w, x, y, z] = [cos 45°, 0, 0, sin 45°]: x → y.
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let q = quat_wxyz([h, 0.0, 0.0, h]);
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-6);
        // All zeros (a sender that fills nothing) is not a rotation.
        assert!(quat_wxyz([0.0; 4]).w.is_nan());
    }

    #[test]
    fn diagonal_sigma_reads_the_upper_triangle_diagonal() {
        // 6 × 6 upper triangle, 21 values: diagonal (0,0), (1,1), (2,2) at 0, 6, 11.
        let mut packed = [0.0f32; 21];
        packed[0] = 4.0;
        packed[6] = 9.0;
        packed[11] = 16.0;
        let s = diagonal_sigma(&packed, 6).expect("known");
        assert_eq!(s, Vector3::new(2.0, 3.0, 4.0));
        packed[0] = f32::NAN;
        assert!(diagonal_sigma(&packed, 6).is_none(), "NaN first = unknown");
    }
}
