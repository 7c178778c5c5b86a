//! Attitude truth from a path: body FRD → NED, built from the path's acceleration and heading.
//!
//! * Copter: thrust is along −z_body, so z_body = −(a − g)/|a − g| (NED); the nose is the
//!   normal to z_body in the vertical plane of the yaw ψ (so the Euler yaw is ψ). The specific
//!   force of a drag-free rotor vehicle then lies on the body z axis.
//! * Plane: x of the flight-path frame along the velocity (course ψ, flight-path angle γ), y
//!   normal to both the velocity and the specific force (a coordinated turn: no lateral specific
//!   force, so the bank is φ = atan(V ψ̇ / g) in a level turn), then the nose is raised by the
//!   angle of attack α about that y axis.
//!
//! The reference gravity `g_ref` (NED, m/s²) used to shape the attitude is a constant of the
//! scenario; the exact local gravity, Coriolis and transport terms enter the specific force in
//! [`crate::truth`], so the body axes need not absorb them.
//!
//! Body rates relative to NED are the derivative of this attitude, taken by a 5-point central
//! stencil on the rotation vector of q(t)⁻¹ q(t+τ) (truncation O(τ⁴)).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::path::{Kinematics, Path};

/// Stencil step for the body-rate derivative, s: truncation ~τ⁴ ω⁵ ≈ 1e-12 rad/s, rounding
/// ~1e-16/τ ≈ 1e-13 rad/s.
const RATE_STEP_S: f64 = 2e-3;

fn from_axes(x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    // Columns of C_b^n are the body axes resolved in NED.
    let m = Matrix3::from_columns(&[x, y, z]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// Copter attitude from NED acceleration (m/s²), yaw (rad) and reference gravity (NED, m/s²).
pub fn copter_attitude(
    accel_ned: &Vector3<f64>,
    yaw_rad: f64,
    g_ref: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let z = -(accel_ned - g_ref).normalize();
    // x_b = y_c × z_b with y_c = (−sin ψ, cos ψ, 0): the nose stays in the vertical plane of the
    // heading, so the 3-2-1 Euler yaw is exactly ψ (as in PX4's thrust-vector-to-attitude).
    let y_c = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let x = y_c.cross(&z).normalize();
    from_axes(x, z.cross(&x), z)
}

/// Plane attitude from the kinematics and reference gravity (NED, m/s²).
pub fn plane_attitude(k: &Kinematics, g_ref: &Vector3<f64>) -> UnitQuaternion<f64> {
    let v_h = k.vel_ned.xy().norm();
    // Flight-path angle γ (positive climbing); 0 on the ground where v_D = 0.
    let gamma = (-k.vel_ned.z).atan2(v_h);
    let (sg, cg) = gamma.sin_cos();
    let (sp, cp) = k.heading_rad.sin_cos();
    let x_f = Vector3::new(cg * cp, cg * sp, -sg);
    let z_ref = -(k.accel_ned - g_ref).normalize();
    let y_f = z_ref.cross(&x_f).normalize();
    let z_f = x_f.cross(&y_f);
    // Nose up by α about y: x_b = cos α x_f − sin α z_f, z_b = sin α x_f + cos α z_f.
    let (sa, ca) = k.aoa_rad.sin_cos();
    from_axes(x_f * ca - z_f * sa, y_f, x_f * sa + z_f * ca)
}

/// Attitude of a path at `t_s`.
pub fn attitude_at(path: &Path, t_s: f64, g_ref: &Vector3<f64>) -> UnitQuaternion<f64> {
    let k = path.kinematics(t_s);
    match path {
        Path::Copter(_) => copter_attitude(&k.accel_ned, k.heading_rad, g_ref),
        Path::Plane(_) => plane_attitude(&k, g_ref),
    }
}

/// Body rate relative to NED, ω_nb^b (body FRD, rad/s), as the time derivative of the attitude:
/// q(t+τ) = q(t) ⊗ exp(ω τ / 2) to first order.
pub fn body_rate_at(path: &Path, t_s: f64, g_ref: &Vector3<f64>) -> Vector3<f64> {
    let q0 = attitude_at(path, t_s, g_ref);
    let phi = |tau: f64| (q0.inverse() * attitude_at(path, t_s + tau, g_ref)).scaled_axis();
    let h = RATE_STEP_S;
    (8.0 * (phi(h) - phi(-h)) - (phi(2.0 * h) - phi(-2.0 * h))) / (12.0 * h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_copter_at_rest_has_the_commanded_yaw() {
        let g = Vector3::new(0.0, 0.0, 9.8);
        let q = copter_attitude(&Vector3::zeros(), 0.7, &g);
        let (r, p, y) = q.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12 && (y - 0.7).abs() < 1e-12);
    }

    #[test]
    fn level_coordinated_turn_banks_by_atan_v_psidot_over_g() {
        let g = Vector3::new(0.0, 0.0, 9.8);
        // 20 m/s north, turning right at 0.3 rad/s: centripetal acceleration 6 m/s² east.
        let k = Kinematics {
            vel_ned: Vector3::new(20.0, 0.0, 0.0),
            accel_ned: Vector3::new(0.0, 6.0, 0.0),
            heading_rad: 0.0,
            aoa_rad: 0.0,
        };
        let q = plane_attitude(&k, &g);
        let (roll, pitch, yaw) = q.euler_angles();
        let bank = (6.0f64 / 9.8).atan();
        assert!((roll - bank).abs() < 1e-9, "{roll} vs {bank}");
        assert!(yaw.abs() < 1e-9 && pitch.abs() < 1e-9);
        // No lateral specific force in the body frame.
        let f_b = q.inverse() * (k.accel_ned - g);
        assert!(f_b.y.abs() < 1e-12, "{f_b}");
    }
}
