//! A spoofing check independent of the inertial solution: over a sliding window, the change of
//! the GPS position must equal the integral of the GPS velocity (the receiver measures velocity
//! from Doppler, position from pseudoranges; a spoofer or a faulty receiver that drags the
//! position slowly rarely keeps both consistent). Horizontal, NED north/east, metres.
//!   d = (p(t) − p(t − W)) − ∫ v dt   (trapezoid over the fixes in the window)

use super::fusion::horizontal_velocity;
use crate::filter::config::FilterConfig;
use crate::sample::Gps;
use nalgebra::{Vector2, Vector3};
use std::collections::VecDeque;

/// The spoofing check as the GPS source runs it: the window below, tripped above
/// `gps_consistency_max_m` and released below a third of it.
#[derive(Debug, Clone)]
pub(crate) struct SpoofCheck {
    window: GpsConsistency,
    /// Tripped: GPS position is refused.
    tripped: bool,
}

impl SpoofCheck {
    pub(crate) fn new(window_s: f64) -> Self {
        Self {
            window: GpsConsistency::new(window_s),
            tripped: false,
        }
    }

    /// Forget the window and the refusal (after a reset or a re-alignment).
    pub(crate) fn clear(&mut self) {
        self.window.clear();
        self.tripped = false;
    }

    /// The position–velocity discrepancy (m) of fix `g` at NED position `z` when it exceeds
    /// the configured limit.
    pub(crate) fn check(
        &mut self,
        cfg: &FilterConfig,
        t_us: u64,
        z: &Vector3<f64>,
        g: &Gps,
    ) -> Option<f64> {
        let v = horizontal_velocity(g)?;
        if cfg.gps_consistency_max_m <= 0.0 || !v.iter().all(|x| x.is_finite()) {
            return None;
        }
        let d = self.window.push(t_us, Vector2::new(z.x, z.y), v)?;
        // Hysteresis: once tripped, the refusal holds until the discrepancy falls to a third of
        // the limit, so a ramp that keeps going just under the limit stays refused.
        let limit = if self.tripped {
            cfg.gps_consistency_max_m / 3.0
        } else {
            cfg.gps_consistency_max_m
        };
        self.tripped = d > limit;
        self.tripped.then_some(d)
    }
}

#[derive(Debug, Clone)]
pub struct GpsConsistency {
    window_us: u64,
    fixes: VecDeque<(u64, Vector2<f64>, Vector2<f64>)>,
}

impl GpsConsistency {
    pub fn new(window_s: f64) -> Self {
        Self {
            window_us: (window_s.max(0.5) * 1e6) as u64,
            fixes: VecDeque::with_capacity(64),
        }
    }

    pub fn clear(&mut self) {
        self.fixes.clear();
    }

    /// Add a fix (time µs, position NE m, velocity NE m/s); returns |d| (m) once the window
    /// spans at least 80 % of its length.
    pub fn push(&mut self, t_us: u64, pos: Vector2<f64>, vel: Vector2<f64>) -> Option<f64> {
        self.push_residual(t_us, pos, vel).map(|(d, _)| d.norm())
    }

    /// As [`Self::push`], with the residual d and the integrated velocity ∫ v dt over the
    /// window (NE, m).
    pub fn push_residual(
        &mut self,
        t_us: u64,
        pos: Vector2<f64>,
        vel: Vector2<f64>,
    ) -> Option<(Vector2<f64>, Vector2<f64>)> {
        if let Some(&(t_last, _, _)) = self.fixes.back() {
            // A gap in the fixes restarts the window.
            if t_us <= t_last || t_us - t_last > self.window_us / 2 {
                self.fixes.clear();
            }
        }
        self.fixes.push_back((t_us, pos, vel));
        while let Some(&(t0, _, _)) = self.fixes.front() {
            if t_us - t0 > self.window_us {
                self.fixes.pop_front();
            } else {
                break;
            }
        }
        let (t0, p0, _) = *self.fixes.front()?;
        if ((t_us - t0) as f64) < 0.8 * self.window_us as f64 {
            return None;
        }
        let mut integral = Vector2::zeros();
        // Each consecutive pair (a, b) in one walk (cheaper than zipping two deque iterators).
        let mut fixes = self.fixes.iter();
        if let Some(mut a) = fixes.next() {
            for b in fixes {
                integral += (a.2 + b.2) * (0.5 * (b.0 - a.0) as f64 * 1e-6);
                a = b;
            }
        }
        Some(((pos - p0) - integral, integral))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn consistent_motion_passes_and_a_position_ramp_does_not() {
        let mut c = GpsConsistency::new(5.0);
        let v = Vector2::new(7.0, -2.0);
        let mut last = None;
        for k in 0..50u64 {
            let t = k as f64 * 0.2;
            last = c.push(k * 200_000, v * t, v);
        }
        assert!(last.expect("window full") < 1e-9);
        // Position drifts 0.5 m/s north that the velocity does not show.
        let mut d = 0.0;
        for k in 50..100u64 {
            let t = k as f64 * 0.2;
            let ramp = Vector2::new(0.5 * (t - 10.0), 0.0);
            d = c.push(k * 200_000, v * t + ramp, v).expect("window full");
        }
        assert!((d - 2.5).abs() < 0.2, "{d}");
    }
}
