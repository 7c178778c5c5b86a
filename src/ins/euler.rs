//! The lecture notes' INS equations, in body velocities and Euler angles (flat, non-rotating
//! earth, constant gravity), kept as an independent reference for the quaternion mechanization.
//!
//! Equations of motion (notes, "The Equations of Motion for INS"; Stevens & Lewis,
//! *Aircraft Control and Simulation*, eqs. 1.7-18/1.7-20), body FRD, m/s and rad/s, where
//! (a_x, a_y, a_z) is the accelerometer's specific force:
//!   u̇ = a_x − q w + r v − g sin θ
//!   v̇ = a_y − r u + p w + g cos θ sin φ
//!   ẇ = a_z − p v + q u + g cos θ cos φ
//!   φ̇ = p + tan θ (q sin φ + r cos φ)
//!   θ̇ = q cos φ − r sin φ
//!   ψ̇ = sec θ (q sin φ + r cos φ)
//! Navigation equations: [ẋ ẏ ż]ᵀ (NED, m/s) = R_B^I(φ, θ, ψ) [u v w]ᵀ.
//! Singular at θ = ±90°: the quaternion path has no such limit.

use super::rotation::dcm_from_euler;
use nalgebra::Vector3;

/// State of the notes' Euler-angle INS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerState {
    /// Body velocities u, v, w (body FRD, m/s).
    pub uvw: Vector3<f64>,
    /// Roll φ, pitch θ, yaw ψ (rad).
    pub euler: Vector3<f64>,
    /// Position x, y, z in the inertial (NED, flat earth) frame, m.
    pub pos: Vector3<f64>,
}

/// Time derivative of the state for body rates `pqr` (rad/s) and specific force `a` (m/s²).
pub fn derivative(s: &EulerState, pqr: &Vector3<f64>, a: &Vector3<f64>, g: f64) -> EulerState {
    let (p, q, r) = (pqr.x, pqr.y, pqr.z);
    let (u, v, w) = (s.uvw.x, s.uvw.y, s.uvw.z);
    let (phi, theta, psi) = (s.euler.x, s.euler.y, s.euler.z);
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let uvw_dot = Vector3::new(
        a.x - q * w + r * v - g * st,
        a.y - r * u + p * w + g * ct * sf,
        a.z - p * v + q * u + g * ct * cf,
    );
    let euler_dot = Vector3::new(
        p + st / ct * (q * sf + r * cf),
        q * cf - r * sf,
        (q * sf + r * cf) / ct,
    );
    let pos_dot = dcm_from_euler(phi, theta, psi) * s.uvw;
    EulerState {
        uvw: uvw_dot,
        euler: euler_dot,
        pos: pos_dot,
    }
}

fn axpy(s: &EulerState, k: &EulerState, h: f64) -> EulerState {
    EulerState {
        uvw: s.uvw + k.uvw * h,
        euler: s.euler + k.euler * h,
        pos: s.pos + k.pos * h,
    }
}

/// One classical Runge–Kutta step of length `dt` (s) with rates and specific force varying
/// linearly from (`pqr0`, `a0`) to (`pqr1`, `a1`) over the step.
pub fn rk4_step(
    s: &EulerState,
    pqr0: &Vector3<f64>,
    a0: &Vector3<f64>,
    pqr1: &Vector3<f64>,
    a1: &Vector3<f64>,
    g: f64,
    dt: f64,
) -> EulerState {
    let pm = (pqr0 + pqr1) * 0.5;
    let am = (a0 + a1) * 0.5;
    let k1 = derivative(s, pqr0, a0, g);
    let k2 = derivative(&axpy(s, &k1, dt / 2.0), &pm, &am, g);
    let k3 = derivative(&axpy(s, &k2, dt / 2.0), &pm, &am, g);
    let k4 = derivative(&axpy(s, &k3, dt), pqr1, a1, g);
    EulerState {
        uvw: s.uvw + (k1.uvw + k2.uvw * 2.0 + k3.uvw * 2.0 + k4.uvw) * (dt / 6.0),
        euler: s.euler + (k1.euler + k2.euler * 2.0 + k3.euler * 2.0 + k4.euler) * (dt / 6.0),
        pos: s.pos + (k1.pos + k2.pos * 2.0 + k3.pos * 2.0 + k4.pos) * (dt / 6.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_rest_level_specific_force_balances_gravity() {
        let s = EulerState {
            uvw: Vector3::zeros(),
            euler: Vector3::new(0.0, 0.0, 1.0),
            pos: Vector3::zeros(),
        };
        let d = derivative(&s, &Vector3::zeros(), &Vector3::new(0.0, 0.0, -9.8), 9.8);
        assert!(d.uvw.norm() < 1e-12 && d.euler.norm() < 1e-12 && d.pos.norm() < 1e-12);
    }

    #[test]
    fn pure_yaw_rate_turns_heading_only() {
        let s = EulerState {
            uvw: Vector3::new(10.0, 0.0, 0.0),
            euler: Vector3::zeros(),
            pos: Vector3::zeros(),
        };
        let d = derivative(
            &s,
            &Vector3::new(0.0, 0.0, 0.1),
            &Vector3::new(0.0, 1.0, -9.8),
            9.8,
        );
        // Centripetal: v̇ = a_y − r u = 1 − 0.1·10 = 0 keeps a steady turn.
        assert!(d.uvw.norm() < 1e-12);
        assert!((d.euler.z - 0.1).abs() < 1e-12);
        assert!((d.pos.x - 10.0).abs() < 1e-12);
    }
}
