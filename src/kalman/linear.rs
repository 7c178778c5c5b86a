//! The notes' linear discrete Kalman filter (AE 242 lecture notes, "Kalman Filter"; Simon,
//! "Kalman Filtering", *Embedded Systems Programming*, June 2001), generic and allocation-free
//! over nalgebra `SMatrix` with N states, M outputs and U inputs:
//!
//!   x_{k+1} = A x_k + B u_k + w_k,   w_k ~ N(0, Sw)
//!   y_k     = C x_k + z_k,           z_k ~ N(0, Sz)
//!
//! Two equivalent forms:
//! - [`PredictorKf`], the notes' one-step predictor: it carries x̂_{k|k−1} and P_{k|k−1} and, with
//!   the measurement y_k of x_k:
//!   K_k = A P Cᵀ (C P Cᵀ + Sz)⁻¹;
//!   x̂_{k+1|k} = (A x̂ + B u_k) + K_k (y_k − C x̂);
//!   P_{k+1|k} = A P Aᵀ + Sw − A P Cᵀ (C P Cᵀ + Sz)⁻¹ C P Aᵀ
//!   (the notes index the innovation y_{k+1} − C x̂_k; the measurement that pairs with the prior
//!   x̂_{k|k−1} is y_k, as in Simon's code).
//! - [`FilterKf`], the filter form: predict x̂ ← A x̂ + B u, P ← A P Aᵀ + Sw, then the gated
//!   Joseph-form update of [`crate::kalman::update::gated_update`] with y_k.
//!
//! The notes' printed covariance recursion ends in `− A P Cᵀ Sz⁻¹ C P Aᵀ`. That drops the
//! C P Cᵀ term from the inverse: it subtracts too much and under-reports the error covariance.
//! [`LinearSystem::riccati_step`] is the correct recursion; the literal printed one is kept only as
//! [`LinearSystem::riccati_step_notes_literal`] so a test can show the difference by Monte Carlo.

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

use crate::kalman::update::{gated_update, symmetrize, UpdateResult};

#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum LinearKfError {
    /// C P Cᵀ + Sz (or Sz) has no Cholesky factor: not symmetric positive definite.
    #[error("innovation covariance C P Cᵀ + Sz is not positive definite")]
    InnovationCovNotPd,
    #[error("non-finite value in the measurement or input")]
    NonFinite,
}

/// The model x_{k+1} = A x_k + B u_k + w_k, y_k = C x_k + z_k with Cov(w) = Sw, Cov(z) = Sz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearSystem<const N: usize, const M: usize, const U: usize> {
    pub a: SMatrix<f64, N, N>,
    pub b: SMatrix<f64, N, U>,
    pub c: SMatrix<f64, M, N>,
    pub sw: SMatrix<f64, N, N>,
    pub sz: SMatrix<f64, M, M>,
}

impl<const N: usize, const M: usize, const U: usize> LinearSystem<N, M, U> {
    /// A x + B u: the noise-free state transition.
    pub fn propagate(&self, x: &SVector<f64, N>, u: &SVector<f64, U>) -> SVector<f64, N> {
        self.a * x + self.b * u
    }

    /// Predictor gain K = A P Cᵀ (C P Cᵀ + Sz)⁻¹ for the a-priori covariance `p` (the notes'
    /// K_k), with S = C P Cᵀ + Sz.
    pub fn predictor_gain(
        &self,
        p: &SMatrix<f64, N, N>,
    ) -> Result<(SMatrix<f64, N, M>, SMatrix<f64, M, M>), LinearKfError> {
        let s = self.c * p * self.c.transpose() + self.sz;
        let chol = s.cholesky().ok_or(LinearKfError::InnovationCovNotPd)?;
        let apct = self.a * p * self.c.transpose(); // N×M
                                                    // K = A P Cᵀ S⁻¹ = (S⁻¹ (A P Cᵀ)ᵀ)ᵀ, S symmetric.
        let k = chol.solve(&apct.transpose()).transpose();
        Ok((k, s))
    }

    /// One step of the correct Riccati recursion for the a-priori covariance:
    /// P⁺ = A P Aᵀ + Sw − A P Cᵀ (C P Cᵀ + Sz)⁻¹ C P Aᵀ (Simon 2001; Anderson & Moore,
    /// *Optimal Filtering*, 1979, eq. 3.1.11). Written as A P Aᵀ + Sw − K S Kᵀ.
    pub fn riccati_step(
        &self,
        p: &SMatrix<f64, N, N>,
    ) -> Result<SMatrix<f64, N, N>, LinearKfError> {
        let (k, s) = self.predictor_gain(p)?;
        let mut pn = self.a * p * self.a.transpose() + self.sw - k * s * k.transpose();
        symmetrize(&mut pn);
        Ok(pn)
    }

    /// The recursion exactly as the lecture notes print it:
    /// P⁺ = A P Aᵀ + Sw − A P Cᵀ Sz⁻¹ C P Aᵀ. WRONG (it omits C P Cᵀ inside the inverse and so
    /// under-reports the covariance); kept only to demonstrate that in a test. Never use it in a
    /// filter.
    pub fn riccati_step_notes_literal(
        &self,
        p: &SMatrix<f64, N, N>,
    ) -> Result<SMatrix<f64, N, N>, LinearKfError> {
        let chol = self
            .sz
            .cholesky()
            .ok_or(LinearKfError::InnovationCovNotPd)?;
        let apct = self.a * p * self.c.transpose();
        let sz_inv_cpat = chol.solve(&apct.transpose()); // Sz⁻¹ C P Aᵀ, M×N
        let mut pn = self.a * p * self.a.transpose() + self.sw - apct * sz_inv_cpat;
        symmetrize(&mut pn);
        Ok(pn)
    }
}

/// Running mean of the normalised innovation squared νᵀ S⁻¹ ν: for a consistent filter it
/// averages to M (Bar-Shalom et al., *Estimation with Applications to Tracking and
/// Navigation*, 2001, §5.4.2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NisStats {
    sum: f64,
    count: u64,
}

impl NisStats {
    pub fn record(&mut self, nis: f64) {
        if nis.is_finite() {
            self.sum += nis;
            self.count += 1;
        }
    }
    pub fn count(&self) -> u64 {
        self.count
    }
    /// Mean NIS, NaN before the first record.
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }
}

/// What one predictor step saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorStep<const N: usize, const M: usize> {
    pub innovation: SVector<f64, M>,
    pub innovation_cov: SMatrix<f64, M, M>,
    pub nis: f64,
    pub gain: SMatrix<f64, N, M>,
}

/// The notes' one-step predictor form: state x̂_{k|k−1}, covariance P_{k|k−1}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictorKf<const N: usize, const M: usize, const U: usize> {
    pub sys: LinearSystem<N, M, U>,
    /// x̂_{k|k−1}: the estimate of x_k from y_0 … y_{k−1}.
    pub x: SVector<f64, N>,
    /// P_{k|k−1}.
    pub p: SMatrix<f64, N, N>,
    pub nis: NisStats,
}

impl<const N: usize, const M: usize, const U: usize> PredictorKf<N, M, U> {
    pub fn new(sys: LinearSystem<N, M, U>, x0: SVector<f64, N>, p0: SMatrix<f64, N, N>) -> Self {
        Self {
            sys,
            x: x0,
            p: p0,
            nis: NisStats::default(),
        }
    }

    /// With y_k (measurement of x_k) and u_k, move to x̂_{k+1|k}, P_{k+1|k}.
    pub fn step(
        &mut self,
        u: &SVector<f64, U>,
        y: &SVector<f64, M>,
    ) -> Result<PredictorStep<N, M>, LinearKfError> {
        if !y.iter().chain(u.iter()).all(|v| v.is_finite()) {
            return Err(LinearKfError::NonFinite);
        }
        let (k, s) = self.sys.predictor_gain(&self.p)?;
        let innovation = y - self.sys.c * self.x;
        let nis = match s.cholesky() {
            Some(ch) => innovation.dot(&ch.solve(&innovation)),
            None => return Err(LinearKfError::InnovationCovNotPd),
        };
        self.nis.record(nis);
        self.x = self.sys.propagate(&self.x, u) + k * innovation;
        let mut pn =
            self.sys.a * self.p * self.sys.a.transpose() + self.sys.sw - k * s * k.transpose();
        symmetrize(&mut pn);
        self.p = pn;
        Ok(PredictorStep {
            innovation,
            innovation_cov: s,
            nis,
            gain: k,
        })
    }
}

/// The filter form: predict with the model, update through the one gated Joseph update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterKf<const N: usize, const M: usize, const U: usize> {
    pub sys: LinearSystem<N, M, U>,
    /// x̂_{k|k} after `update`, x̂_{k+1|k} after `predict`.
    pub x: SVector<f64, N>,
    pub p: SMatrix<f64, N, N>,
    /// χ² threshold on the NIS (`f64::INFINITY`: no gate).
    pub gate: f64,
    pub nis: NisStats,
}

impl<const N: usize, const M: usize, const U: usize> FilterKf<N, M, U> {
    pub fn new(sys: LinearSystem<N, M, U>, x0: SVector<f64, N>, p0: SMatrix<f64, N, N>) -> Self {
        Self {
            sys,
            x: x0,
            p: p0,
            gate: f64::INFINITY,
            nis: NisStats::default(),
        }
    }

    /// x̂ ← A x̂ + B u, P ← A P Aᵀ + Sw (the notes' covariance prediction).
    pub fn predict(&mut self, u: &SVector<f64, U>) -> Result<(), LinearKfError> {
        if !u.iter().all(|v| v.is_finite()) {
            return Err(LinearKfError::NonFinite);
        }
        self.x = self.sys.propagate(&self.x, u);
        let mut pn = self.sys.a * self.p * self.sys.a.transpose() + self.sys.sw;
        symmetrize(&mut pn);
        self.p = pn;
        Ok(())
    }

    /// Fuse y_k with the full measurement model (C, Sz).
    pub fn update(&mut self, y: &SVector<f64, M>) -> UpdateResult<M> {
        let innov = y - self.sys.c * self.x;
        let res = gated_update(
            &mut self.x,
            &mut self.p,
            &innov,
            &self.sys.c,
            &self.sys.sz,
            self.gate,
        );
        if res.fused() {
            self.nis.record(res.nis);
        }
        res
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Vector1};

    fn scalar(a: f64, sw: f64, sz: f64) -> LinearSystem<1, 1, 1> {
        LinearSystem {
            a: Matrix1::new(a),
            b: Matrix1::new(1.0),
            c: Matrix1::new(1.0),
            sw: Matrix1::new(sw),
            sz: Matrix1::new(sz),
        }
    }

    #[test]
    fn scalar_riccati_matches_hand_formula() {
        // Scalar: P⁺ = a²P + q − a²P²/(P + r).
        let sys = scalar(0.9, 0.5, 2.0);
        let p = Matrix1::new(3.0);
        let want = 0.81 * 3.0 + 0.5 - 0.81 * 9.0 / 5.0;
        assert!((sys.riccati_step(&p).unwrap()[0] - want).abs() < 1e-12);
        let literal = 0.81 * 3.0 + 0.5 - 0.81 * 9.0 / 2.0;
        assert!((sys.riccati_step_notes_literal(&p).unwrap()[0] - literal).abs() < 1e-12);
    }

    #[test]
    fn predictor_and_filter_forms_agree() {
        // x̂_{k+1|k} of the predictor equals predict(update(x̂_{k|k−1})) of the filter form.
        let sys = scalar(0.95, 0.1, 1.0);
        let mut pred = PredictorKf::new(sys, Vector1::new(0.3), Matrix1::new(2.0));
        let mut filt = FilterKf::new(sys, Vector1::new(0.3), Matrix1::new(2.0));
        for k in 0..50 {
            let y = Vector1::new((k as f64 * 0.37).sin());
            let u = Vector1::new(0.1);
            pred.step(&u, &y).unwrap();
            assert!(filt.update(&y).fused());
            filt.predict(&u).unwrap();
            assert!((pred.x[0] - filt.x[0]).abs() < 1e-12);
            assert!((pred.p[0] - filt.p[0]).abs() < 1e-12);
        }
        assert_eq!(pred.nis.count(), 50);
        assert!((pred.nis.mean() - filt.nis.mean()).abs() < 1e-12);
    }

    #[test]
    fn nan_measurement_is_an_error() {
        let mut pred = PredictorKf::new(scalar(1.0, 1.0, 1.0), Vector1::zeros(), Matrix1::new(1.0));
        assert_eq!(
            pred.step(&Vector1::zeros(), &Vector1::new(f64::NAN)),
            Err(LinearKfError::NonFinite)
        );
    }
}
