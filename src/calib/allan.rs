//! Overlapping Allan deviation and the noise terms read from it (IEEE Std 952-1997, Annex C;
//! El-Sheimy, Hou & Niu, "Analysis and modeling of inertial sensors using Allan variance",
//! *IEEE Trans. Instrum. Meas.* 57(1), 2008).
//!
//! For rate samples Ω_k (k = 0 … n−1) at interval τ₀, the integrated signal is
//! θ_j = τ₀ Σ_{k<j} Ω_k (θ₀ = 0) and, for a cluster of m samples (τ = m τ₀),
//!
//!   σ²(τ) = 1 / (2 τ² (n − 2m + 1)) · Σ_{j=0}^{n−2m} (θ_{j+2m} − 2 θ_{j+m} + θ_j)²
//!
//! evaluated at octave-spaced m = 1, 2, 4, … ≤ (n − 1)/2. The relative 1-σ uncertainty of each
//! point is about 1/√(2 (n/m − 1)) (El-Sheimy et al., eq. 14).
//!
//! On a log-log plot each noise shows as a straight line (IEEE 952, Table C.2):
//! - quantization, slope −1: σ = √3 Q / τ;
//! - white noise (angle / velocity random walk N), slope −1/2: σ = N / √τ, read at τ = 1 s;
//! - bias instability B, the flat bottom: σ_min = √(2 ln 2 / π) B ≈ 0.664 B;
//! - rate (acceleration) random walk K, slope +1/2: σ = K √(τ / 3), read at τ = 3 s;
//! - rate ramp R, slope +1: σ = R τ / √2.
//!
//! [`identify`] finds each term on the curve: the first run of two or more points whose local
//! log-log slope is within ±0.2 of −1/2 gives N (an average of σ √τ over the run, weighted by cluster count), the
//! last run near +1/2 gives K, the lowest point between them B, and likewise −1 and +1 for Q, R.
//! Points with fewer than [`MIN_CLUSTERS`] independent clusters are drawn but not used.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum AllanError {
    #[error("need at least {need} samples for an Allan deviation, got {got}")]
    TooFew { need: usize, got: usize },
    #[error("sample interval must be positive and finite, got {0}")]
    BadInterval(f64),
    #[error("non-finite sample at index {0}")]
    NonFinite(usize),
}

/// One point of the Allan deviation curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanPoint {
    /// Cluster time τ = m τ₀, s.
    pub tau_s: f64,
    /// σ(τ), in the units of the input (rad/s for a gyro, m/s² for an accelerometer).
    pub adev: f64,
    /// Cluster size m.
    pub m: usize,
    /// n / m: the number of independent clusters.
    pub clusters: f64,
}

impl AllanPoint {
    /// Approximate relative 1-σ error of `adev` (El-Sheimy et al. 2008, eq. 14).
    pub fn relative_error(&self) -> f64 {
        1.0 / (2.0 * (self.clusters - 1.0)).max(1e-9).sqrt()
    }
}

/// Points need this many independent clusters (relative error ≲ 25 %) to enter [`identify`].
pub const MIN_CLUSTERS: f64 = 9.0;
/// Half-width of the slope windows around −1, −1/2, +1/2, +1.
const SLOPE_TOL: f64 = 0.2;
/// √(2 ln 2 / π): the flat bottom of a flicker (bias-instability) noise's Allan deviation.
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664;

/// Overlapping Allan deviation of rate samples `x` taken every `dt_s`, at octave-spaced τ.
pub fn overlapping_adev(x: &[f64], dt_s: f64) -> Result<Vec<AllanPoint>, AllanError> {
    if !(dt_s > 0.0 && dt_s.is_finite()) {
        return Err(AllanError::BadInterval(dt_s));
    }
    let n = x.len();
    if n < 3 {
        return Err(AllanError::TooFew { need: 3, got: n });
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(AllanError::NonFinite(i));
    }
    // Remove the mean first: σ(τ) is blind to it, and θ stays small (better rounding).
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut theta = Vec::with_capacity(n + 1);
    theta.push(0.0);
    let mut acc = 0.0;
    for v in x {
        acc += (v - mean) * dt_s;
        theta.push(acc);
    }
    let mut out = Vec::new();
    let mut m = 1usize;
    while 2 * m < n {
        let tau = m as f64 * dt_s;
        let terms = n - 2 * m + 1;
        let sum: f64 = (0..terms)
            .map(|j| {
                let d = theta[j + 2 * m] - 2.0 * theta[j + m] + theta[j];
                d * d
            })
            .sum();
        let avar = sum / (2.0 * tau * tau * terms as f64);
        out.push(AllanPoint {
            tau_s: tau,
            adev: avar.sqrt(),
            m,
            clusters: n as f64 / m as f64,
        });
        m *= 2;
    }
    Ok(out)
}

/// A noise coefficient read from a straight-line stretch of the curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineTerm {
    pub value: f64,
    /// τ range of the points used, s.
    pub tau_from_s: f64,
    pub tau_to_s: f64,
    pub points: usize,
}

/// Bias instability from the bottom of the curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatTerm {
    /// B = σ_min / 0.664.
    pub value: f64,
    /// τ of the minimum, s.
    pub tau_s: f64,
    /// The minimum is the last usable point: the curve had not turned up yet, so the true B is
    /// at most this.
    pub upper_bound: bool,
}

/// The noise terms found on one Allan deviation curve (`None`: that slope never showed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseTerms {
    /// Quantization Q (input unit × s).
    pub quantization: Option<LineTerm>,
    /// White noise density N (input unit × √s, i.e. unit/√Hz): ARW for a gyro, VRW for an accel.
    pub white: Option<LineTerm>,
    /// Bias instability B (input unit).
    pub bias_instability: Option<FlatTerm>,
    /// Random walk of the bias K (input unit / √s).
    pub random_walk: Option<LineTerm>,
    /// Rate ramp R (input unit / s).
    pub ramp: Option<LineTerm>,
}

/// Local log-log slope at each point (central differences, one-sided at the ends).
fn local_slopes(pts: &[AllanPoint]) -> Vec<f64> {
    let lg = |p: &AllanPoint| (p.tau_s.ln(), p.adev.max(f64::MIN_POSITIVE).ln());
    (0..pts.len())
        .map(|i| {
            let a = lg(&pts[i.saturating_sub(1)]);
            let b = lg(&pts[(i + 1).min(pts.len() - 1)]);
            if b.0 > a.0 {
                (b.1 - a.1) / (b.0 - a.0)
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Index ranges of at least two consecutive points whose slope is within SLOPE_TOL of `target`
/// (a single point is only the bend between two other slopes).
fn runs(slopes: &[f64], target: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, s) in slopes.iter().enumerate() {
        let inside = (s - target).abs() <= SLOPE_TOL;
        match (inside, start) {
            (true, None) => start = Some(i),
            (false, Some(s0)) => {
                out.push((s0, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s0) = start {
        out.push((s0, slopes.len()));
    }
    out.retain(|(a, b)| b - a >= 2);
    out
}

/// Cluster-weighted geometric mean of `coef(point)` over `pts[a..b]`.
fn line_term(
    pts: &[AllanPoint],
    (a, b): (usize, usize),
    coef: impl Fn(&AllanPoint) -> f64,
) -> LineTerm {
    let (sw, swl) = pts[a..b].iter().fold((0.0, 0.0), |(sw, swl), p| {
        (sw + p.clusters, swl + p.clusters * coef(p).ln())
    });
    LineTerm {
        value: (swl / sw).exp(),
        tau_from_s: pts[a].tau_s,
        tau_to_s: pts[b - 1].tau_s,
        points: b - a,
    }
}

/// Read Q, N, B, K, R off an Allan deviation curve (see the module docs).
pub fn identify(curve: &[AllanPoint]) -> NoiseTerms {
    let pts: Vec<AllanPoint> = curve
        .iter()
        .copied()
        .filter(|p| p.clusters >= MIN_CLUSTERS && p.adev > 0.0 && p.adev.is_finite())
        .collect();
    if pts.len() < 2 {
        return NoiseTerms::default();
    }
    let slopes = local_slopes(&pts);
    let white_run = runs(&slopes, -0.5).into_iter().next();
    let rw_run = runs(&slopes, 0.5).into_iter().last();
    let quant_run = runs(&slopes, -1.0).into_iter().next();
    let ramp_run = runs(&slopes, 1.0).into_iter().last();
    // Q = σ τ / √3;  N = σ √τ;  K = σ √(3 / τ);  R = σ √2 / τ  (IEEE 952 Table C.2).
    let quantization = quant_run.map(|r| line_term(&pts, r, |p| p.adev * p.tau_s / 3f64.sqrt()));
    let white = white_run.map(|r| line_term(&pts, r, |p| p.adev * p.tau_s.sqrt()));
    let random_walk = rw_run.map(|r| line_term(&pts, r, |p| p.adev * (3.0 / p.tau_s).sqrt()));
    let ramp = ramp_run.map(|r| line_term(&pts, r, |p| p.adev * 2f64.sqrt() / p.tau_s));
    // The bottom: the lowest point after the white-noise run's start and before the end of
    // the random-walk run (the whole curve when neither showed).
    let lo = white_run.map_or(0, |r| r.0);
    let hi = rw_run.map_or(pts.len(), |r| r.1).max(lo + 1);
    let bias_instability = pts[lo..hi]
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.adev.total_cmp(&b.1.adev))
        .map(|(i, p)| FlatTerm {
            value: p.adev / BIAS_INSTABILITY_FACTOR,
            tau_s: p.tau_s,
            upper_bound: lo + i + 1 == pts.len(),
        });
    NoiseTerms {
        quantization,
        white,
        bias_instability,
        random_walk,
        ramp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn white_noise_gives_n_over_root_tau() {
        // σ_white per sample = N / √τ₀ for density N.
        let (dt, n_density): (f64, f64) = (0.01, 0.002);
        let mut rng = StdRng::seed_from_u64(11);
        let x: Vec<f64> = (0..200_000)
            .map(|_| n_density / dt.sqrt() * rng.sample::<f64, _>(StandardNormal))
            .collect();
        let curve = overlapping_adev(&x, dt).unwrap();
        assert_eq!(curve[0].m, 1);
        assert!((curve[0].adev / (n_density / dt.sqrt()) - 1.0).abs() < 0.02);
        let terms = identify(&curve);
        let w = terms.white.unwrap();
        assert!((w.value / n_density - 1.0).abs() < 0.03, "{}", w.value);
        assert!(terms.random_walk.is_none());
    }

    #[test]
    fn ramp_and_two_point_formula() {
        // Pure ramp Ω = R t: σ(τ) = R τ / √2 exactly.
        let (dt, r) = (0.1, 0.01);
        let x: Vec<f64> = (0..1000).map(|k| r * k as f64 * dt).collect();
        for p in overlapping_adev(&x, dt).unwrap() {
            assert!((p.adev - r * p.tau_s / 2f64.sqrt()).abs() < 1e-9 * p.tau_s.max(1.0));
        }
        assert_eq!(
            overlapping_adev(&[1.0, 2.0], 1.0),
            Err(AllanError::TooFew { need: 3, got: 2 })
        );
        assert_eq!(
            overlapping_adev(&[1.0, f64::NAN, 2.0], 1.0),
            Err(AllanError::NonFinite(1))
        );
    }
}
