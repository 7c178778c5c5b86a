//! Static-case calibration by least squares: a constant (bias) plus a linear drift,
//! y_i = b + d (t_i − t̄) + e_i, with the standard errors of both coefficients and the residual
//! standard deviation (the noise σ). The AE 242 notes: "Bias and drift can be estimated by
//! suitable curve fitting (static case)". Ordinary least squares for a straight line
//! (e.g. Montgomery & Runger, *Applied Statistics and Probability for Engineers*, §11.2–11.4):
//!
//!   d = Σ (t_i − t̄)(y_i − ȳ) / Σ (t_i − t̄)²,   b = ȳ (the value at the mid time t̄)
//!   σ̂² = Σ r_i² / (n − 2),  se(d) = σ̂ / √Σ (t_i − t̄)²,  se(b) = σ̂ / √n
//!
//! The bias is reported at the mid time t̄, where it is uncorrelated with the drift. These
//! standard errors assume white residuals; with coloured noise (bias instability) they are
//! optimistic, which the Allan deviation shows.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FitError {
    #[error("need at least 3 finite samples for a line fit, got {0}")]
    TooFew(usize),
    #[error("time and value series differ in length ({0} vs {1})")]
    Length(usize, usize),
    #[error("all samples at the same time: drift is undetermined")]
    NoTimeSpan,
}

/// y ≈ bias + drift (t − t_mid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// Value at `t_mid` (the bias when the true input is subtracted first).
    pub bias: f64,
    pub bias_se: f64,
    /// Drift per unit of t.
    pub drift: f64,
    pub drift_se: f64,
    /// Residual standard deviation (noise σ), n − 2 degrees of freedom.
    pub residual_sigma: f64,
    pub t_mid: f64,
    pub n: usize,
}

impl LineFit {
    /// The fitted value at time t.
    pub fn at(&self, t: f64) -> f64 {
        self.bias + self.drift * (t - self.t_mid)
    }
}

/// Least-squares bias + drift of `y` against `t`; non-finite pairs are skipped.
pub fn fit_line(t: &[f64], y: &[f64]) -> Result<LineFit, FitError> {
    if t.len() != y.len() {
        return Err(FitError::Length(t.len(), y.len()));
    }
    let pairs = || {
        t.iter()
            .zip(y)
            .filter(|(a, b)| a.is_finite() && b.is_finite())
    };
    let n = pairs().count();
    if n < 3 {
        return Err(FitError::TooFew(n));
    }
    let nf = n as f64;
    let (st, sy) = pairs().fold((0.0, 0.0), |(a, b), (t, y)| (a + t, b + y));
    let (t_mid, y_mean) = (st / nf, sy / nf);
    let (stt, sty) = pairs().fold((0.0, 0.0), |(a, b), (t, y)| {
        let dt = t - t_mid;
        (a + dt * dt, b + dt * (y - y_mean))
    });
    if stt <= 0.0 {
        return Err(FitError::NoTimeSpan);
    }
    let drift = sty / stt;
    let ssr: f64 = pairs()
        .map(|(t, y)| (y - y_mean - drift * (t - t_mid)).powi(2))
        .sum();
    let residual_sigma = (ssr / (nf - 2.0)).sqrt();
    Ok(LineFit {
        bias: y_mean,
        bias_se: residual_sigma / nf.sqrt(),
        drift,
        drift_se: residual_sigma / stt.sqrt(),
        residual_sigma,
        t_mid,
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_line_and_hand_residuals() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = t.iter().map(|t| 2.0 + 0.5 * t).collect();
        let f = fit_line(&t, &y).unwrap();
        assert!((f.drift - 0.5).abs() < 1e-12 && (f.at(0.0) - 2.0).abs() < 1e-12);
        assert!(f.residual_sigma < 1e-12);
        // Residuals +1, −1, −1, +1 around a flat line: σ̂² = 4 / 2, se(b) = √2 / 2.
        let f = fit_line(&t, &[1.0, -1.0, -1.0, 1.0]).unwrap();
        assert!(f.drift.abs() < 1e-12);
        assert!((f.residual_sigma - 2f64.sqrt()).abs() < 1e-12);
        assert!((f.bias_se - 2f64.sqrt() / 2.0).abs() < 1e-12);
        assert!((f.drift_se - 2f64.sqrt() / 5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(fit_line(&[0.0, 1.0], &[1.0, 2.0]), Err(FitError::TooFew(2)));
        assert_eq!(
            fit_line(&[1.0; 4], &[1.0, 2.0, 3.0, 4.0]),
            Err(FitError::NoTimeSpan)
        );
        assert_eq!(fit_line(&[1.0; 4], &[1.0]), Err(FitError::Length(4, 1)));
        let f = fit_line(&[0.0, 1.0, f64::NAN, 2.0, 3.0], &[0.0, 1.0, 5.0, 2.0, 3.0]).unwrap();
        assert_eq!(f.n, 4);
    }
}
