//! Rotations. Quaternions are Hamilton, scalar first, and `q_nb` rotates body FRD → NED
//! (v_n = q_nb · v_b). Euler angles are 3-2-1 (yaw ψ, pitch θ, roll φ) and only used at the edges.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Skew-symmetric matrix [v×] so that [v×] w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Quaternion of a rotation vector φ (rad): exp(φ/2), exact for any angle
/// (Titterton & Weston, *Strapdown Inertial Navigation Technology*, 2nd ed., §11.2.5).
pub fn quat_from_rotvec(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    let angle = phi.norm();
    if angle < 1e-2 {
        // Taylor series of cos(θ/2) and sin(θ/2)/θ to 4th order in θ/2: the next terms are below
        // (5e-3)⁶/720 ≈ 2e-17, so this is exact in f64, cheaper than sin/cos, and fine at 0
        // (an IMU step at 200 Hz turns by less than 0.01 rad up to 2 rad/s).
        let h2 = 0.25 * angle * angle;
        let c = 1.0 - h2 / 2.0 + h2 * h2 / 24.0;
        let s = 0.5 * (1.0 - h2 / 6.0 + h2 * h2 / 120.0);
        UnitQuaternion::new_unchecked(Quaternion::new(c, s * phi.x, s * phi.y, s * phi.z))
    } else {
        let half = 0.5 * angle;
        let s = half.sin() / angle;
        UnitQuaternion::new_unchecked(Quaternion::new(half.cos(), s * phi.x, s * phi.y, s * phi.z))
    }
}

/// The third (z; NED down for `q_nb`) component of q · v, the same number to the bit as
/// `(q * v).z`: nalgebra's rotation of a vector, v' = v + w t + q⃗ × t with t = 2 q⃗ × v (its
/// evaluation order, (t w + q⃗ × t) + v), with only the cross-product terms z needs.
#[inline]
pub fn rotate_z(q: &UnitQuaternion<f64>, v: &Vector3<f64>) -> f64 {
    let (x, y, z, w) = (q.i, q.j, q.k, q.w);
    let tx = (y * v.z - z * v.y) * 2.0;
    let ty = (z * v.x - x * v.z) * 2.0;
    let tz = (x * v.y - y * v.x) * 2.0;
    (tz * w + (x * ty - y * tx)) + v.z
}

/// Rotation vector of a unit quaternion (the inverse of `quat_from_rotvec`), rad.
pub fn rotvec_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// Quaternion body → NED from Euler 3-2-1 angles (rad): q = q_z(ψ) q_y(θ) q_x(φ).
pub fn quat_from_euler(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// Euler 3-2-1 angles (roll, pitch, yaw), rad, yaw in (−π, π].
pub fn euler_from_quat(q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    q.euler_angles()
}

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut w = a % two_pi;
    if w <= -std::f64::consts::PI {
        w += two_pi;
    } else if w > std::f64::consts::PI {
        w -= two_pi;
    }
    w
}

/// The notes' body → inertial rotation matrix R_B^I for 3-2-1 Euler angles, written out
/// element by element as in the navigation equations (ẋ = u cθcψ + v(sφsθcψ − cφsψ) + …).
pub fn dcm_from_euler(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sf, cf) = roll.sin_cos();
    let (st, ct) = pitch.sin_cos();
    let (sp, cp) = yaw.sin_cos();
    Matrix3::new(
        ct * cp,
        sf * st * cp - cf * sp,
        cf * st * cp + sf * sp,
        ct * sp,
        st * sf * sp + cf * cp,
        cf * st * sp - sf * cp,
        -st,
        sf * ct,
        cf * ct,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_z_is_the_z_of_the_rotation_to_the_bit() {
        for k in 0..200 {
            let t = k as f64;
            let q = quat_from_euler(
                0.3 * (0.7 * t).sin(),
                -0.4 * (0.3 * t).cos(),
                0.05 * t - 3.0,
            );
            let v = Vector3::new((1.3 * t).sin() * 1e-2, -(0.9 * t).cos(), 0.2 * t - 7.0);
            assert_eq!(rotate_z(&q, &v).to_bits(), (q * v).z.to_bits(), "k = {k}");
        }
    }

    #[test]
    fn rotvec_round_trip() {
        for phi in [
            Vector3::new(0.1, -0.2, 0.3),
            Vector3::new(1e-12, 0.0, 0.0),
            Vector3::new(2.5, 1.0, -0.4),
        ] {
            let q = quat_from_rotvec(&phi);
            assert!((rotvec_from_quat(&q) - phi).norm() < 1e-12);
            let expected = UnitQuaternion::from_scaled_axis(phi);
            assert!(q.angle_to(&expected) < 1e-12);
        }
    }

    #[test]
    fn notes_dcm_equals_quaternion_rotation() {
        let (r, p, y) = (0.3, -0.4, 2.0);
        let dcm = dcm_from_euler(r, p, y);
        let q = quat_from_euler(r, p, y);
        assert!((dcm - q.to_rotation_matrix().into_inner()).norm() < 1e-12);
        let (r2, p2, y2) = euler_from_quat(&q);
        assert!((r - r2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (y - y2).abs() < 1e-12);
    }

    #[test]
    fn wrap() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_pi(7.0) - (7.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }
}
