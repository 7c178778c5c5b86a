//! A short history of the navigation state, so that a delayed measurement (a GPS fix is
//! ~0.1–0.2 s old when it arrives) is compared with the state at its own time of validity.
//! Corrections are applied to the whole history, so later delayed measurements see them.

use super::nominal::correct_nav;
use super::state::ErrVec;
use crate::ins::mechanization::NavState;
use std::collections::VecDeque;

#[derive(Debug, Clone)]
pub struct History {
    entries: VecDeque<(u64, NavState)>,
    span_us: u64,
}

impl History {
    pub fn new(span_s: f64) -> Self {
        let span_us = (span_s.max(0.05) * 1e6) as u64;
        Self {
            entries: VecDeque::with_capacity(512),
            span_us,
        }
    }

    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Append the state at `t_us` (non-decreasing) and drop entries older than the span.
    pub fn push(&mut self, t_us: u64, nav: NavState) {
        self.entries.push_back((t_us, nav));
        while let Some(&(t0, _)) = self.entries.front() {
            if t_us.saturating_sub(t0) > self.span_us && self.entries.len() > 2 {
                self.entries.pop_front();
            } else {
                break;
            }
        }
    }

    /// The state at `t_us`, linearly interpolated between the two stored states around it
    /// (attitude by slerp). `None` if `t_us` is older than the history; the newest state if
    /// `t_us` is at or after it.
    pub fn at(&self, t_us: u64) -> Option<NavState> {
        let (t_last, last) = *self.entries.back()?;
        if t_us >= t_last {
            return Some(last);
        }
        let (t_first, _) = *self.entries.front()?;
        if t_us < t_first {
            return None;
        }
        // Binary search for the first entry with time > t_us.
        let idx = self.entries.partition_point(|(t, _)| *t <= t_us);
        let (ta, a) = self.entries[idx - 1];
        let (tb, b) = self.entries[idx];
        let w = if tb > ta {
            (t_us - ta) as f64 / (tb - ta) as f64
        } else {
            0.0
        };
        Some(NavState {
            lat_rad: a.lat_rad + w * (b.lat_rad - a.lat_rad),
            lon_rad: a.lon_rad + w * (b.lon_rad - a.lon_rad),
            h_m: a.h_m + w * (b.h_m - a.h_m),
            v_ned: a.v_ned + (b.v_ned - a.v_ned) * w,
            q_nb: a.q_nb.slerp(&b.q_nb, w),
        })
    }

    /// Apply the same error correction to every stored state.
    pub fn correct(&mut self, dx: &ErrVec) {
        for (_, nav) in self.entries.iter_mut() {
            correct_nav(nav, dx);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn nav(h: f64) -> NavState {
        NavState {
            lat_rad: 0.1,
            lon_rad: 0.2,
            h_m: h,
            v_ned: Vector3::new(h, 0.0, 0.0),
            q_nb: UnitQuaternion::identity(),
        }
    }

    #[test]
    fn interpolates_and_bounds() {
        let mut h = History::new(1.0);
        for k in 0..500u64 {
            h.push(k * 5_000, nav(k as f64));
        }
        // 1 s span at 5 ms: the oldest kept is ~200 samples back.
        assert!(h.at(0).is_none());
        let s = h.at(2_492_500).expect("inside");
        assert!((s.h_m - 498.5).abs() < 1e-9);
        assert_eq!(h.at(9_999_999).map(|s| s.h_m), Some(499.0));
    }
}
