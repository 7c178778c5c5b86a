//! Steady state of the linear Kalman filter: the discrete algebraic Riccati equation (DARE)
//!
//!   P = A P Aᵀ + Sw − A P Cᵀ (C P Cᵀ + Sz)⁻¹ C P Aᵀ
//!
//! (the fixed point of [`LinearSystem::riccati_step`]), solved by the structure-preserving
//! doubling algorithm (Chu, Fan, Lin & Wang, "Structure-preserving algorithms for periodic
//! discrete-time algebraic Riccati equations", *Int. J. Control* 77(8), 2004; the filtering DARE
//! is the control DARE with A → Aᵀ, B → Cᵀ, Q → Sw, R → Sz):
//!
//!   A₀ = Aᵀ, G₀ = Cᵀ Sz⁻¹ C, H₀ = Sw
//!   W  = I + G_k H_k
//!   A_{k+1} = A_k W⁻¹ A_k,  G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ,  H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k
//!
//! H_k → P (quadratic convergence: H_k equals the Riccati recursion after 2ᵏ steps from P = Sw).
//! From P (a priori, P_{k|k−1}) follow the filter gain L = P Cᵀ (C P Cᵀ + Sz)⁻¹, the
//! a-posteriori covariance P_{k|k} = P − L C P, and the notes' predictor gain K = A L.

use nalgebra::SMatrix;
use thiserror::Error;

use crate::kalman::linear::{LinearKfError, LinearSystem};
use crate::kalman::update::symmetrize;

#[derive(Debug, Error, Clone, Copy, PartialEq)]
pub enum DareError {
    #[error("measurement covariance Sz is not positive definite")]
    SzNotPd,
    #[error("doubling step hit a singular I + G H")]
    Singular,
    #[error("no convergence after {0} doubling steps (is (A, C) detectable?)")]
    NotConverged(usize),
    #[error(transparent)]
    Kalman(#[from] LinearKfError),
}

/// The steady-state filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState<const N: usize, const M: usize> {
    /// A-priori covariance P_{k|k−1} (the DARE solution).
    pub p_prior: SMatrix<f64, N, N>,
    /// A-posteriori covariance P_{k|k} = P − L C P.
    pub p_post: SMatrix<f64, N, N>,
    /// Filter gain L = P Cᵀ (C P Cᵀ + Sz)⁻¹ (update x̂_{k|k} = x̂_{k|k−1} + L ν).
    pub gain_filter: SMatrix<f64, N, M>,
    /// The notes' predictor gain K = A P Cᵀ (C P Cᵀ + Sz)⁻¹ = A L.
    pub gain_predictor: SMatrix<f64, N, M>,
    /// Doubling steps taken.
    pub iterations: usize,
}

const MAX_DOUBLINGS: usize = 64;

/// Solve the filtering DARE of `sys` by doubling.
pub fn solve<const N: usize, const M: usize, const U: usize>(
    sys: &LinearSystem<N, M, U>,
) -> Result<SteadyState<N, M>, DareError> {
    let sz_chol = sys.sz.cholesky().ok_or(DareError::SzNotPd)?;
    let mut a = sys.a.transpose();
    let mut g = sys.c.transpose() * sz_chol.solve(&sys.c);
    let mut h = sys.sw;
    let eye = SMatrix::<f64, N, N>::identity();
    for it in 1..=MAX_DOUBLINGS {
        let w = eye + g * h;
        let w_inv = w.try_inverse().ok_or(DareError::Singular)?;
        let w_inv_a = w_inv * a;
        let w_inv_g = w_inv * g;
        let a_next = a * w_inv_a;
        let mut g_next = g + a * w_inv_g * a.transpose();
        let mut h_next = h + a.transpose() * h * w_inv_a;
        symmetrize(&mut g_next);
        symmetrize(&mut h_next);
        let change = (h_next - h).norm();
        let scale = h_next.norm().max(f64::MIN_POSITIVE);
        if !h_next.iter().all(|v| v.is_finite()) {
            return Err(DareError::NotConverged(it));
        }
        a = a_next;
        g = g_next;
        h = h_next;
        if change <= 1e-13 * scale {
            return steady_from_prior(sys, h, it);
        }
    }
    Err(DareError::NotConverged(MAX_DOUBLINGS))
}

fn steady_from_prior<const N: usize, const M: usize, const U: usize>(
    sys: &LinearSystem<N, M, U>,
    p: SMatrix<f64, N, N>,
    iterations: usize,
) -> Result<SteadyState<N, M>, DareError> {
    let s = sys.c * p * sys.c.transpose() + sys.sz;
    let chol = s.cholesky().ok_or(LinearKfError::InnovationCovNotPd)?;
    let pct = p * sys.c.transpose();
    let l: SMatrix<f64, N, M> = chol.solve(&pct.transpose()).transpose();
    let mut p_post = p - l * sys.c * p;
    symmetrize(&mut p_post);
    Ok(SteadyState {
        p_prior: p,
        p_post,
        gain_filter: l,
        gain_predictor: sys.a * l,
        iterations,
    })
}

/// ‖riccati_step(P) − P‖_F / ‖P‖_F: how far `p` is from the DARE fixed point.
pub fn relative_residual<const N: usize, const M: usize, const U: usize>(
    sys: &LinearSystem<N, M, U>,
    p: &SMatrix<f64, N, N>,
) -> Result<f64, DareError> {
    let next = sys.riccati_step(p)?;
    Ok((next - p).norm() / p.norm().max(f64::MIN_POSITIVE))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix1;

    #[test]
    fn scalar_random_walk_closed_form() {
        // a = 1, c = 1: P² − q P − q r = 0 → P = (q + √(q² + 4 q r)) / 2.
        let (q, r) = (0.3, 2.0);
        let sys = LinearSystem::<1, 1, 1> {
            a: Matrix1::new(1.0),
            b: Matrix1::new(0.0),
            c: Matrix1::new(1.0),
            sw: Matrix1::new(q),
            sz: Matrix1::new(r),
        };
        let ss = solve(&sys).unwrap();
        let want = 0.5 * (q + (q * q + 4.0 * q * r).sqrt());
        assert!(
            (ss.p_prior[0] - want).abs() < 1e-12,
            "{} vs {want}",
            ss.p_prior[0]
        );
        assert!((ss.p_post[0] - want * r / (want + r)).abs() < 1e-12);
    }
}
