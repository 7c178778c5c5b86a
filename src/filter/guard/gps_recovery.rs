//! GPS recovery: when GPS position has been rejected for a while and the evidence says the
//! filter, not the GPS, is wrong, the filter is reset onto GPS instead of refusing it forever.
//!
//! Evidence (horizontal, NED north/east, m):
//! - the GPS is self-consistent since an anchor fix: its position change matches the integral of
//!   its own velocity, d = |(p(t) − p(t₀)) − ∫ v dt| ≤ `limit_m` + `DRIFT_MPS`·(t − t₀) (the same
//!   test as the spoofing check in aiding/gps_consistency.rs, over a longer span);
//! - the filter's innovations over that span are persistently one-sided: at least
//!   `ONE_SIDED_FRACTION` of them point the same way as their mean (a filter that has drifted or
//!   aligned wrong sees one offset; a noisy GPS scatters around zero);
//! - the GPS's own residual d is small against that offset (d ≤ `RESIDUAL_FRACTION` · |mean|):
//!   a spoofer ramping the position makes both grow together;
//! - the span is long enough. The anchor is the last fused fix, so a filter that drifted while
//!   the GPS stayed continuous is reset after `FAST_MIN_S` of rejection. A GPS that jumps (a
//!   glitch step, a spoofer pulling faster than its velocity shows) breaks the consistency and
//!   moves the anchor to the fix after the jump; then `SLOW_MIN_S` of consistent, one-sided,
//!   rejected fixes are needed — longer than the glitches the filter must hold through (a step
//!   that returns within 20 s), so such a glitch is never adopted, and a spoofer ramping faster
//!   than `DRIFT_MPS` keeps breaking the consistency and is never adopted either.

use nalgebra::Vector2;

/// Rejection needed when the GPS has been continuous since the last fused fix, s.
pub const FAST_MIN_S: f64 = 5.0;
/// Consistent rejection needed after a GPS jump, s: beyond the 20 s glitches of the shared
/// logs and the simulator's glitch tests, with margin.
pub const SLOW_MIN_S: f64 = 25.0;
/// Allowed growth of the consistency residual, m/s: the integral of a 0.15 m/s white Doppler
/// noise at 5 Hz grows as 0.07 m/√s, the wandering GPS error (0.7 m, 300 s) by ~0.005 m/s.
pub const DRIFT_MPS: f64 = 0.05;
/// Fraction of innovations on the side of their mean.
pub const ONE_SIDED_FRACTION: f64 = 0.9;
/// Largest consistency residual, as a fraction of the mean innovation, that still counts as
/// "the filter is off, the GPS is not moving on its own".
pub const RESIDUAL_FRACTION: f64 = 0.25;
/// Fixes needed in the span before deciding.
const MIN_FIXES: usize = 10;
/// A gap between fixes longer than this (µs) breaks the velocity integral.
const MAX_GAP_US: u64 = 2_000_000;
/// Innovations kept (at 5 Hz, 2 minutes).
const MAX_KEPT: usize = 600;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Fix {
    t_us: u64,
    pos: Vector2<f64>,
    vel: Vector2<f64>,
}

/// Why the filter is to be reset onto GPS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Rejected for this long, s.
    pub rejected_s: f64,
    /// Consistent over this span, s, with this residual, m.
    pub span_s: f64,
    pub residual_m: f64,
    /// Mean horizontal innovation, m.
    pub mean_innovation_m: f64,
    /// The GPS has been continuous since the last fused fix.
    pub continuous: bool,
}

#[derive(Debug, Clone, Default)]
pub struct GpsRecovery {
    anchor: Option<Fix>,
    last: Option<Fix>,
    integral: Vector2<f64>,
    /// The anchor is the last fused fix (no GPS jump since).
    continuous: bool,
    rejected_since_us: Option<u64>,
    innovations: Vec<Vector2<f64>>,
}

impl GpsRecovery {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget everything (after a reset, a reboot, a re-alignment).
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    fn anchor_at(&mut self, f: Fix, continuous: bool) {
        self.anchor = Some(f);
        self.last = Some(f);
        self.integral = Vector2::zeros();
        self.continuous = continuous;
        self.innovations.clear();
    }

    /// A fused fix (time µs, NE position m, NE velocity m/s): the new anchor.
    pub fn on_fused(&mut self, t_us: u64, pos: Vector2<f64>, vel: Vector2<f64>) {
        self.anchor_at(Fix { t_us, pos, vel }, true);
        self.rejected_since_us = None;
    }

    /// A rejected fix with its innovation (NE, m); `limit_m` is the consistency limit
    /// (`gps_consistency_max_m`). Returns a verdict when the filter should be reset onto GPS.
    pub fn on_rejected(
        &mut self,
        t_us: u64,
        pos: Vector2<f64>,
        vel: Vector2<f64>,
        innovation: Vector2<f64>,
        limit_m: f64,
    ) -> Option<Verdict> {
        if !(pos
            .iter()
            .chain(vel.iter())
            .chain(innovation.iter())
            .all(|v| v.is_finite()))
        {
            return None;
        }
        let f = Fix { t_us, pos, vel };
        let since = *self.rejected_since_us.get_or_insert(t_us);
        let (Some(anchor), Some(last)) = (self.anchor, self.last) else {
            // The first fix seen (after alignment or a reset set the position from GPS).
            self.anchor_at(f, true);
            return None;
        };
        if t_us <= last.t_us || t_us - last.t_us > MAX_GAP_US {
            self.anchor_at(f, false);
            return None;
        }
        self.integral += (last.vel + vel) * (0.5 * (t_us - last.t_us) as f64 * 1e-6);
        self.last = Some(f);
        let span_s = (t_us - anchor.t_us) as f64 * 1e-6;
        let residual = ((pos - anchor.pos) - self.integral).norm();
        if residual > limit_m + DRIFT_MPS * span_s {
            // The GPS jumped: evidence starts again from here.
            self.anchor_at(f, false);
            return None;
        }
        if self.innovations.len() < MAX_KEPT {
            self.innovations.push(innovation);
        }
        let rejected_s = t_us.saturating_sub(since) as f64 * 1e-6;
        let need_s = if self.continuous {
            FAST_MIN_S
        } else {
            SLOW_MIN_S
        };
        if rejected_s < FAST_MIN_S || span_s < need_s || self.innovations.len() < MIN_FIXES {
            return None;
        }
        let n = self.innovations.len() as f64;
        let mean: Vector2<f64> = self.innovations.iter().sum::<Vector2<f64>>() / n;
        let same_side = self
            .innovations
            .iter()
            .filter(|v| v.dot(&mean) > 0.0)
            .count() as f64;
        // The filter's offset must dwarf what the GPS itself moved against its velocity: a spoofer
        // dragging the position makes the two grow together.
        let offset_explained = residual <= RESIDUAL_FRACTION * mean.norm();
        (same_side >= ONE_SIDED_FRACTION * n && offset_explained).then_some(Verdict {
            rejected_s,
            span_s,
            residual_m: residual,
            mean_innovation_m: mean.norm(),
            continuous: self.continuous,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: Vector2<f64> = Vector2::new(7.0, -2.0);

    /// Fixes at 5 Hz from `k0` to `k1` (0.2 s steps) of a vehicle at constant velocity V with a
    /// GPS offset `gps(t)` and a filter offset `filt(t)`; the first verdict's time.
    fn run(
        rec: &mut GpsRecovery,
        k0: u64,
        k1: u64,
        gps: impl Fn(f64) -> Vector2<f64>,
        filt: impl Fn(f64) -> Vector2<f64>,
    ) -> Option<f64> {
        for k in k0..k1 {
            let t = k as f64 * 0.2;
            let truth = V * t;
            let z = truth + gps(t);
            let innov = z - (truth + filt(t));
            if innov.norm() < 3.0 {
                rec.on_fused(k * 200_000, z, V);
            } else if rec.on_rejected(k * 200_000, z, V, innov, 3.0).is_some() {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn a_drifted_filter_is_reset_after_the_fast_span() {
        let mut rec = GpsRecovery::new();
        let t = run(&mut rec, 0, 50, |_| Vector2::zeros(), |_| Vector2::zeros());
        assert_eq!(t, None);
        // From 10 s the filter is 40 m off (a bad dead reckoning): reset after ~5 s.
        let t = run(
            &mut rec,
            50,
            200,
            |_| Vector2::zeros(),
            |_| Vector2::new(40.0, 0.0),
        );
        let t = t.expect("reset");
        assert!((t - 10.0 - FAST_MIN_S).abs() < 0.5, "{t}");
    }

    #[test]
    fn a_glitch_that_returns_within_20_s_is_held_through() {
        let mut rec = GpsRecovery::new();
        run(&mut rec, 0, 50, |_| Vector2::zeros(), |_| Vector2::zeros());
        let glitch = |t: f64| {
            if (10.0..30.0).contains(&t) {
                Vector2::new(15.0, 30.0)
            } else {
                Vector2::zeros()
            }
        };
        assert_eq!(run(&mut rec, 50, 300, glitch, |_| Vector2::zeros()), None);
    }

    #[test]
    fn a_filter_started_on_a_glitch_is_reset_after_the_slow_span() {
        // Aligned onto a glitched fix (filter 30 m off truth); the GPS returns to truth at 5 s.
        let mut rec = GpsRecovery::new();
        let t = run(
            &mut rec,
            25,
            400,
            |_| Vector2::zeros(),
            |_| Vector2::new(0.0, 30.0),
        );
        let t = t.expect("reset");
        assert!(
            t > 5.0 + FAST_MIN_S - 0.5 && t < 5.0 + SLOW_MIN_S + 1.0,
            "{t}"
        );
    }

    #[test]
    fn a_spoof_ramp_is_never_adopted() {
        let mut rec = GpsRecovery::new();
        run(&mut rec, 0, 50, |_| Vector2::zeros(), |_| Vector2::zeros());
        let ramp = |t: f64| Vector2::new(0.5 * (t - 10.0).max(0.0), 0.0);
        assert_eq!(run(&mut rec, 50, 1000, ramp, |_| Vector2::zeros()), None);
    }
}
