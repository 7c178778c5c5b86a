//! The AE 242 notes' two thermometers: "200 samples are recorded when temperature input is
//! 5 units. What can be deduced about the thermometers?" One reads with a constant bias and
//! little noise, the other without bias but noisy. Two cases:
//!
//! - Static ("bias and drift can be estimated by suitable curve fitting"): fit
//!   reading − input = bias + drift·(t − t̄) by least squares ([`crate::calib::static_fit`]);
//!   the bias ± its standard error and the residual σ tell a bias from noise.
//! - Dynamic ("bias and drift (time varying) can be estimated by … Kalman filter"): the input
//!   changes and the precise thermometer's bias drifts as a random walk. With that thermometer
//!   alone, y = T + b, the state [T, b] is not observable (C = [1 1], A = I: the observability
//!   matrix [C; C A] has rank 1 — only T + b is seen). The noisy but unbiased thermometer is the
//!   reference that makes it observable: C = [[1, 1], [1, 0]] has rank 2. The filter then takes
//!   the temperature's fast changes from the precise thermometer and the bias from the
//!   long-run difference between the two. Model (discrete, step Δt, both states random walks):
//!   A = I, Sw = diag(q_T, q_b) Δt, Sz = diag(σ_biased², σ_noisy²).

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use crate::calib::static_fit::{fit_line, FitError, LineFit};
use crate::kalman::linear::{FilterKf, LinearKfError, LinearSystem};

/// A thermometer's error model: reading = true + bias + N(0, σ²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thermometer {
    pub bias: f64,
    pub noise_sigma: f64,
}

/// The static experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticCase {
    /// The held input, units.
    pub input: f64,
    pub samples: usize,
    /// Sample interval, s.
    pub dt_s: f64,
    pub biased: Thermometer,
    pub noisy: Thermometer,
}

impl Default for StaticCase {
    fn default() -> Self {
        Self {
            input: 5.0,
            samples: 200,
            dt_s: 1.0,
            biased: Thermometer {
                bias: 0.8,
                noise_sigma: 0.05,
            },
            noisy: Thermometer {
                bias: 0.0,
                noise_sigma: 0.8,
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct StaticResult {
    pub t_s: Vec<f64>,
    pub biased_readings: Vec<f64>,
    pub noisy_readings: Vec<f64>,
    /// Fits of reading − input: bias, drift (units/s), residual σ.
    pub biased_fit: LineFit,
    pub noisy_fit: LineFit,
}

fn gauss(rng: &mut StdRng) -> f64 {
    rng.sample(StandardNormal)
}

/// Record both thermometers at the held input and fit each.
pub fn run_static(case: &StaticCase, seed: u64) -> Result<StaticResult, FitError> {
    let mut rng = StdRng::seed_from_u64(seed);
    let t_s: Vec<f64> = (0..case.samples).map(|i| i as f64 * case.dt_s).collect();
    let mut read = |th: &Thermometer| -> Vec<f64> {
        (0..case.samples)
            .map(|_| case.input + th.bias + th.noise_sigma * gauss(&mut rng))
            .collect()
    };
    let biased_readings = read(&case.biased);
    let noisy_readings = read(&case.noisy);
    let err = |r: &[f64]| r.iter().map(|v| v - case.input).collect::<Vec<_>>();
    Ok(StaticResult {
        biased_fit: fit_line(&t_s, &err(&biased_readings))?,
        noisy_fit: fit_line(&t_s, &err(&noisy_readings))?,
        t_s,
        biased_readings,
        noisy_readings,
    })
}

/// The dynamic experiment: changing input, drifting bias on the precise thermometer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicCase {
    pub samples: usize,
    pub dt_s: f64,
    /// Initial bias of the precise thermometer, units.
    pub bias0: f64,
    /// True bias random-walk density, units/√s.
    pub bias_rw: f64,
    pub biased_sigma: f64,
    pub noisy_sigma: f64,
    /// The filter's temperature random-walk density q_T^½, units/√s (tuning: the input is
    /// unknown to the filter).
    pub filter_temp_rw: f64,
}

impl Default for DynamicCase {
    fn default() -> Self {
        Self {
            samples: 600,
            dt_s: 1.0,
            bias0: 0.8,
            bias_rw: 0.02,
            biased_sigma: 0.05,
            noisy_sigma: 0.8,
            filter_temp_rw: 0.5,
        }
    }
}

impl DynamicCase {
    /// The true input: 5 units, a slow 3-unit swing of period 300 s, a +2 step at 150 s and
    /// a −3 step at 400 s.
    pub fn input(&self, t_s: f64) -> f64 {
        let step = if t_s >= 400.0 {
            -1.0
        } else if t_s >= 150.0 {
            2.0
        } else {
            0.0
        };
        5.0 + 3.0 * (2.0 * std::f64::consts::PI * t_s / 300.0).sin() + step
    }

    /// The filter's model, state [temperature, bias], measurements [precise, noisy].
    pub fn system(&self) -> LinearSystem<2, 2, 1> {
        LinearSystem {
            a: Matrix2::identity(),
            b: SMatrix::<f64, 2, 1>::zeros(),
            c: Matrix2::new(1.0, 1.0, 1.0, 0.0),
            sw: Matrix2::from_diagonal(&Vector2::new(
                self.filter_temp_rw.powi(2) * self.dt_s,
                self.bias_rw.powi(2) * self.dt_s,
            )),
            sz: Matrix2::from_diagonal(&Vector2::new(
                self.biased_sigma.powi(2),
                self.noisy_sigma.powi(2),
            )),
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct DynamicResult {
    pub t_s: Vec<f64>,
    pub true_temp: Vec<f64>,
    pub true_bias: Vec<f64>,
    pub biased_readings: Vec<f64>,
    pub noisy_readings: Vec<f64>,
    pub est_temp: Vec<f64>,
    pub est_temp_sigma: Vec<f64>,
    pub est_bias: Vec<f64>,
    pub est_bias_sigma: Vec<f64>,
    pub nis_mean: f64,
}

/// Rank of the observability matrix [C; C A] of a 2-state model (tolerance 1e-9).
pub fn observability_rank<const M: usize>(a: &Matrix2<f64>, c: &SMatrix<f64, M, 2>) -> usize {
    let ca = c * a;
    // Rank 2 iff some 2×2 minor of the stacked rows is non-zero.
    let rows: Vec<[f64; 2]> = (0..M)
        .map(|i| [c[(i, 0)], c[(i, 1)]])
        .chain((0..M).map(|i| [ca[(i, 0)], ca[(i, 1)]]))
        .collect();
    let any_row = rows.iter().any(|r| r[0].abs() > 1e-9 || r[1].abs() > 1e-9);
    let full = rows.iter().enumerate().any(|(i, r)| {
        rows[i + 1..]
            .iter()
            .any(|s| (r[0] * s[1] - r[1] * s[0]).abs() > 1e-9)
    });
    usize::from(any_row) + usize::from(full)
}

/// Simulate the dynamic case and track it with the [T, b] Kalman filter.
pub fn run_dynamic(case: &DynamicCase, seed: u64) -> Result<DynamicResult, LinearKfError> {
    let mut rng = StdRng::seed_from_u64(seed);
    let sys = case.system();
    // Start knowing neither: T from the first precise reading is off by the bias, so a wide P.
    let mut kf = FilterKf::new(
        sys,
        Vector2::new(case.input(0.0), 0.0),
        Matrix2::from_diagonal(&Vector2::new(10.0, 4.0)),
    );
    let mut out = DynamicResult::default();
    let mut bias = case.bias0;
    let zero = SVector::<f64, 1>::zeros();
    for k in 0..case.samples {
        let t = k as f64 * case.dt_s;
        if k > 0 {
            bias += case.bias_rw * case.dt_s.sqrt() * gauss(&mut rng);
            kf.predict(&zero)?;
        }
        let temp = case.input(t);
        let ya = temp + bias + case.biased_sigma * gauss(&mut rng);
        let yb = temp + case.noisy_sigma * gauss(&mut rng);
        if !kf.update(&Vector2::new(ya, yb)).fused() {
            return Err(LinearKfError::InnovationCovNotPd);
        }
        out.t_s.push(t);
        out.true_temp.push(temp);
        out.true_bias.push(bias);
        out.biased_readings.push(ya);
        out.noisy_readings.push(yb);
        out.est_temp.push(kf.x[0]);
        out.est_temp_sigma.push(kf.p[(0, 0)].sqrt());
        out.est_bias.push(kf.x[1]);
        out.est_bias_sigma.push(kf.p[(1, 1)].sqrt());
    }
    out.nis_mean = kf.nis.mean();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix1x2;

    #[test]
    fn static_fit_tells_bias_from_noise() {
        let case = StaticCase::default();
        let r = run_static(&case, 7).unwrap();
        let b = r.biased_fit;
        let n = r.noisy_fit;
        // The biased thermometer's bias is many standard errors from 0, the noisy one's is not.
        assert!((b.bias - 0.8).abs() < 4.0 * b.bias_se && b.bias / b.bias_se > 50.0);
        assert!(n.bias.abs() < 4.0 * n.bias_se);
        assert!((b.residual_sigma / 0.05 - 1.0).abs() < 0.2);
        assert!((n.residual_sigma / 0.8 - 1.0).abs() < 0.2);
    }

    #[test]
    fn reference_makes_bias_observable() {
        let a = Matrix2::identity();
        assert_eq!(observability_rank(&a, &Matrix1x2::new(1.0, 1.0)), 1);
        assert_eq!(observability_rank(&a, &Matrix2::new(1.0, 1.0, 1.0, 0.0)), 2);
    }

    #[test]
    fn dynamic_filter_tracks_drifting_bias_within_its_sigma() {
        let case = DynamicCase::default();
        let r = run_dynamic(&case, 3).unwrap();
        let from = 100;
        let n = (r.t_s.len() - from) as f64;
        let err2: f64 = (from..r.t_s.len())
            .map(|i| (r.est_bias[i] - r.true_bias[i]).powi(2))
            .sum();
        let sig2: f64 = (from..r.t_s.len())
            .map(|i| r.est_bias_sigma[i].powi(2))
            .sum();
        let ratio = (err2 / sig2).sqrt();
        assert!(
            ratio > 0.5 && ratio < 1.6,
            "bias RMS / reported σ = {ratio}"
        );
        // The bias moved by more than the filter's error: it really was tracked.
        let moved = r
            .true_bias
            .iter()
            .fold(0.0f64, |m, b| m.max((b - case.bias0).abs()));
        assert!(moved > 2.0 * (err2 / n).sqrt(), "moved {moved}");
    }
}
