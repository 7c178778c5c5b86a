//! The GPS latency in use and its online estimate (the age of a fix at its `time_usec`).
//!
//! Receivers and autopilots differ: ArduPilot's noise-free SITL reports the position ~80 ms
//! old, its noisy SITL 180 ms, a real u-blox 100–250 ms. Fusing a fix at the wrong time of
//! validity makes every GPS velocity innovation carry a · Δt during accelerations and drags
//! tilt and velocity. So the change of the fixes' horizontal velocity over about a second,
//! Δz = z_k − z_j (t_k − t_j ≈ 1 s), is compared with the change of the estimated velocity
//! over the same interval shifted by each candidate delay d, Δv̂(d) = v̂(t_k − d) − v̂(t_j − d)
//! (NED north/east, m/s); a wrong d leaves (d − d_true)(a_k − a_j) in the residual. Differences, because the state history is corrected as a whole
//! (history.rs): its velocity *changes* are the inertial solution's alone, while its absolute
//! velocity has been pulled towards the fixes at the delay assumed so far, which would bias
//! the fit towards that assumption. The exponentially weighted sum of squared residuals is
//! kept per candidate; its minimum is the latency used once the fixes fit it decisively
//! better than the latency in use: a
//! likelihood-ratio test, (w/2) ln(SSE(current)/SSE(best)) > `EVIDENCE` for w informative
//! pairs of Gaussian residuals (so a well-configured delay is not traded for a noisy fit),
//! and by at least `MIN_CHANGE_MS`.
//! Only fix pairs during which the velocity changed count: at constant velocity every delay
//! fits equally. (The same "best-fit lag" the recorded logs' README measures
//! against truth, here against the inertial solution.)

use super::fusion::horizontal_velocity;
use crate::filter::core::FilterCore;
use crate::filter::events::Severity;
use crate::filter::timing::Delays;
use crate::sample::Gps;
use nalgebra::{Vector2, Vector3};

/// Candidate delays, ms: 0 to 400 in 10 ms steps.
const STEP_MS: f64 = 10.0;
const CANDIDATES: usize = 41;
/// Forgetting factor per informative fix (memory of ~100 fixes, 20 s at 5 Hz).
const FORGET: f64 = 0.99;
/// Informative fixes needed (in the weighted count) before the estimate is used.
const MIN_WEIGHT: f64 = 25.0;
/// A fix pair is informative when the candidates' Δv̂ differ by more than this, m/s (from
/// 0 to 400 ms: an acceleration change of about 0.4 m/s² over the pair).
const MIN_SPREAD_MPS: f64 = 0.15;

/// Log-likelihood ratio (nats) by which the best delay must beat the one in use.
const EVIDENCE: f64 = 3.0;
/// Smaller changes are not made, ms: the fit's own resolution (an IMU timestamp offset of a
/// few ms moves it) and 10 ms of delay cost only centimetres at multicopter speeds.
const MIN_CHANGE_MS: f64 = 20.0;

/// The earlier fix of a pair is the newest one at least this much older, µs, and no more
/// than `MAX_PAIR_US` older (with the 400 ms candidates, the history must reach 1.6 s back).
const MIN_PAIR_US: u64 = 800_000;
const MAX_PAIR_US: u64 = 1_200_000;

#[derive(Debug, Clone)]
pub(crate) struct GpsLatency {
    sse: [f64; CANDIDATES],
    weight: f64,
    /// Recent fixes: time (µs) and horizontal velocity, newest last.
    recent: std::collections::VecDeque<(u64, Vector2<f64>)>,
}

impl GpsLatency {
    pub(crate) fn new() -> Self {
        Self {
            sse: [0.0; CANDIDATES],
            weight: 0.0,
            recent: std::collections::VecDeque::new(),
        }
    }

    /// Candidate `i`'s delay, ms.
    pub(crate) fn candidate_ms(i: usize) -> f64 {
        i as f64 * STEP_MS
    }

    /// One fix at `t_us` with horizontal velocity `z` (NED north/east, m/s); `v_back(t, out)`
    /// fills `out[i]` with the estimated velocity (NED, m/s) at `t − i · STEP_MS`, `false` where
    /// the history does not reach. Returns whether the fix was informative.
    pub(crate) fn observe(
        &mut self,
        t_us: u64,
        z: &Vector2<f64>,
        v_back: impl Fn(u64, &mut [Vector3<f64>]) -> bool,
    ) -> bool {
        if !z.iter().all(|x| x.is_finite()) {
            return false;
        }
        if self.recent.back().is_some_and(|&(t, _)| t >= t_us) {
            self.recent.clear(); // time went backwards: start again
        }
        while self
            .recent
            .front()
            .is_some_and(|&(t, _)| t_us - t > MAX_PAIR_US)
        {
            self.recent.pop_front();
        }
        let pair = self
            .recent
            .iter()
            .rev()
            .find(|&&(t, _)| t_us - t >= MIN_PAIR_US)
            .copied();
        self.recent.push_back((t_us, *z));
        let Some((t_prev, z_prev)) = pair else {
            return false;
        };
        let (mut a, mut b) = (
            [Vector3::zeros(); CANDIDATES],
            [Vector3::zeros(); CANDIDATES],
        );
        if !(v_back(t_us, &mut a) && v_back(t_prev, &mut b)) {
            return false;
        }
        let dv: [Vector2<f64>; CANDIDATES] =
            std::array::from_fn(|i| (a[i] - b[i]).fixed_rows::<2>(0).into_owned());
        let spread = dv.iter().map(|d| (d - dv[0]).norm()).fold(0.0, f64::max);
        if spread <= MIN_SPREAD_MPS {
            return false;
        }
        let dz = z - z_prev;
        for (s, d) in self.sse.iter_mut().zip(&dv) {
            *s = FORGET * *s + (dz - d).norm_squared();
        }
        self.weight = FORGET * self.weight + 1.0;
        true
    }

    /// The delay to use, ms: the best-fitting one when the fixes favour it over `current_ms`
    /// decisively, otherwise `current_ms`; `None` before enough informative fixes.
    pub(crate) fn estimate_ms(&self, current_ms: f64) -> Option<f64> {
        if self.weight < MIN_WEIGHT {
            return None;
        }
        let (i, &best) = self
            .sse
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        // SSE at the current delay, linear between grid points.
        let x = (current_ms / STEP_MS).clamp(0.0, (CANDIDATES - 1) as f64);
        let j = (x.floor() as usize).min(CANDIDATES - 2);
        let f = x - j as f64;
        let at_current = self.sse[j] * (1.0 - f) + self.sse[j + 1] * f;
        let decisive = best > 0.0 && 0.5 * self.weight * (at_current / best).ln() > EVIDENCE;
        let best_ms = Self::candidate_ms(i);
        if !decisive || (best_ms - current_ms).abs() < MIN_CHANGE_MS {
            return Some(current_ms);
        }
        Some(best_ms)
    }
}

/// The GPS latency in use, ms (`[delays] gps_ms`, then the online estimate when enabled), and
/// the estimator behind it.
#[derive(Debug, Clone)]
pub(crate) struct GpsDelay {
    ms: f64,
    est: GpsLatency,
}

impl GpsDelay {
    pub(crate) fn new(start_ms: f64) -> Self {
        Self {
            ms: start_ms,
            est: GpsLatency::new(),
        }
    }

    /// A fix stamped `t_us` is valid the latency earlier, µs.
    pub(crate) fn time_of_validity(&self, t_us: u64) -> u64 {
        t_us.saturating_sub(Delays::us(self.ms))
    }

    /// Feed one fix to the latency estimate (against the core's state history) and adopt the
    /// estimate once it exists.
    pub(crate) fn learn(&mut self, core: &mut FilterCore, t_us: u64, g: &Gps) {
        let Some(z) = horizontal_velocity(g) else {
            return;
        };
        let history = core.history();
        let step_us = (STEP_MS * 1e3) as u64;
        let v_back = |t: u64, out: &mut [Vector3<f64>]| history.velocities_back(t, step_us, out);
        if !self.est.observe(t_us, &z, v_back) {
            return;
        }
        let Some(ms) = self.est.estimate_ms(self.ms) else {
            return;
        };
        if ms != self.ms {
            core.event(
                t_us,
                Severity::Info,
                format!(
                    "GPS latency re-estimated from the fixes: {ms:.0} ms (was {:.0} ms)",
                    self.ms
                ),
            );
            self.ms = ms;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vehicle whose north velocity is a sine; the "GPS" reports it `true_ms` late.
    fn fit(true_ms: f64, start_ms: f64, noise: f64) -> Option<f64> {
        let mut est = GpsLatency::new();
        let v = |t: f64| Vector2::new(3.0 * (1.0 * t).sin(), 2.0 * (0.7 * t).cos());
        let mut seed = 1u64;
        let mut rnd = || {
            // xorshift, mapped to roughly ±1.
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % 2001) as f64 / 1000.0 - 1.0
        };
        // The estimated velocity is truth plus a constant offset (the history's absolute
        // velocity may be off; its changes are not).
        let v_back = |t_us: u64, out: &mut [Vector3<f64>]| {
            for (i, o) in out.iter_mut().enumerate() {
                let t = (t_us as f64 - GpsLatency::candidate_ms(i) * 1e3) * 1e-6;
                let vi = v(t) + Vector2::new(0.3, -0.2);
                *o = Vector3::new(vi.x, vi.y, 0.0);
            }
            true
        };
        for k in 10..300u64 {
            let t_us = k * 200_000;
            let z = v(t_us as f64 * 1e-6 - true_ms * 1e-3) + Vector2::new(rnd(), rnd()) * noise;
            est.observe(t_us, &z, v_back);
        }
        est.estimate_ms(start_ms)
    }

    #[test]
    fn recovers_the_delay_from_a_wrong_start() {
        for true_ms in [0.0, 80.0, 110.0, 180.0, 250.0] {
            let got = fit(true_ms, 40.0, 0.1).expect("enough informative fixes");
            assert!(
                (got - true_ms).abs() <= 10.0,
                "true {true_ms} ms, got {got}"
            );
        }
    }

    #[test]
    fn keeps_a_right_delay_despite_noise() {
        for start in [70.0, 80.0, 90.0] {
            let got = fit(80.0, start, 0.4).expect("enough informative fixes");
            assert_eq!(got, start, "true 80 ms, configured {start} ms");
        }
    }

    #[test]
    fn constant_velocity_gives_no_estimate() {
        let mut est = GpsLatency::new();
        for k in 1..200u64 {
            let informative = est.observe(k * 200_000, &Vector2::new(2.0, 0.0), |_, out| {
                out.fill(Vector3::new(2.0, 0.0, 0.0));
                true
            });
            assert!(!informative);
        }
        assert_eq!(est.estimate_ms(80.0), None);
    }
}
