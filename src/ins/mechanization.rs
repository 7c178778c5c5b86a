//! Strapdown mechanization in the local NED frame over the WGS-84 ellipsoid.
//!
//! Inputs are *point samples* of angular rate and specific force (RAW_IMU, HIGHRES_IMU), not
//! integrals, so over each interval [t₀, t₁] both are taken to vary linearly between the two
//! samples and the increments are integrated in closed form (Savage, *Strapdown Analytics*,
//! §7–8; Titterton & Weston §11.2):
//!   Δθ = ½(ω₀+ω₁)T,   φ = Δθ + (1/12)(ω₀ × ω₁)T²                 coning (Bortz, 1st order)
//!   Δv = ½(f₀+f₁)T + ∫₀ᵀ θ(t) × f(t) dt                            rotation + sculling
//! Attitude: q_nb ← exp(−ω_in T) ⊗ q_nb ⊗ exp(φ), ω_in = ω_ie + ω_en (NED, rad/s).
//! Velocity (NED, m/s): v ← v + C_nb Δv + [g − (2ω_ie + ω_en) × v] T (Groves eq. 5.54).
//! Position: φ̇ = v_N/(R_N+h), λ̇ = v_E/((R_E+h) cos φ), ḣ = −v_D (Groves eq. 5.56),
//! with trapezoidal velocity.

use super::earth;
use super::rotation::quat_from_rotvec;
use nalgebra::{UnitQuaternion, Vector3};

/// The nominal navigation state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height, m — on the same datum as the aiding that set it (MSL for GPS_RAW_INT).
    pub h_m: f64,
    /// NED velocity, m/s.
    pub v_ned: Vector3<f64>,
    /// Body FRD → NED.
    pub q_nb: UnitQuaternion<f64>,
}

/// What the mechanization includes; the flat, non-rotating variant matches the notes' equations
/// (and simulators that do not model the earth's rotation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MechanizationOptions {
    pub earth_rate: bool,
    pub transport_rate: bool,
    /// `None` uses WGS-84 normal gravity at the current position; `Some(g)` a constant, m/s².
    pub constant_gravity: Option<f64>,
}

impl Default for MechanizationOptions {
    fn default() -> Self {
        Self {
            earth_rate: true,
            transport_rate: true,
            constant_gravity: None,
        }
    }
}

/// Integrated IMU increments over one interval, in the body frame at the interval's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuIncrement {
    /// Coning-corrected rotation vector, rad.
    pub phi: Vector3<f64>,
    /// Velocity increment with rotation and sculling terms, m/s.
    pub dv: Vector3<f64>,
    /// Mean specific force over the interval, body, m/s².
    pub f_mean: Vector3<f64>,
    pub dt: f64,
}

/// Closed-form increments for rate and specific force varying linearly from (ω₀, f₀) to (ω₁, f₁)
/// over `dt` seconds. With a = ω₀, b = (ω₁−ω₀)/T, c = f₀, d = (f₁−f₀)/T and θ(t) = a t + b t²/2:
/// ∫₀ᵀ θ × f dt = a×c T²/2 + a×d T³/3 + b×c T³/6 + b×d T⁴/8.
pub fn increments(
    w0: &Vector3<f64>,
    f0: &Vector3<f64>,
    w1: &Vector3<f64>,
    f1: &Vector3<f64>,
    dt: f64,
) -> ImuIncrement {
    let t2 = dt * dt;
    let dtheta = (w0 + w1) * (0.5 * dt);
    let phi = dtheta + w0.cross(w1) * (t2 / 12.0);
    let a = w0;
    let b = (w1 - w0) / dt;
    let c = f0;
    let d = (f1 - f0) / dt;
    let rot_scul = a.cross(c) * (t2 / 2.0)
        + a.cross(&d) * (t2 * dt / 3.0)
        + b.cross(c) * (t2 * dt / 6.0)
        + b.cross(&d) * (t2 * t2 / 8.0);
    let f_mean = (f0 + f1) * 0.5;
    ImuIncrement {
        phi,
        dv: f_mean * dt + rot_scul,
        f_mean,
        dt,
    }
}

/// Gravity (NED, m/s²) at the state's position under the chosen model.
pub fn gravity(s: &NavState, opt: &MechanizationOptions) -> Vector3<f64> {
    gravity_at(&earth::Local::at(s.lat_rad), s.h_m, opt)
}

/// Gravity (NED, m/s²) at height `h_m` above the ellipsoid at a latitude's [`earth::Local`].
fn gravity_at(local: &earth::Local, h_m: f64, opt: &MechanizationOptions) -> Vector3<f64> {
    Vector3::new(
        0.0,
        0.0,
        opt.constant_gravity
            .unwrap_or_else(|| local.normal_gravity(h_m)),
    )
}

/// Propagate the nominal state by one interval of increments.
pub fn propagate(s: &NavState, inc: &ImuIncrement, opt: &MechanizationOptions) -> NavState {
    let dt = inc.dt;
    let local = earth::Local::at(s.lat_rad);
    let w_ie = if opt.earth_rate {
        local.earth_rate_ned()
    } else {
        Vector3::zeros()
    };
    let w_en = if opt.transport_rate {
        local.transport_rate_ned(s.h_m, &s.v_ned)
    } else {
        Vector3::zeros()
    };
    let g_n = gravity_at(&local, s.h_m, opt);
    // Velocity in NED with the attitude at the interval's start (Groves eq. 5.54).
    let coriolis = (w_ie * 2.0 + w_en).cross(&s.v_ned);
    let v_new = s.v_ned + s.q_nb * inc.dv + (g_n - coriolis) * dt;
    // Attitude: body rotation on the right, navigation-frame rotation on the left.
    let q_body = quat_from_rotvec(&inc.phi);
    let q_nav = quat_from_rotvec(&(-(w_ie + w_en) * dt));
    let mut q_new = q_nav * s.q_nb * q_body;
    q_new.renormalize_fast();
    // Position with trapezoidal velocity.
    let v_mid = (s.v_ned + v_new) * 0.5;
    let h_new = s.h_m - v_mid.z * dt;
    let (mn, me) = local.metres_per_radian(0.5 * (s.h_m + h_new));
    NavState {
        lat_rad: s.lat_rad + v_mid.x / mn * dt,
        lon_rad: s.lon_rad + v_mid.y / me * dt,
        h_m: h_new,
        v_ned: v_new,
        q_nb: q_new,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::euler::{rk4_step, EulerState};
    use crate::ins::rotation::quat_from_euler;

    fn flat() -> MechanizationOptions {
        MechanizationOptions {
            earth_rate: false,
            transport_rate: false,
            constant_gravity: Some(9.80665),
        }
    }

    #[test]
    fn stationary_level_stays_put_with_wgs84_gravity_and_earth_rate() {
        let lat = -0.617;
        let g = earth::normal_gravity(lat, 584.0);
        let mut s = NavState {
            lat_rad: lat,
            lon_rad: 2.6,
            h_m: 584.0,
            v_ned: Vector3::zeros(),
            q_nb: UnitQuaternion::identity(),
        };
        // A real IMU at rest senses earth rate (body = NED here) and −g.
        let w = earth::earth_rate_ned(lat);
        let f = Vector3::new(0.0, 0.0, -g);
        for _ in 0..20_000 {
            let inc = increments(&w, &f, &w, &f, 0.005);
            s = propagate(&s, &inc, &MechanizationOptions::default());
        }
        // 100 s at rest: only rounding remains (a tilt of 1e-6 rad would already give 1e-3 m/s).
        assert!(s.v_ned.norm() < 1e-3, "{}", s.v_ned);
        assert!(s.q_nb.angle() < 1e-6);
    }

    /// The notes' Euler-angle equations and the quaternion mechanization agree on a manoeuvre
    /// that stays away from ±90° pitch.
    #[test]
    fn quaternion_path_matches_notes_euler_equations() {
        let g = 9.80665;
        let dt = 0.0025;
        let rates = |t: f64| Vector3::new(0.3 * (0.7 * t).sin(), 0.2 * (0.5 * t).cos(), 0.25);
        let force = |t: f64| Vector3::new(1.0 + 0.5 * (0.3 * t).sin(), 0.4 * (0.9 * t).cos(), -g);
        let q0 = quat_from_euler(0.1, -0.05, 0.3);
        let mut e = EulerState {
            uvw: Vector3::new(5.0, 0.0, 0.0),
            euler: Vector3::new(0.1, -0.05, 0.3),
            pos: Vector3::zeros(),
        };
        let mut s = NavState {
            lat_rad: 0.0,
            lon_rad: 0.0,
            h_m: 0.0,
            v_ned: q0 * Vector3::new(5.0, 0.0, 0.0),
            q_nb: q0,
        };
        for k in 0..8000 {
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            e = rk4_step(&e, &rates(t0), &force(t0), &rates(t1), &force(t1), g, dt);
            let inc = increments(&rates(t0), &force(t0), &rates(t1), &force(t1), dt);
            s = propagate(&s, &inc, &flat());
        }
        let qe = quat_from_euler(e.euler.x, e.euler.y, e.euler.z);
        assert!(
            qe.angle_to(&s.q_nb) < 1e-5,
            "attitude {}",
            qe.angle_to(&s.q_nb)
        );
        let v_euler = qe * e.uvw;
        assert!(
            (v_euler - s.v_ned).norm() < 1e-3,
            "{} vs {}",
            v_euler,
            s.v_ned
        );
        let (mn, me) = earth::metres_per_radian(0.0, 0.0);
        let p = Vector3::new(s.lat_rad * mn, s.lon_rad * me, -s.h_m);
        // The mechanization moves over the ellipsoid, the notes' reference over a flat earth:
        // over ~1.5 km and 800 m of climb they agree to 1e-4 of the distance.
        assert!(
            (p - e.pos).norm() < 1e-4 * e.pos.norm(),
            "{} vs {}",
            p,
            e.pos
        );
    }

    #[test]
    fn coning_term_beats_plain_integration() {
        // Coning motion: a constant-magnitude rate vector precessing about z.
        let (wc, om) = (0.5, 10.0);
        let rate = |t: f64| Vector3::new(wc * (om * t).cos(), wc * (om * t).sin(), 0.0);
        let dt = 0.01;
        let mut q_c = UnitQuaternion::identity();
        let mut q_p = UnitQuaternion::identity();
        let mut q_ref = UnitQuaternion::identity();
        let sub = 200;
        for k in 0..500 {
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            let inc = increments(
                &rate(t0),
                &Vector3::zeros(),
                &rate(t1),
                &Vector3::zeros(),
                dt,
            );
            q_c *= quat_from_rotvec(&inc.phi);
            q_p *= quat_from_rotvec(&((rate(t0) + rate(t1)) * (0.5 * dt)));
            for j in 0..sub {
                let tm = t0 + (j as f64 + 0.5) * dt / sub as f64;
                q_ref *= quat_from_rotvec(&(rate(tm) * (dt / sub as f64)));
            }
        }
        let err_c = q_c.angle_to(&q_ref);
        let err_p = q_p.angle_to(&q_ref);
        assert!(err_c < 0.6 * err_p, "coning {err_c} plain {err_p}");
    }
}
