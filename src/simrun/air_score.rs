//! Wind and GPS-loss figures of a simulated flight, scored against the simulator's exact truth
//! (scoring only: truth never reaches the filter).
//!
//! - Wind: RMS of the horizontal wind error |w_true − ŵ| (NED north/east, m/s) over the
//!   estimates from `WIND_SETTLE_S` on, and the share of them with the error inside the
//!   filter's 3σ (per component).
//! - Each `--gps-loss` window: the largest horizontal position error (m) inside it and the
//!   filter's 3·√(σ_N² + σ_E²) at that moment.

use super::exact::ExactTruth;
use crate::estimate::Estimate;
use mavins_sitl::SimConfig;

/// Wind estimates before this time (s) are not scored: the first minute is for learning it.
pub const WIND_SETTLE_S: f64 = 60.0;

/// The worst moment of one GPS outage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossWorst {
    pub start_s: f64,
    pub end_s: f64,
    /// Largest horizontal error in the window, m, and 3σ of the filter then, m.
    pub max_err_m: f64,
    pub three_sd_m: f64,
}

/// The figures of one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct AirScore {
    /// Wind RMS error, m/s, and the share inside 3σ (None: no wind estimates scored).
    pub wind_rms_mps: Option<f64>,
    pub wind_inside_3sd: Option<f64>,
    pub losses: Vec<LossWorst>,
}

/// Collects the figures estimate by estimate.
pub struct AirScorer<'a> {
    truth: &'a ExactTruth,
    losses: Vec<LossWorst>,
    wind_sq: f64,
    wind_n: usize,
    wind_in: usize,
}

impl<'a> AirScorer<'a> {
    pub fn new(truth: &'a ExactTruth, sim: &SimConfig) -> Self {
        let losses = sim
            .faults
            .gps_loss
            .iter()
            .map(|w| LossWorst {
                start_s: w.start_s,
                end_s: w.end_s,
                max_err_m: 0.0,
                three_sd_m: 0.0,
            })
            .collect();
        Self {
            truth,
            losses,
            wind_sq: 0.0,
            wind_n: 0,
            wind_in: 0,
        }
    }

    pub fn push(&mut self, est: &Estimate) {
        let t_s = est.t_us as f64 * 1e-6;
        if let Some(l) = self
            .losses
            .iter_mut()
            .find(|l| t_s >= l.start_s && t_s < l.end_s)
        {
            let e = self.truth.errors(est);
            if e.horizontal_m() > l.max_err_m {
                l.max_err_m = e.horizontal_m();
                l.three_sd_m = e.horizontal_3sd_m();
            }
        }
        if let (Some(w), true) = (est.wind, t_s >= WIND_SETTLE_S) {
            let truth = self.truth.at_us(est.t_us).wind_ned_mps;
            let d = truth.xy() - w.ne_mps;
            self.wind_sq += d.norm_squared();
            self.wind_n += 1;
            let inside = (0..2).all(|i| d[i].abs() <= 3.0 * w.var_ne[i].max(0.0).sqrt());
            self.wind_in += usize::from(inside);
        }
    }

    pub fn finish(self) -> AirScore {
        let n = self.wind_n as f64;
        AirScore {
            wind_rms_mps: (self.wind_n > 0).then(|| (self.wind_sq / n).sqrt()),
            wind_inside_3sd: (self.wind_n > 0).then(|| self.wind_in as f64 / n),
            losses: self.losses,
        }
    }
}

impl AirScore {
    /// The lines `mavins sim` prints under its summary.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let (Some(rms), Some(inside)) = (self.wind_rms_mps, self.wind_inside_3sd) {
            out.push(format!(
                "wind: RMS error {rms:.2} m/s after the first {WIND_SETTLE_S:.0} s, {:.1} % inside 3σ",
                100.0 * inside
            ));
        }
        for l in &self.losses {
            out.push(format!(
                "GPS loss {:.0}–{:.0} s: largest horizontal error {:.2} m (3σ then {:.2} m, {})",
                l.start_s,
                l.end_s,
                l.max_err_m,
                l.three_sd_m,
                if l.max_err_m <= l.three_sd_m {
                    "inside"
                } else {
                    "outside"
                }
            ));
        }
        out
    }
}
