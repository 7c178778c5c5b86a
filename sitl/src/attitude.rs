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
//! In moving air ([`AirState`]): a copter's thrust must also cancel the body-frame drag of
//! [`crate::air::DragModel`], so z_body = −(a − g − C_b^n f_drag)/|…|, solved by Newton's method
//! (f_drag depends on the attitude through v_rel,body); a plane's flight-path frame follows the velocity relative to the
//! air (v − w, so it crabs into a cross-wind and the sideslip relative to the air stays zero).
//! Both blend in with [`AirState::airborne`]: on the ground the ground holds the vehicle.
//!
//! Body rates relative to NED are the derivative of this attitude, taken by a 5-point central
//! stencil on the rotation vector of q(t)⁻¹ q(t+τ) (truncation O(τ⁴)).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::air::DragModel;
use crate::path::{Kinematics, Path};

/// Stencil step for the body-rate derivative, s: truncation ~τ⁴ ω⁵ ≈ 1e-12 rad/s, rounding
/// ~1e-16/τ ≈ 1e-13 rad/s.
const RATE_STEP_S: f64 = 2e-3;

/// Most Newton steps of the copter's lean into the drag (3–5 reach the tolerance).
const DRAG_ITERATIONS: usize = 20;
/// Stop once the thrust balance is met to this fraction of |a − g| (≈ 1e-13 rad of attitude).
const DRAG_TOLERANCE: f64 = 1e-13;

/// The air at one instant, as the attitude model needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirState {
    /// Wind velocity, NED, m/s.
    pub wind_ned: Vector3<f64>,
    /// 0 on the ground … 1 in free flight ([`crate::air::AirModel::airborne`]).
    pub airborne: f64,
    /// Air density, kg/m³.
    pub density_kg_m3: f64,
    /// Multirotor drag, if modelled.
    pub drag: Option<DragModel>,
}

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
    copter_attitude_from_thrust(&(accel_ned - g_ref), yaw_rad)
}

/// Copter attitude with body z along −`thrust_ned` (the thrust specific force, NED, m/s²) and
/// the nose in the vertical plane of `yaw_rad`.
fn copter_attitude_from_thrust(thrust_ned: &Vector3<f64>, yaw_rad: f64) -> UnitQuaternion<f64> {
    let z = -thrust_ned.normalize();
    // x_b = y_c × z_b with y_c = (−sin ψ, cos ψ, 0): the nose stays in the vertical plane of the
    // heading, so the 3-2-1 Euler yaw is exactly ψ (as in PX4's thrust-vector-to-attitude).
    let y_c = Vector3::new(-yaw_rad.sin(), yaw_rad.cos(), 0.0);
    let x = y_c.cross(&z).normalize();
    from_axes(x, z.cross(&x), z)
}

/// Plane attitude from the kinematics and reference gravity (NED, m/s²).
pub fn plane_attitude(k: &Kinematics, g_ref: &Vector3<f64>) -> UnitQuaternion<f64> {
    plane_attitude_along(&k.vel_ned, k.heading_rad, k, g_ref)
}

/// Plane attitude whose flight-path frame follows `vel_ned` (m/s) on course `course_rad`.
fn plane_attitude_along(
    vel_ned: &Vector3<f64>,
    course_rad: f64,
    k: &Kinematics,
    g_ref: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let v_h = vel_ned.xy().norm();
    // Flight-path angle γ (positive climbing); 0 on the ground where v_D = 0.
    let gamma = (-vel_ned.z).atan2(v_h);
    let (sg, cg) = gamma.sin_cos();
    let (sp, cp) = course_rad.sin_cos();
    let x_f = Vector3::new(cg * cp, cg * sp, -sg);
    let z_ref = -(k.accel_ned - g_ref).normalize();
    let y_f = z_ref.cross(&x_f).normalize();
    let z_f = x_f.cross(&y_f);
    // Nose up by α about y: x_b = cos α x_f − sin α z_f, z_b = sin α x_f + cos α z_f.
    let (sa, ca) = k.aoa_rad.sin_cos();
    from_axes(x_f * ca - z_f * sa, y_f, x_f * sa + z_f * ca)
}

/// Copter attitude in moving air: the thrust balances a − g and the drag (module comment).
///
/// The thrust specific force u (NED) solves u = G(u) := (a − g) − C_b^n(u) f_drag(C_n^b(u) v_rel)
/// (the attitude follows from u and the yaw); solved by Newton's method on r(u) = u − G(u) with a
/// central-difference Jacobian, starting from the drag-free thrust. Plain fixed-point iteration
/// is not enough: at strong tilt the body-z air velocity turns into body-x drag fast enough that
/// it stops contracting.
pub fn copter_attitude_in_air(
    k: &Kinematics,
    g_ref: &Vector3<f64>,
    air: &AirState,
) -> UnitQuaternion<f64> {
    let f_n = k.accel_ned - g_ref;
    let yaw = k.heading_rad;
    let Some(drag) = air.drag.filter(|_| air.airborne > 0.0) else {
        return copter_attitude_from_thrust(&f_n, yaw);
    };
    let v_rel = k.vel_ned - air.wind_ned;
    let g = |u: &Vector3<f64>| {
        let q = copter_attitude_from_thrust(u, yaw);
        f_n - q
            * (drag.specific_force_body(&(q.inverse() * v_rel), air.density_kg_m3) * air.airborne)
    };
    let tolerance = DRAG_TOLERANCE * f_n.norm().max(1.0);
    let mut u = f_n;
    for _ in 0..DRAG_ITERATIONS {
        let r = u - g(&u);
        if r.norm() < tolerance {
            break;
        }
        let h = 1e-6 * u.norm().max(1.0);
        let mut jac = Matrix3::identity();
        for i in 0..3 {
            let du = Vector3::ith(i, h);
            let column = (g(&(u + du)) - g(&(u - du))) / (2.0 * h);
            jac.set_column(i, &(Vector3::ith(i, 1.0) - column));
        }
        // A singular Jacobian (never met in the built-in flights) falls back to a plain step.
        u -= jac.lu().solve(&r).unwrap_or(r);
    }
    copter_attitude_from_thrust(&u, yaw)
}

/// Plane attitude in moving air: the flight-path frame follows v − airborne · w.
pub fn plane_attitude_in_air(
    k: &Kinematics,
    g_ref: &Vector3<f64>,
    air: &AirState,
) -> UnitQuaternion<f64> {
    if air.airborne <= 0.0 {
        return plane_attitude(k, g_ref);
    }
    let v_air = k.vel_ned - air.wind_ned * air.airborne;
    plane_attitude_along(&v_air, v_air.y.atan2(v_air.x), k, g_ref)
}

/// Attitude of a path's kinematics `k` in the air `air`.
pub fn attitude_in_air(
    path: &Path,
    k: &Kinematics,
    g_ref: &Vector3<f64>,
    air: &AirState,
) -> UnitQuaternion<f64> {
    match path {
        Path::Copter(_) => copter_attitude_in_air(k, g_ref, air),
        Path::Plane(_) => plane_attitude_in_air(k, g_ref, air),
    }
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
    rate_of(|t| attitude_at(path, t, g_ref), t_s)
}

/// Body rate ω_nb^b (rad/s) of any smooth attitude history `att` at `t_s` (5-point stencil).
pub fn rate_of(att: impl Fn(f64) -> UnitQuaternion<f64>, t_s: f64) -> Vector3<f64> {
    let q0 = att(t_s);
    let phi = |tau: f64| (q0.inverse() * att(t_s + tau)).scaled_axis();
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
