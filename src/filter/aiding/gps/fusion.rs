//! The GPS measurement models.
//!
//! Position (NED about the origin, m):
//!   z = p + b_gps + n:  ν = z_ned − p̂_ned(t_v) − b̂_gps,  H = [I₃ on δp, I₃ on δb_gps],
//!   R = diag(σ_h², σ_h², σ_v²) for the white part n; b_gps is the Gauss–Markov error state.
//! Velocity: GPS_RAW_INT gives ground speed s and course χ only, so
//!   z = (s cos χ, s sin χ) (NED north/east, m/s),  H = [I₂ on δv_N,E]  (3-D when NED is sent).
//! Both noises add the motion over the delay's uncertainty (`[delays] sd_ms`).

use crate::estimate::AidStatus;
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::state::{ErrVec, Hmat, BARO, GPSB, POS, VEL};
use crate::kalman::update::UpdateResult;
use crate::sample::{Gps, GpsVelocity};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// χ² thresholds of the GPS updates, from `gps_gate_prob`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GpsGates {
    pub pos: f64,
    pub vel2: f64,
    pub vel3: f64,
}

/// The fix's horizontal velocity (NED north/east, m/s), when it has one.
pub(crate) fn horizontal_velocity(g: &Gps) -> Option<Vector2<f64>> {
    match g.velocity {
        GpsVelocity::SpeedCourse {
            speed_mps,
            course_rad,
        } => Some(Vector2::new(
            speed_mps * course_rad.cos(),
            speed_mps * course_rad.sin(),
        )),
        GpsVelocity::Ned(v) => Some(Vector2::new(v.x, v.y)),
        GpsVelocity::None => None,
    }
}

/// Variances (horizontal, vertical; m²) of the white part of a fix's position error: what
/// the receiver's reported accuracy leaves beyond the wandering bias state, floored.
fn white_var(cfg: &FilterConfig, g: &Gps) -> (f64, f64) {
    let reported = |acc: Option<f64>| acc.filter(|_| cfg.gps_use_reported_accuracy);
    let white = |acc: Option<f64>, bias_sd: f64, floor: f64| {
        (reported(acc).unwrap_or(0.0).powi(2) - bias_sd * bias_sd).max(floor * floor)
    };
    (
        white(g.h_acc_m, cfg.gps_bias_sd_m, cfg.gps_pos_sd_min_m),
        white(g.v_acc_m, cfg.gps_bias_vert_sd_m, cfg.gps_alt_sd_min_m),
    )
}

/// 1-σ (horizontal, vertical; m) of the white part of a fix's position error plus the motion
/// at velocity `v_ned` (m/s) over the delay's uncertainty.
pub(crate) fn position_sd(cfg: &FilterConfig, g: &Gps, v_ned: &Vector3<f64>) -> (f64, f64) {
    let dt_sd = cfg.delays.sd_ms * 1e-3;
    let v = v_ned * dt_sd;
    let (var_h, var_v) = white_var(cfg, g);
    let sd_h = (var_h + v.x * v.x + v.y * v.y).sqrt();
    let sd_v = (var_v + v.z * v.z).sqrt();
    (sd_h, sd_v)
}

/// Covariance of position, GPS bias and baro bias once the position has been set to the
/// fix `g` (and the baro bias to the last baro height minus the fix's height).
/// With z = p + b + n, p̂ = z and b̂ = 0 (NED, m): δp = −(b + n), δb = b, so
/// Var δp = σ_n² + σ_b² and Cov(δp, δb) = −σ_b²: the first fix carries no information
/// beyond the bias prior (setting them independent would count that fix twice). The baro
/// bias b̂_baro = h_baro − h_gps has δb_baro = δp_D − n_baro, correlated with δp_D.
pub(crate) fn position_prior_from_fix(core: &mut FilterCore, g: &Gps) {
    let cfg = core.cfg();
    let (white_h, white_v) = white_var(cfg, g);
    let bias_var = [
        cfg.gps_bias_sd_m.powi(2),
        cfg.gps_bias_sd_m.powi(2),
        cfg.gps_bias_vert_sd_m.powi(2),
    ];
    let baro_var = cfg.baro_sd_m.powi(2);
    let white = [white_h, white_h, white_v];
    core.set_gps_bias(Vector3::zeros());
    for i in 0..3 {
        core.reset_block(POS + i, 1, white[i] + bias_var[i]);
        core.reset_block(GPSB + i, 1, bias_var[i]);
        core.set_cross_cov(POS + i, GPSB + i, -bias_var[i]);
    }
    if let Some(h_baro) = core.latest.baro_h_m {
        core.set_baro_bias(h_baro - g.alt_msl_m);
        let var_d = white[2] + bias_var[2];
        core.reset_block(BARO, 1, var_d + baro_var);
        for (j, c) in [(POS + 2, var_d), (GPSB + 2, -bias_var[2])] {
            core.set_cross_cov(BARO, j, c);
        }
    }
}

/// Fuse the fix's position (innovation `innov` against the state at its time of validity).
pub(crate) fn fuse_position(
    core: &mut FilterCore,
    status: &mut AidStatus,
    gate: f64,
    t_us: u64,
    z: &Vector3<f64>,
    innov: &Vector3<f64>,
    (sd_h, sd_v): (f64, f64),
) -> UpdateResult<3> {
    // z = p + b_gps + white: H = [I on δp, I on δb_gps].
    let mut h = Hmat::<3>::zeros();
    h.fixed_view_mut::<3, 3>(0, POS)
        .copy_from(&Matrix3::identity());
    h.fixed_view_mut::<3, 3>(0, GPSB)
        .copy_from(&Matrix3::identity());
    let r = Matrix3::from_diagonal(&Vector3::new(sd_h * sd_h, sd_h * sd_h, sd_v * sd_v));
    core.fuse(status, t_us, z, innov, &h, &r, gate)
}

/// Fuse the fix's velocity against `v_hat` (NED, m/s), the state's at its time of validity.
pub(crate) fn fuse_velocity(
    core: &mut FilterCore,
    status: &mut AidStatus,
    gates: &GpsGates,
    t_us: u64,
    g: &Gps,
    v_hat: &Vector3<f64>,
    noise_scale: f64,
) {
    // Receiver accuracy (floored) times the learnt variance scale (noise.rs), plus the
    // velocity change over the delay's uncertainty: |a| ≈ |f − g| with f the specific force
    // rotated to NED (m/s).
    let cfg = core.cfg();
    let timing = core.accel_ned().norm() * cfg.delays.sd_ms * 1e-3;
    let sd = (g
        .vel_acc_mps
        .filter(|_| cfg.gps_use_reported_accuracy)
        .unwrap_or(0.0)
        .max(cfg.gps_vel_sd_min_mps)
        .powi(2)
        * noise_scale
        + timing * timing)
        .sqrt();
    match g.velocity {
        GpsVelocity::SpeedCourse {
            speed_mps,
            course_rad,
        } => {
            if !(speed_mps.is_finite() && course_rad.is_finite()) {
                return;
            }
            let z = Vector2::new(speed_mps * course_rad.cos(), speed_mps * course_rad.sin());
            let mut h = Hmat::<2>::zeros();
            h[(0, VEL)] = 1.0;
            h[(1, VEL + 1)] = 1.0;
            let innov = z - Vector2::new(v_hat.x, v_hat.y);
            let r = Matrix2::identity() * sd * sd;
            core.fuse(status, t_us, &z, &innov, &h, &r, gates.vel2);
        }
        GpsVelocity::Ned(v) => {
            if !v.iter().all(|x| x.is_finite()) {
                return;
            }
            let mut h = Hmat::<3>::zeros();
            h.fixed_view_mut::<3, 3>(0, VEL)
                .copy_from(&Matrix3::identity());
            let r = Matrix3::from_diagonal(&Vector3::new(sd * sd, sd * sd, (1.5 * sd).powi(2)));
            core.fuse(status, t_us, &v, &(v - v_hat), &h, &r, gates.vel3);
        }
        GpsVelocity::None => {}
    }
}

/// Move the position by `shift` (NED, m) and reset its covariance to the fix's (Fig. 6.20).
pub(crate) fn reset_position(
    core: &mut FilterCore,
    status: &mut AidStatus,
    t_us: u64,
    shift: &Vector3<f64>,
    sd_h: f64,
    sd_v: f64,
) {
    let mut dx = ErrVec::zeros();
    dx.fixed_rows_mut::<3>(POS).copy_from(shift);
    core.apply_correction(&dx);
    core.reset_block(POS, 2, sd_h * sd_h);
    core.reset_block(POS + 2, 1, sd_v * sd_v);
    core.position_fused(t_us);
    status.t_us = t_us;
    status.innovation = [shift.x, shift.y, shift.z];
    status.fused = true;
    status.fused_count += 1;
}
