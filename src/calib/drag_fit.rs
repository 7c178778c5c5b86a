//! Fit of the multirotor drag model (filter/aiding/drag.rs, EKF3's EK3_DRAG_BCOEF_X/Y and
//! EK3_DRAG_MCOEF) to a GPS-aided flight: the body x/y specific force against the velocity
//! relative to the air, with the wind an unknown constant.
//!
//! Each observation is one averaging window (body FRD, m/s², m/s): the mean bias-corrected
//! specific force f_x, f_y, the attitude C_bn and the GPS-aided ground velocity v_n (NED), the
//! air density ρ. With v = C_bn (v_n − w), w = (w_N, w_E, 0) the wind:
//!   f_x = −(ρ/2) β_x v_x |v_x| − M (ρ/ρ₀) v_x,   f_y = −(ρ/2) β_y v_y |v_y| − M (ρ/ρ₀) v_y,
//! β_i = 1/B_i. For a given wind the model is linear in θ = (β_x, β_y, M): ordinary least squares
//! (normal equations) with θ ≥ 0 (a negative coefficient is dropped and the rest refitted). The
//! wind is the one minimising the residual sum of squares, found by a grid over ±`WIND_SPAN_MPS`
//! refined twice around the best point (variable projection: Golub & Pereyra, SIAM J. Numer.
//! Anal. 10(2), 1973). Standard errors from σ̂² (AᵀA)⁻¹ at the optimum.

use nalgebra::{Matrix3, Vector2, Vector3};

/// One averaging window of a flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragObservation {
    /// Mean bias-corrected specific force along body x and y, m/s².
    pub f_xy: Vector2<f64>,
    /// Body → NED attitude as a DCM (C_nb) at the window's middle.
    pub c_nb: Matrix3<f64>,
    /// Ground velocity, NED, m/s.
    pub v_ned: Vector3<f64>,
    /// Air density, kg/m³.
    pub rho: f64,
}

/// The fitted model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragFit {
    /// Ballistic coefficients, kg/m² (0 = the bluff-body term not seen), with standard errors.
    pub bcoef_x: f64,
    pub bcoef_y: f64,
    pub bcoef_x_se: f64,
    pub bcoef_y_se: f64,
    /// Momentum-drag coefficient, 1/s, and its standard error.
    pub mcoef: f64,
    pub mcoef_se: f64,
    /// The constant wind, NED north/east, m/s.
    pub wind_ne_mps: Vector2<f64>,
    /// RMS of the specific-force residuals, m/s².
    pub residual_rms_mps2: f64,
    /// Observations used.
    pub n: usize,
}

/// Largest wind searched, m/s per horizontal component.
pub const WIND_SPAN_MPS: f64 = 20.0;
const SEA_LEVEL_DENSITY: f64 = crate::filter::aiding::drag::SEA_LEVEL_DENSITY;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DragFitError {
    #[error("only {0} airborne windows with GPS: at least 50 (5 s) are needed")]
    TooFew(usize),
    #[error(
        "the drag model is not observable in this flight (fly at several speeds and headings)"
    )]
    Unobservable,
}

/// Rows of the linear model at wind `w` (one per axis and observation): regressors for
/// (β_x, β_y, M) and the measured force.
fn rows(obs: &[DragObservation], w: &Vector2<f64>) -> Vec<([f64; 3], f64)> {
    let wn = Vector3::new(w.x, w.y, 0.0);
    let mut out = Vec::with_capacity(2 * obs.len());
    for o in obs {
        let v = o.c_nb.transpose() * (o.v_ned - wn);
        let m = o.rho / SEA_LEVEL_DENSITY;
        out.push(([-0.5 * o.rho * v.x * v.x.abs(), 0.0, -m * v.x], o.f_xy.x));
        out.push(([0.0, -0.5 * o.rho * v.y * v.y.abs(), -m * v.y], o.f_xy.y));
    }
    out
}

/// Least squares over the columns in `use_col`; returns θ (unused = 0), RSS, and (AᵀA)⁻¹.
fn solve(
    rows: &[([f64; 3], f64)],
    use_col: [bool; 3],
) -> Option<(Vector3<f64>, f64, Matrix3<f64>)> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for (a, b) in rows {
        let a = Vector3::from_fn(|i, _| if use_col[i] { a[i] } else { 0.0 });
        ata += a * a.transpose();
        atb += a * *b;
    }
    for i in 0..3 {
        if !use_col[i] {
            ata[(i, i)] = 1.0;
        }
    }
    let inv = ata.try_inverse()?;
    let theta = inv * atb;
    let rss = rows
        .iter()
        .map(|(a, b)| {
            let pred: f64 = (0..3).map(|i| a[i] * theta[i]).sum();
            (b - pred).powi(2)
        })
        .sum();
    Some((theta, rss, inv))
}

/// θ ≥ 0: drop negative coefficients and refit (at most three passes).
fn solve_nonneg(rows: &[([f64; 3], f64)]) -> Option<(Vector3<f64>, f64, Matrix3<f64>)> {
    let mut use_col = [true; 3];
    for _ in 0..3 {
        let (theta, rss, inv) = solve(rows, use_col)?;
        let neg: Vec<usize> = (0..3).filter(|&i| use_col[i] && theta[i] < 0.0).collect();
        if neg.is_empty() {
            return Some((theta, rss, inv));
        }
        for i in neg {
            use_col[i] = false;
        }
    }
    None
}

/// Fit the drag model and the constant wind to `obs`.
pub fn fit(obs: &[DragObservation]) -> Result<DragFit, DragFitError> {
    if obs.len() < 50 {
        return Err(DragFitError::TooFew(obs.len()));
    }
    let rss_at = |w: &Vector2<f64>| solve_nonneg(&rows(obs, w)).map(|(_, rss, _)| rss);
    let mut best = Vector2::zeros();
    let mut best_rss = rss_at(&best).ok_or(DragFitError::Unobservable)?;
    // Grid, then two refinements around the best point: steps 1, 0.1, 0.01 m/s.
    let mut step = 1.0;
    let mut span = WIND_SPAN_MPS;
    for _ in 0..3 {
        let centre = best;
        let k = (span / step).round() as i32;
        for i in -k..=k {
            for j in -k..=k {
                let w = centre + Vector2::new(f64::from(i) * step, f64::from(j) * step);
                if let Some(rss) = rss_at(&w) {
                    if rss < best_rss {
                        best_rss = rss;
                        best = w;
                    }
                }
            }
        }
        span = step;
        step /= 10.0;
    }
    let r = rows(obs, &best);
    let (theta, rss, inv) = solve_nonneg(&r).ok_or(DragFitError::Unobservable)?;
    let dof = (r.len() as f64 - 5.0).max(1.0);
    let s2 = rss / dof;
    let se = |i: usize| (s2 * inv[(i, i)]).max(0.0).sqrt();
    // B = 1/β; its standard error by first-order propagation, σ_B = σ_β / β².
    let b = |i: usize| {
        if theta[i] > 0.0 {
            (1.0 / theta[i], se(i) / theta[i].powi(2))
        } else {
            (0.0, 0.0)
        }
    };
    let ((bx, bx_se), (by, by_se)) = (b(0), b(1));
    if !(theta.iter().all(|x| x.is_finite()) && theta.iter().any(|x| *x > 0.0)) {
        return Err(DragFitError::Unobservable);
    }
    Ok(DragFit {
        bcoef_x: bx,
        bcoef_y: by,
        bcoef_x_se: bx_se,
        bcoef_y_se: by_se,
        mcoef: theta[2],
        mcoef_se: se(2),
        wind_ne_mps: best,
        residual_rms_mps2: (rss / r.len() as f64).sqrt(),
        n: obs.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::config::DragConfig;
    use nalgebra::Rotation3;
    use rand::{Rng, SeedableRng};

    #[test]
    fn recovers_coefficients_and_wind_from_synthetic_windows() {
        // Forces from the filter's own model (drag.rs) at known coefficients and wind, with
        // 0.1 m/s² noise, over headings and speeds.
        let truth = DragConfig {
            bcoef_x: 20.0,
            bcoef_y: 30.0,
            mcoef: 0.15,
            noise_mps2: 0.5,
        };
        let wind = Vector3::new(-3.0, 2.0, 0.0);
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let rho = 1.15;
        let obs: Vec<DragObservation> = (0..600)
            .map(|k| {
                let yaw = f64::from(k) * 0.05;
                let c_nb = Rotation3::from_euler_angles(0.0, 0.0, yaw).into_inner();
                let v_ned = Vector3::new(
                    8.0 * (0.01 * f64::from(k)).sin(),
                    6.0 * (0.013 * f64::from(k)).cos(),
                    0.0,
                );
                let v = c_nb.transpose() * (v_ned - wind);
                let (f, _) = truth.force_and_slope(v.x, v.y, rho);
                DragObservation {
                    f_xy: Vector2::new(f[0], f[1])
                        + Vector2::new(rng.gen_range(-0.17..0.17), rng.gen_range(-0.17..0.17)),
                    c_nb,
                    v_ned,
                    rho,
                }
            })
            .collect();
        let got = fit(&obs).expect("fits");
        assert!((got.bcoef_x / 20.0 - 1.0).abs() < 0.1, "{got:?}");
        assert!((got.bcoef_y / 30.0 - 1.0).abs() < 0.1, "{got:?}");
        assert!((got.mcoef / 0.15 - 1.0).abs() < 0.1, "{got:?}");
        assert!((got.wind_ne_mps - wind.xy()).norm() < 0.3, "{got:?}");
        assert!(got.residual_rms_mps2 < 0.15);
        assert_eq!(fit(&obs[..10]), Err(DragFitError::TooFew(10)));
    }
}
