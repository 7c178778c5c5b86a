//! Covariance prediction of the error state.
//!
//! Continuous error dynamics in the NED frame (Groves, *Principles of GNSS, Inertial, and
//! Multisensor Integrated Navigation Systems*, 2nd ed., §14.2.4, with the small earth-rate and
//! transport-rate couplings neglected over the filter's short horizons):
//!   δṗ = δv                          (m/s)
//!   δv̇ = −[f_n ×] δθ − C_nb δb_a      (m/s², f_n = C_nb f_b the specific force in NED)
//!   δθ̇ = −C_nb δb_g                   (rad/s)
//!   δḃ_g, δḃ_a, δḃ_baro, δḊ = white noise (random walks); δD also takes the compass's
//!   heading-dependent residual as a random walk in the heading turned through (below);
//!   δḃ_mag = white noise (gauss/√s; EKF3's EK3_MAGB_P_NSE, PX4's EKF2_MAG_B_NOISE)
//!   δẇ = white noise (horizontal wind, NED, m/s²/√Hz; EKF3's EK3_WIND_P_NSE, PX4's EKF2_WIND_NSE)
//! Discretised over T as Φ = I + F T and P ← Φ P Φᵀ + Q T with
//! Q = diag(0, σ_a² I, σ_g² I, σ_bg² I, σ_ba² I, σ_baro², σ_D²) (noise densities squared).
//! Φ P Φᵀ = P + T (F P + (F P)ᵀ) + T² F P Fᵀ is computed block-sparse: F has four 3×3 blocks.

use super::config::FilterConfig;
use super::state::{Cov, ATT, BA, BARO, BG, DECL, GPSB, MAGB, N, POS, VEL, WIND};
use crate::ins::rotation::skew;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Process-noise densities squared (per second), from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessNoise {
    pub accel: f64,
    pub gyro: f64,
    pub gyro_bias: f64,
    pub accel_bias: f64,
    pub baro_bias: f64,
    pub declination: f64,
    /// Compass residual: variance added to the declination state per radian of heading turned
    /// through, rad²/rad.
    pub compass_residual_per_rad: f64,
    /// GPS bias: steady-state variances (horizontal, vertical), m², and time constant, s.
    pub gps_bias_var: [f64; 2],
    pub gps_bias_tau_s: f64,
    /// Compass hard-iron offset random walk, gauss²/s.
    pub mag_bias: f64,
    /// Horizontal wind random walk, (m/s)²/s.
    pub wind: f64,
}

impl ProcessNoise {
    pub fn from_config(c: &FilterConfig) -> Self {
        Self {
            accel: c.accel_noise_mps2.powi(2),
            gyro: c.gyro_noise_rps.powi(2),
            gyro_bias: c.gyro_bias_rw_rps2.powi(2),
            accel_bias: c.accel_bias_rw_mps3.powi(2),
            baro_bias: c.baro_bias_rw_mps.powi(2),
            declination: c.declination_rw_deg.to_radians().powi(2),
            // A residual e(ψ) = A cos(ψ − φ) of unknown phase (hard iron; soft iron at 2ψ) has
            // Var[e(ψ + Δψ) − e(ψ)] = A² (1 − cos Δψ): A² after a quarter turn. Spread as a
            // random walk in |Δψ|, that is A² / (π/2) per radian turned (rad²/rad).
            compass_residual_per_rad: c.mag_residual_deg.to_radians().powi(2)
                / std::f64::consts::FRAC_PI_2,
            gps_bias_var: [c.gps_bias_sd_m.powi(2), c.gps_bias_vert_sd_m.powi(2)],
            gps_bias_tau_s: c.gps_bias_tau_s.max(1e-3),
            mag_bias: c.mag_bias_rw_gauss.powi(2),
            wind: c.wind_rw_mps2.powi(2),
        }
    }

    /// The GPS bias's first-order Gauss–Markov decay over `dt` s, φ = e^(−T/τ) (the same for
    /// its mean, core.rs, and its covariance, below).
    pub fn gps_bias_decay(&self, dt: f64) -> f64 {
        (-dt / self.gps_bias_tau_s).exp()
    }
}

// The block-sparse code below relies on the navigation errors filling rows 0..9.
const _: () = assert!(POS == 0 && VEL == 3 && ATT == 6);

/// Rows POS..ATT+3 of F·M for the sparse F of this module (F is zero in every other row):
/// rows POS = M[VEL], rows VEL = −[f×] M[ATT] − C M[BA], rows ATT = −C M[BG].
fn f_rows<const C: usize>(
    m: &SMatrix<f64, N, C>,
    c_nb: &Matrix3<f64>,
    fx: &Matrix3<f64>,
) -> SMatrix<f64, 9, C> {
    let mut out = SMatrix::<f64, 9, C>::zeros();
    // Column by column: three 3-vectors in, three out (3×3 products the compiler unrolls).
    for j in 0..C {
        let col = m.column(j);
        let v = Vector3::new(col[VEL], col[VEL + 1], col[VEL + 2]);
        let a = Vector3::new(col[ATT], col[ATT + 1], col[ATT + 2]);
        let ba = Vector3::new(col[BA], col[BA + 1], col[BA + 2]);
        let bg = Vector3::new(col[BG], col[BG + 1], col[BG + 2]);
        let dv = -(fx * a) - c_nb * ba;
        let dth = -(c_nb * bg);
        let mut o = out.column_mut(j);
        for i in 0..3 {
            o[POS + i] = v[i];
            o[VEL + i] = dv[i];
            o[ATT + i] = dth[i];
        }
    }
    out
}

/// Propagate `p` over `dt` seconds with attitude `c_nb` (body → NED DCM), mean specific
/// force `f_n` (NED, m/s²) and the heading turned through `turn_rad` (|Δψ|, rad) over the
/// interval. Only the blocks F touches are computed: F P lives in rows 0..9 and F P Fᵀ in the
/// top-left 9×9 block.
pub fn propagate_cov(
    p: &mut Cov,
    c_nb: &Matrix3<f64>,
    f_n: &Vector3<f64>,
    dt: f64,
    turn_rad: f64,
    q: &ProcessNoise,
) {
    const K: usize = 9;
    let fx = skew(f_n);
    let fp: SMatrix<f64, K, N> = f_rows(p, c_nb, &fx);
    let fpt: SMatrix<f64, N, K> = fp.transpose();
    let fpft: SMatrix<f64, K, K> = f_rows(&fpt, c_nb, &fx);
    // Top-left block: P + T (F P + P Fᵀ) + T² F P Fᵀ.
    let fp_tl = fp.fixed_view::<K, K>(0, 0);
    let tl = p.fixed_view::<K, K>(0, 0) + (fp_tl + fp_tl.transpose()) * dt + fpft * (dt * dt);
    p.fixed_view_mut::<K, K>(0, 0).copy_from(&tl);
    // Off-diagonal blocks: P + T F P (and its transpose); the sensor-error block is untouched.
    let tr = p.fixed_view::<K, { N - K }>(0, K) + fp.fixed_view::<K, { N - K }>(0, K) * dt;
    p.fixed_view_mut::<K, { N - K }>(0, K).copy_from(&tr);
    p.fixed_view_mut::<{ N - K }, K>(K, 0)
        .copy_from(&tr.transpose());
    for i in 0..3 {
        p[(VEL + i, VEL + i)] += q.accel * dt;
        p[(ATT + i, ATT + i)] += q.gyro * dt;
        p[(BG + i, BG + i)] += q.gyro_bias * dt;
        p[(BA + i, BA + i)] += q.accel_bias * dt;
        p[(MAGB + i, MAGB + i)] += q.mag_bias * dt;
    }
    p[(BARO, BARO)] += q.baro_bias * dt;
    for i in 0..2 {
        p[(WIND + i, WIND + i)] += q.wind * dt;
    }
    p[(DECL, DECL)] += q.declination * dt + q.compass_residual_per_rad * turn_rad;
    // GPS bias, first-order Gauss–Markov: b ← φ b + w, φ = e^(−T/τ), Var w = σ² (1 − φ²)
    // (Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, §4.2).
    // F P above did not touch these rows, so only the decay of their rows/columns remains.
    let phi = q.gps_bias_decay(dt);
    p.fixed_view_mut::<3, N>(GPSB, 0).scale_mut(phi);
    p.fixed_view_mut::<N, 3>(0, GPSB).scale_mut(phi);
    for i in GPSB..GPSB + 3 {
        let var = q.gps_bias_var[usize::from(i == GPSB + 2)];
        p[(i, i)] += var * (1.0 - phi * phi);
    }
    // Every block but the top-left one was written symmetrically; F P Fᵀ there is symmetric
    // only up to rounding.
    crate::kalman::update::symmetrize_leading(p, K);
}

/// The dense transition matrix Φ = I + F T (for tests and documentation).
pub fn transition(c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt: f64) -> Cov {
    let mut phi = Cov::identity();
    phi.fixed_view_mut::<3, 3>(POS, VEL)
        .copy_from(&(Matrix3::identity() * dt));
    phi.fixed_view_mut::<3, 3>(VEL, ATT)
        .copy_from(&(-skew(f_n) * dt));
    phi.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(-c_nb * dt));
    phi.fixed_view_mut::<3, 3>(ATT, BG).copy_from(&(-c_nb * dt));
    phi
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn sparse_matches_dense() {
        let mut a = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            for j in 0..N {
                a[(i, j)] = ((i * 7 + j * 3) % 11) as f64 * 0.1 - 0.4;
            }
        }
        let p0 = a * a.transpose() + Cov::identity();
        let c = Rotation3::from_euler_angles(0.2, -0.3, 1.1).into_inner();
        let f = Vector3::new(0.5, -0.2, -9.8);
        let dt = 0.005;
        let zero = ProcessNoise {
            accel: 0.0,
            gyro: 0.0,
            gyro_bias: 0.0,
            accel_bias: 0.0,
            baro_bias: 0.0,
            declination: 0.0,
            compass_residual_per_rad: 0.0,
            gps_bias_var: [0.0, 0.0],
            gps_bias_tau_s: 1e12,
            mag_bias: 0.0,
            wind: 0.0,
        };
        let mut p = p0;
        propagate_cov(&mut p, &c, &f, dt, 0.3, &zero);
        let phi = transition(&c, &f, dt);
        let dense = phi * p0 * phi.transpose();
        assert!(
            (p - dense).norm() < 1e-10 * dense.norm(),
            "{}",
            (p - dense).norm()
        );
    }
}
