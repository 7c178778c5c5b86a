//! A spoofing check independent of the inertial solution: over a sliding window, the change of
//! the GPS position must equal the integral of the GPS velocity (the receiver measures velocity
//! from Doppler, position from pseudoranges; a spoofer or a faulty receiver that drags the
//! position slowly rarely keeps both consistent). Horizontal, NED north/east, metres.
//!   d = (p(t) − p(t − W)) − ∫ v dt   (trapezoid over the fixes in the window)

use nalgebra::Vector2;
use std::collections::VecDeque;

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
        for (a, b) in self.fixes.iter().zip(self.fixes.iter().skip(1)) {
            integral += (a.2 + b.2) * (0.5 * (b.0 - a.0) as f64 * 1e-6);
        }
        Some(((pos - p0) - integral).norm())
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
