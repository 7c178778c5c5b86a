//! Dan Simon's vehicle example ("Kalman Filtering", *Embedded Systems Programming*, June 2001),
//! as the AE 242 notes give it: a vehicle on a straight line, state x = [position ft,
//! velocity ft/s], commanded acceleration u (ft/s²), step T (s):
//!
//!   x_{k+1} = [[1, T], [0, 1]] x_k + [T²/2, T]ᵀ u_k + w_k,     y_k = [1 0] x_k + z_k
//!
//! The process noise is an acceleration noise a_w ~ N(0, σ_a²) entering like u, so
//! w_k = [T²/2, T]ᵀ a_w and Sw = σ_a² [[T⁴/4, T³/2], [T³/2, T²]] (Simon's `Sw`). (Simon's MATLAB
//! draws the two components of w independently, which does not match his own Sw; here w is
//! drawn from Sw exactly.) Sz = σ_z². The true state and the estimate both start at 0 and
//! P₀ = Sw, as in Simon's code.

use nalgebra::{Matrix1, Matrix2, Vector1, Vector2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use crate::kalman::linear::{FilterKf, LinearKfError, LinearSystem, PredictorKf};

/// Simon's numbers (feet, seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimonParams {
    /// Step T, s.
    pub dt_s: f64,
    /// Commanded acceleration u, ft/s².
    pub accel_cmd_ftps2: f64,
    /// Acceleration (process) noise σ_a, ft/s².
    pub accel_noise_ftps2: f64,
    /// Position measurement noise σ_z, ft.
    pub meas_noise_ft: f64,
    pub duration_s: f64,
}

impl Default for SimonParams {
    fn default() -> Self {
        Self {
            dt_s: 0.1,
            accel_cmd_ftps2: 1.0,
            accel_noise_ftps2: 0.2,
            meas_noise_ft: 10.0,
            duration_s: 60.0,
        }
    }
}

impl SimonParams {
    /// A, B, C, Sw, Sz of the example.
    pub fn system(&self) -> LinearSystem<2, 1, 1> {
        let t = self.dt_s;
        let qa = self.accel_noise_ftps2.powi(2);
        LinearSystem {
            a: Matrix2::new(1.0, t, 0.0, 1.0),
            b: Vector2::new(0.5 * t * t, t),
            c: nalgebra::Matrix1x2::new(1.0, 0.0),
            sw: qa * Matrix2::new(t.powi(4) / 4.0, t.powi(3) / 2.0, t.powi(3) / 2.0, t * t),
            sz: Matrix1::new(self.meas_noise_ft.powi(2)),
        }
    }

    /// Number of samples k = 0 … n−1 with t_k = k T ≤ duration.
    pub fn steps(&self) -> usize {
        if self.dt_s.is_nan()
            || self.dt_s <= 0.0
            || self.duration_s.is_nan()
            || self.duration_s < 0.0
        {
            return 0;
        }
        (self.duration_s / self.dt_s + 1e-9).floor() as usize + 1
    }
}

/// One simulated run: truth, measurement and both filter forms at every t_k.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimonRun {
    pub t_s: Vec<f64>,
    pub true_pos_ft: Vec<f64>,
    pub true_vel_ftps: Vec<f64>,
    /// y_k.
    pub meas_pos_ft: Vec<f64>,
    /// Filter form, a posteriori x̂_{k|k} (uses y_k).
    pub est_pos_ft: Vec<f64>,
    pub est_vel_ftps: Vec<f64>,
    /// √ of the a-posteriori P_{k|k} diagonal.
    pub est_pos_sigma_ft: Vec<f64>,
    pub est_vel_sigma_ftps: Vec<f64>,
    /// The notes' predictor form, x̂_{k|k−1} (uses y_0 … y_{k−1}).
    pub pred_pos_ft: Vec<f64>,
    pub pred_vel_ftps: Vec<f64>,
    pub pred_pos_sigma_ft: Vec<f64>,
    pub pred_vel_sigma_ftps: Vec<f64>,
    /// NIS νᵀ S⁻¹ ν of each update (χ²(1) when consistent).
    pub nis: Vec<f64>,
    /// Mean NIS of the filter form (≈ 1 when consistent).
    pub nis_mean: f64,
}

/// Simulate `params` with random stream `seed`.
pub fn simulate(params: &SimonParams, seed: u64) -> Result<SimonRun, LinearKfError> {
    let sys = params.system();
    let mut rng = StdRng::seed_from_u64(seed);
    let n = params.steps();
    let u = Vector1::new(params.accel_cmd_ftps2);
    let mut x = Vector2::zeros();
    let mut filt = FilterKf::new(sys, Vector2::zeros(), sys.sw);
    let mut pred = PredictorKf::new(sys, Vector2::zeros(), sys.sw);
    let mut run = SimonRun::default();
    for k in 0..n {
        let z: f64 = rng.sample(StandardNormal);
        let y = sys.c * x + Vector1::new(params.meas_noise_ft * z);
        // Predictor form: record x̂_{k|k−1}, then step with y_k.
        run.pred_pos_ft.push(pred.x[0]);
        run.pred_vel_ftps.push(pred.x[1]);
        run.pred_pos_sigma_ft.push(pred.p[(0, 0)].sqrt());
        run.pred_vel_sigma_ftps.push(pred.p[(1, 1)].sqrt());
        pred.step(&u, &y)?;
        // Filter form: update with y_k, record x̂_{k|k}, then predict.
        let res = filt.update(&y);
        if !res.fused() {
            return Err(LinearKfError::InnovationCovNotPd);
        }
        run.nis.push(res.nis);
        run.t_s.push(k as f64 * params.dt_s);
        run.true_pos_ft.push(x[0]);
        run.true_vel_ftps.push(x[1]);
        run.meas_pos_ft.push(y[0]);
        run.est_pos_ft.push(filt.x[0]);
        run.est_vel_ftps.push(filt.x[1]);
        run.est_pos_sigma_ft.push(filt.p[(0, 0)].sqrt());
        run.est_vel_sigma_ftps.push(filt.p[(1, 1)].sqrt());
        filt.predict(&u)?;
        // Truth: the acceleration noise enters through B like the command.
        let aw: f64 = rng.sample(StandardNormal);
        x = sys.propagate(&x, &u) + sys.b * (params.accel_noise_ftps2 * aw);
    }
    run.nis_mean = filt.nis.mean();
    Ok(run)
}

/// Root mean square of `a − b` over the samples from index `from` on (NaN when empty).
pub fn rms_diff(a: &[f64], b: &[f64], from: usize) -> f64 {
    let (sum, n) = a
        .iter()
        .zip(b)
        .skip(from)
        .fold((0.0, 0usize), |(s, n), (x, y)| (s + (x - y).powi(2), n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}
