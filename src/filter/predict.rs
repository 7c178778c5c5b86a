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
//!   δṁ_e = white noise (earth field, NED, gauss/√s; EKF3's EK3_MAGE_P_NSE, PX4's EKF2_MAG_E_NOISE)
//!   δẇ = white noise (horizontal wind, NED, m/s²/√Hz; EKF3's EK3_WIND_P_NSE, PX4's EKF2_WIND_NSE)
//!   δk̇ = white noise (pitot airspeed scale, 1/√s; PX4's ASPD_SCALE_NSD)
//! Discretised over T as Φ = I + F T + F² T²/2, the truncated series of e^(F T) (Groves §14.2.4,
//! eq. 14.72 with the second-order terms; Titterton & Weston, *Strapdown Inertial Navigation
//! Technology*, 2nd ed., §12.3.2), and P ← Φ P Φᵀ + Q T with
//! Q = diag(0, σ_a² I, σ_g² I, σ_bg² I, σ_ba² I, σ_baro², σ_D²) (noise densities squared).
//! The second-order terms matter once T is a tenth of a second (the adaptive interval, core.rs):
//! F² has three 3×3 blocks, Φ_pos,att = −[f_n×] T²/2, Φ_pos,ba = −C_nb T²/2,
//! Φ_vel,bg = [f_n×] C_nb T²/2 (about 5 cm of position per rad of tilt error over 0.1 s); F³
//! (position × gyro bias, T³/6) is left out.
//! With G = Φ − I, Φ P Φᵀ = P + G P + (G P)ᵀ + G P Gᵀ is computed block-sparse: G is zero
//! outside rows 0..9.

use super::config::FilterConfig;
use super::state::{Cov, ASPD, ATT, BA, BARO, BG, DECL, GPSB, MAGB, MAGE, N, POS, VEL, WIND};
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
    /// Earth magnetic field random walk, gauss²/s.
    pub mag_earth: f64,
    /// Horizontal wind random walk, (m/s)²/s.
    pub wind: f64,
    /// Pitot airspeed scale random walk, 1/s.
    pub airspeed_scale: f64,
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
            mag_earth: c.mag_earth_rw_gauss.powi(2),
            wind: c.wind_rw_mps2.powi(2),
            airspeed_scale: c.airspeed_scale_rw.powi(2),
        }
    }

    /// The GPS bias's first-order Gauss–Markov decay over `dt` s, φ = e^(−T/τ) (the same for
    /// its mean, core.rs, and its covariance, below).
    pub fn gps_bias_decay(&self, dt: f64) -> f64 {
        (-dt / self.gps_bias_tau_s).exp()
    }

    /// Random-walk noise per state, added to the covariance's diagonal per second of prediction
    /// (units²/s; 0 for a state without one). A new random-walk state adds one line here.
    pub fn random_walk(&self) -> [f64; N] {
        let mut rw = [0.0; N];
        for i in 0..3 {
            rw[VEL + i] = self.accel;
            rw[ATT + i] = self.gyro;
            rw[BG + i] = self.gyro_bias;
            rw[BA + i] = self.accel_bias;
            rw[MAGB + i] = self.mag_bias;
            rw[MAGE + i] = self.mag_earth;
        }
        for i in 0..2 {
            rw[WIND + i] = self.wind;
        }
        rw[BARO] = self.baro_bias;
        rw[DECL] = self.declination;
        rw[ASPD] = self.airspeed_scale;
        rw
    }

    /// The first-order Gauss–Markov states: (index, time constant τ s, steady-state variance
    /// σ²). A new Gauss–Markov state adds its entry here.
    pub fn gauss_markov(&self) -> [(usize, f64, f64); 3] {
        let [h, v] = self.gps_bias_var;
        let tau = self.gps_bias_tau_s;
        [(GPSB, tau, h), (GPSB + 1, tau, h), (GPSB + 2, tau, v)]
    }
}

// The block-sparse code below relies on the navigation errors filling rows 0..9.
const _: () = assert!(POS == 0 && VEL == 3 && ATT == 6);

/// The states a prediction couples whatever P was: F links position to velocity, velocity to
/// attitude and the accelerometer bias, attitude to the gyro bias (states 0..15).
pub const NAV_COUPLED: usize = 15;
const _: () = assert!(BG + 3 <= NAV_COUPLED && BA + 3 == NAV_COUPLED);

/// Rows POS..ATT+3 of G·M, G = Φ − I = F T + F² T²/2 for the sparse F of this module (G is
/// zero in every other row). With the rows of F·M, FM_POS = M[VEL], FM_VEL = −[f×] M[ATT] −
/// C M[BA], FM_ATT = −C M[BG], those of F²·M = F·(F·M) are FM_VEL, −[f×] FM_ATT and 0 (F·M is
/// zero in the bias rows), so with h = T²/2:
///   rows POS = T FM_POS + h FM_VEL,  rows VEL = T FM_VEL − h [f×] FM_ATT,  rows ATT = T FM_ATT.
/// Written into `out` (every entry of it), so that no 9×C temporary is zeroed and copied.
#[inline(always)]
fn g_rows<const C: usize>(
    out: &mut [[f64; 9]; C],
    m: &SMatrix<f64, N, C>,
    c_nb: &Matrix3<f64>,
    fx: &Matrix3<f64>,
    dt: f64,
) {
    let h = 0.5 * dt * dt;
    // Column by column (column-major arrays, fixed sizes): three 3-vectors in, three out (3×3
    // products the compiler unrolls).
    for (o, col) in out.iter_mut().zip(m.data.0.iter()) {
        let v = Vector3::new(col[VEL], col[VEL + 1], col[VEL + 2]);
        let a = Vector3::new(col[ATT], col[ATT + 1], col[ATT + 2]);
        let ba = Vector3::new(col[BA], col[BA + 1], col[BA + 2]);
        let bg = Vector3::new(col[BG], col[BG + 1], col[BG + 2]);
        let dv = -(fx * a) - c_nb * ba;
        let dth = -(c_nb * bg);
        let fdth = fx * dth;
        for i in 0..3 {
            o[POS + i] = v[i] * dt + dv[i] * h;
            o[VEL + i] = dv[i] * dt - fdth[i] * h;
            o[ATT + i] = dth[i] * dt;
        }
    }
}

/// F·P, rows 0..9 (the only ones F has), for a symmetric P, as rows: out[r][j] = (F P)[(r, j)].
/// Row r of P is its column r (P is kept exactly symmetric), so every row of F P is a sum of
/// whole columns of P scaled by entries of F: contiguous loops over N the compiler vectorises.
/// Per element the operations are those of [`g_rows`] before its scaling, in the same order
/// (nalgebra's 3×3 product accumulates k = 0, 1, 2).
/// Columns from `n` on (uncoupled states, [`propagate_cov`]) are left as they are in `out`
/// (nothing reads them). Written into `out` rather than returned, so that the 9×N array is not copied.
#[inline(always)]
fn fp_rows_symmetric(
    out: &mut [[f64; N]; 9],
    p: &Cov,
    c_nb: &Matrix3<f64>,
    fx: &Matrix3<f64>,
    n: usize,
) {
    let c = &p.data.0;
    for i in 0..3 {
        out[POS + i][..n].copy_from_slice(&c[VEL + i][..n]);
        let (f0, f1, f2) = (fx[(i, 0)], fx[(i, 1)], fx[(i, 2)]);
        let (c0, c1, c2) = (c_nb[(i, 0)], c_nb[(i, 1)], c_nb[(i, 2)]);
        for j in 0..n {
            let fa = f2 * c[ATT + 2][j] + (f1 * c[ATT + 1][j] + f0 * c[ATT][j]);
            let cba = c2 * c[BA + 2][j] + (c1 * c[BA + 1][j] + c0 * c[BA][j]);
            let cbg = c2 * c[BG + 2][j] + (c1 * c[BG + 1][j] + c0 * c[BG][j]);
            out[VEL + i][j] = -fa - cba;
            out[ATT + i][j] = -cbg;
        }
    }
}

/// Turn the rows of F·P from [`fp_rows_symmetric`] into those of G·P in place, G = F T +
/// F² T²/2 ([`g_rows`]: position T FP_POS + h FP_VEL, velocity T FP_VEL − h [f×] FP_ATT,
/// attitude T FP_ATT, h = T²/2), column by column over the first `n`, with the operations of
/// [`g_rows`] in its order, so the two agree to the bit.
#[inline(always)]
fn fp_to_gp_rows(a: &mut [[f64; N]; 9], fx: &Matrix3<f64>, dt: f64, n: usize) {
    let h = 0.5 * dt * dt;
    let f = |i: usize, k: usize| fx[(i, k)];
    let (f00, f01, f02) = (f(0, 0), f(0, 1), f(0, 2));
    let (f10, f11, f12) = (f(1, 0), f(1, 1), f(1, 2));
    let (f20, f21, f22) = (f(2, 0), f(2, 1), f(2, 2));
    // Column j of all nine rows at once (each row is read before it is written), so an index
    // loop rather than an iterator over one row.
    #[allow(clippy::needless_range_loop)]
    for j in 0..n {
        let (v0, v1, v2) = (a[POS][j], a[POS + 1][j], a[POS + 2][j]);
        let (d0, d1, d2) = (a[VEL][j], a[VEL + 1][j], a[VEL + 2][j]);
        let (t0, t1, t2) = (a[ATT][j], a[ATT + 1][j], a[ATT + 2][j]);
        // [f×] (F P)_ATT, NED (m/s² · rad).
        let fd0 = f02 * t2 + (f01 * t1 + f00 * t0);
        let fd1 = f12 * t2 + (f11 * t1 + f10 * t0);
        let fd2 = f22 * t2 + (f21 * t1 + f20 * t0);
        a[POS][j] = v0 * dt + d0 * h;
        a[POS + 1][j] = v1 * dt + d1 * h;
        a[POS + 2][j] = v2 * dt + d2 * h;
        a[VEL][j] = d0 * dt - fd0 * h;
        a[VEL + 1][j] = d1 * dt - fd1 * h;
        a[VEL + 2][j] = d2 * dt - fd2 * h;
        a[ATT][j] = t0 * dt;
        a[ATT + 1][j] = t1 * dt;
        a[ATT + 2][j] = t2 * dt;
    }
}

/// Propagate `p` over `dt` seconds with attitude `c_nb` (body → NED DCM), mean specific
/// force `f_n` (NED, m/s²) and the heading turned through `turn_rad` (|Δψ|, rad) over the
/// interval.
///
/// Cost linear in N: G = Φ − I = F T + F² T²/2 is zero outside rows 0..9, so with A = G P
/// (9 × N, from the P before the step) the new P is, block by block (nav = rows/columns 0..9,
/// sensor = the rest),
///   nav × nav:       P + A + Aᵀ + G Aᵀ, symmetrised, + Q T on the diagonal
///   nav × sensor:    P + A (mirrored into sensor × nav)
///   sensor × sensor: untouched but for Q T on the diagonal (random walks, [`ProcessNoise::random_walk`])
///                    and the decay of the Gauss–Markov rows/columns ([`ProcessNoise::gauss_markov`]).
/// A sensor state appended with a random walk or a first-order Gauss–Markov model only needs
/// its entry in one of those two tables; nothing here changes.
///
/// The states from `n` on (at least [`NAV_COUPLED`]) are uncoupled: every off-diagonal entry of
/// their rows is zero (a sensor state nothing has fused yet). G P is zero in their columns, so
/// their rows stay as they are but for their variances: the loops over columns stop at `n`.
/// `n` = N is the plain prediction.
///
/// `n` is rounded up to one of a few fixed lengths (the usual prefixes of coupled states:
/// navigation and GPS bias, then the compass offset, then the earth field), so that every loop
/// has a length known at compile time.
pub fn propagate_cov(
    p: &mut Cov,
    c_nb: &Matrix3<f64>,
    f_n: &Vector3<f64>,
    dt: f64,
    turn_rad: f64,
    q: &ProcessNoise,
    n: usize,
) {
    propagate_cov_in(
        &mut PredictScratch::default(),
        p,
        c_nb,
        f_n,
        dt,
        turn_rad,
        q,
        n,
    );
}

/// The work space of [`propagate_cov_in`]: G P (as the columns of (G P)ᵀ) and G P Gᵀ. Kept by
/// the caller from one prediction to the next so that it is not zeroed each time: every entry a
/// prediction reads it has written first (the rows of (G P)ᵀ from `n` on are neither written
/// nor read).
#[derive(Debug, Clone)]
pub struct PredictScratch {
    gpt: SMatrix<f64, N, 9>,
    gpgt: [[f64; 9]; 9],
}

impl Default for PredictScratch {
    fn default() -> Self {
        Self {
            gpt: SMatrix::zeros(),
            gpgt: [[0.0; 9]; 9],
        }
    }
}

/// [`propagate_cov`] with the caller's work space `s` (the same numbers).
#[allow(clippy::too_many_arguments)]
pub fn propagate_cov_in(
    s: &mut PredictScratch,
    p: &mut Cov,
    c_nb: &Matrix3<f64>,
    f_n: &Vector3<f64>,
    dt: f64,
    turn_rad: f64,
    q: &ProcessNoise,
    n: usize,
) {
    // Run with the wider vector instructions where the CPU has them (the same bits,
    // kalman/wide.rs).
    crate::kalman::wide::run(
        #[inline(always)]
        move || match n {
            0..=20 => propagate_leading::<20>(s, p, c_nb, f_n, dt, turn_rad, q),
            21..=23 => propagate_leading::<23>(s, p, c_nb, f_n, dt, turn_rad, q),
            24..=26 => propagate_leading::<26>(s, p, c_nb, f_n, dt, turn_rad, q),
            _ => propagate_leading::<N>(s, p, c_nb, f_n, dt, turn_rad, q),
        },
    )
}

/// [`propagate_cov`] for the `L` leading states (inlined, with its kernels, into the caller
/// that `wide::run` compiles for the wider instructions).
#[inline(always)]
fn propagate_leading<const L: usize>(
    s: &mut PredictScratch,
    p: &mut Cov,
    c_nb: &Matrix3<f64>,
    f_n: &Vector3<f64>,
    dt: f64,
    turn_rad: f64,
    q: &ProcessNoise,
) {
    const K: usize = 9;
    const _: () = assert!(NAV_COUPLED <= 20);
    let n = if L < N { L } else { N };
    let fx = skew(f_n);
    debug_assert!(
        p == &p.transpose(),
        "the covariance is kept exactly symmetric"
    );
    // A = G P as rows, that is (G P)ᵀ = P Gᵀ as columns; G P Gᵀ = G (G P)ᵀ.
    fp_rows_symmetric(&mut s.gpt.data.0, p, c_nb, &fx, n);
    fp_to_gp_rows(&mut s.gpt.data.0, &fx, dt, n);
    g_rows(&mut s.gpgt, &s.gpt, c_nb, &fx, dt);
    // Q T on the diagonal, per state (0 where there is no random walk). The declination also
    // takes the compass residual per radian turned through.
    let mut add = q.random_walk();
    for a in add.iter_mut() {
        *a *= dt;
    }
    add[DECL] += q.compass_residual_per_rad * turn_rad;
    // On the column-major arrays, x[j][i] = x[(i, j)]: fixed sizes, no bounds checks.
    // a[i][j] = A[(i, j)] = (G P)[(i, j)], held as the columns of (G P)ᵀ.
    let (a, g2) = (&s.gpt.data.0, &s.gpgt);
    let c = &mut p.data.0;
    // Navigation block, upper triangle with its mirror: each pair read before it is written.
    for j in 0..K {
        for i in 0..j {
            let vij = c[j][i] + (a[i][j] + a[j][i]) + g2[j][i];
            let vji = c[i][j] + (a[j][i] + a[i][j]) + g2[i][j];
            let m = 0.5 * (vij + vji);
            c[j][i] = m;
            c[i][j] = m;
        }
        let v = c[j][j] + (a[j][j] + a[j][j]) + g2[j][j];
        c[j][j] = if add[j] != 0.0 { v + add[j] } else { v };
    }
    // Navigation × sensor blocks: P[(j, i)] = P[(i, j)] + A[(i, j)] for navigation row i and
    // sensor column j, along column i of the arrays (P[(j, i)] for all j, contiguous, as is
    // A[(i, j)] in `a[i]`; P is exactly symmetric, so this is P[(i, j)] + A[(i, j)] to the
    // bit), then mirrored into row i.
    for i in 0..K {
        let (ai, ci) = (&a[i], &mut c[i]);
        for (cij, aij) in ci[K..n].iter_mut().zip(ai[K..n].iter()) {
            *cij += aij;
        }
        // The mirror: reads column i and writes row i of the same array, so an index loop
        // (an iterator over `c` would hold it borrowed while column i is read).
        #[allow(clippy::needless_range_loop)]
        for j in K..n {
            let v = c[i][j];
            c[j][i] = v;
        }
    }
    // The sensor variances.
    for (j, cj) in c.iter_mut().enumerate().skip(K) {
        if add[j] != 0.0 {
            cj[j] += add[j];
        }
    }
    // First-order Gauss–Markov states: b ← φ b + w, φ = e^(−T/τ), Var w = σ² (1 − φ²)
    // (Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*, §4.2).
    // G P above did not touch these rows, so only the decay of their rows/columns remains.
    // States sharing a time constant (the three GPS bias axes) share one exponential.
    let mut last: Option<(f64, f64)> = None;
    const _: () = assert!(GPSB + 3 <= 20, "the Gauss–Markov states are always leading");
    for (i, tau_s, var) in q.gauss_markov() {
        let phi = match last {
            Some((t, phi)) if t == tau_s => phi,
            _ => (-dt / tau_s).exp(),
        };
        last = Some((tau_s, phi));
        // Column i scaled (contiguous), its variance a second time, then copied into row i:
        // the same numbers as scaling row i and then column i of the symmetric P.
        // Rows from `n` on are uncoupled: their entries in column i are zeros, which the
        // scaling and the copy leave as they are, so both stop at `n`.
        let c = &mut p.data.0;
        for v in c[i][..n].iter_mut() {
            *v *= phi;
        }
        c[i][i] *= phi;
        #[allow(clippy::needless_range_loop)]
        for j in 0..n {
            let v = c[i][j];
            c[j][i] = v;
        }
        p[(i, i)] += var * (1.0 - phi * phi);
    }
}

/// The dense transition matrix Φ = I + F T + F² T²/2 (for tests and documentation; Groves
/// §14.2.4, Titterton & Weston §12.3.2): the first-order blocks of F T and the three blocks of
/// F² T²/2, position × attitude −[f_n×] T²/2 (m/rad), position × accelerometer bias
/// −C_nb T²/2 (s²) and velocity × gyro bias [f_n×] C_nb T²/2 (m/s per rad/s).
pub fn transition(c_nb: &Matrix3<f64>, f_n: &Vector3<f64>, dt: f64) -> Cov {
    let fx = skew(f_n);
    let h = 0.5 * dt * dt;
    let mut phi = Cov::identity();
    phi.fixed_view_mut::<3, 3>(POS, VEL)
        .copy_from(&(Matrix3::identity() * dt));
    phi.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&(-fx * dt));
    phi.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(-c_nb * dt));
    phi.fixed_view_mut::<3, 3>(ATT, BG).copy_from(&(-c_nb * dt));
    phi.fixed_view_mut::<3, 3>(POS, ATT).copy_from(&(-fx * h));
    phi.fixed_view_mut::<3, 3>(POS, BA).copy_from(&(-c_nb * h));
    phi.fixed_view_mut::<3, 3>(VEL, BG)
        .copy_from(&(fx * c_nb * h));
    phi
}

/// The dense continuous-time error dynamics F of this module (for tests): Φ is its series
/// e^(F T) to second order.
#[cfg(test)]
fn dynamics(c_nb: &Matrix3<f64>, f_n: &Vector3<f64>) -> Cov {
    let mut f = Cov::zeros();
    f.fixed_view_mut::<3, 3>(POS, VEL)
        .copy_from(&Matrix3::identity());
    f.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&(-skew(f_n)));
    f.fixed_view_mut::<3, 3>(VEL, BA).copy_from(&(-c_nb));
    f.fixed_view_mut::<3, 3>(ATT, BG).copy_from(&(-c_nb));
    f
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
            mag_earth: 0.0,
            wind: 0.0,
            airspeed_scale: 0.0,
        };
        // One IMU step, the shortest and the longest covariance intervals.
        for dt in [0.005, 0.02, 0.1] {
            let mut p = p0;
            propagate_cov(&mut p, &c, &f, dt, 0.3, &zero, N);
            let phi = transition(&c, &f, dt);
            let dense = phi * p0 * phi.transpose();
            assert!(
                (p - dense).norm() < 1e-12 * dense.norm(),
                "dt {dt}: {}",
                (p - dense).norm()
            );
        }
    }

    #[test]
    fn the_transition_is_the_exponential_to_second_order() {
        // Φ = I + F T + F² T²/2: the series e^(F T) = Σ (F T)^k / k! truncated after k = 2, so
        // Φ − e^(F T) is F³ T³/6 (position × gyro bias) and nothing of lower order.
        let c = Rotation3::from_euler_angles(0.2, -0.3, 1.1).into_inner();
        let f = Vector3::new(0.5, -0.2, -9.8);
        let fm = dynamics(&c, &f);
        for dt in [0.02, 0.1] {
            let ft = fm * dt;
            let (mut term, mut exp) = (Cov::identity(), Cov::identity());
            for k in 1..12 {
                term = term * ft / k as f64;
                exp += term;
            }
            let third = ft * ft * ft / 6.0;
            let d = transition(&c, &f, dt) + third - exp;
            assert!(d.norm() < 1e-12, "dt {dt}: {}", d.norm());
            // The first-order Φ misses the second-order blocks by ~|F|² T²/2.
            let first = Cov::identity() + ft;
            assert!((first - exp).norm() > 0.1 * (ft * ft).norm());
        }
    }

    #[test]
    fn the_leading_prediction_is_the_prediction_for_trailing_uncoupled_states() {
        // States from 23 on uncoupled, with their own variances and random walks.
        let mut p0 = Cov::zeros();
        for i in 0..23 {
            for j in 0..23 {
                p0[(i, j)] = ((i * 7 + j * 7 + i * j) % 11) as f64 * 1e-3;
            }
        }
        for i in 0..N {
            p0[(i, i)] += 1.0 + 0.01 * i as f64;
        }
        let q = ProcessNoise::from_config(&FilterConfig::default());
        let c = Rotation3::from_euler_angles(0.2, -0.3, 1.1).into_inner();
        let f = Vector3::new(0.5, -0.2, -9.8);
        for n in [23, 26, N] {
            let (mut full, mut lead) = (p0, p0);
            propagate_cov(&mut full, &c, &f, 0.02, 0.1, &q, N);
            propagate_cov(&mut lead, &c, &f, 0.02, 0.1, &q, n);
            assert_eq!(full, lead, "n = {n}");
        }
    }
}
