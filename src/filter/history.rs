//! A short history of the navigation state, so that a delayed measurement (a GPS fix is
//! ~0.1–0.2 s old when it arrives) is compared with the state at its own time of validity.
//! Corrections apply to the whole history, so later delayed measurements see them: rather
//! than rewriting every stored state (O(n) per update), the history keeps the running sum of
//! all corrections and each entry remembers the sum at its time; a query adds the difference.
//! Position and velocity corrections add; attitude corrections compose on the left
//! (q ← exp(δθ) ⊗ q), so an entry's attitude is q_total ⊗ q_entry_total⁻¹ ⊗ q_entry.

use super::state::{ErrVec, ATT, POS, VEL};
use crate::ins::earth;
use crate::ins::mechanization::NavState;
use crate::ins::rotation::quat_from_rotvec;
use nalgebra::{UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// The running sum of corrections: latitude/longitude (rad), height (m), velocity (NED, m/s),
/// attitude (body → NED left factor).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Correction {
    lat: f64,
    lon: f64,
    h: f64,
    v: Vector3<f64>,
    q: UnitQuaternion<f64>,
}

impl Correction {
    fn identity() -> Self {
        Self {
            lat: 0.0,
            lon: 0.0,
            h: 0.0,
            v: Vector3::zeros(),
            q: UnitQuaternion::identity(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct History {
    entries: VecDeque<(u64, NavState, Correction)>,
    total: Correction,
    span_us: u64,
}

impl History {
    pub fn new(span_s: f64) -> Self {
        let span_us = (span_s.max(0.05) * 1e6) as u64;
        Self {
            entries: VecDeque::with_capacity(512),
            total: Correction::identity(),
            span_us,
        }
    }

    pub fn clear(&mut self) {
        self.entries.clear();
        self.total = Correction::identity();
    }

    /// An entry with every correction made since it was stored.
    fn corrected(&self, nav: &NavState, at: &Correction) -> NavState {
        let t = &self.total;
        NavState {
            lat_rad: nav.lat_rad + (t.lat - at.lat),
            lon_rad: nav.lon_rad + (t.lon - at.lon),
            h_m: nav.h_m + (t.h - at.h),
            v_ned: nav.v_ned + (t.v - at.v),
            q_nb: t.q * at.q.inverse() * nav.q_nb,
        }
    }

    /// Append the state at `t_us` (non-decreasing) and drop entries older than the span.
    pub fn push(&mut self, t_us: u64, nav: NavState) {
        self.entries.push_back((t_us, nav, self.total));
        while let Some(&(t0, _, _)) = self.entries.front() {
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
        let (idx, w) = self.locate(t_us)?;
        let (_, b, cb) = self.entries[idx];
        let Some(w) = w else {
            return Some(self.corrected(&b, &cb));
        };
        let (_, a, ca) = self.entries[idx - 1];
        let (a, b) = (self.corrected(&a, &ca), self.corrected(&b, &cb));
        Some(NavState {
            lat_rad: a.lat_rad + w * (b.lat_rad - a.lat_rad),
            lon_rad: a.lon_rad + w * (b.lon_rad - a.lon_rad),
            h_m: a.h_m + w * (b.h_m - a.h_m),
            v_ned: a.v_ned + (b.v_ned - a.v_ned) * w,
            q_nb: a.q_nb.slerp(&b.q_nb, w),
        })
    }

    /// The height (m) of [`History::at`]`(t_us)`, the same number, without interpolating the
    /// rest of the state (the baro needs only the height).
    pub fn height_at(&self, t_us: u64) -> Option<f64> {
        let (idx, w) = self.locate(t_us)?;
        let h = |k: usize| {
            let (_, nav, c) = &self.entries[k];
            nav.h_m + (self.total.h - c.h)
        };
        let Some(w) = w else {
            return Some(h(idx));
        };
        let (ha, hb) = (h(idx - 1), h(idx));
        Some(ha + w * (hb - ha))
    }

    /// Where `t_us` falls in the history: `None` before its oldest entry; `(k, None)` at or
    /// after the newest entry k; `(k, Some(w))` between the entries k − 1 and k, at weight w
    /// from k − 1 (linear in time).
    fn locate(&self, t_us: u64) -> Option<(usize, Option<f64>)> {
        let (t_last, _, _) = *self.entries.back()?;
        if t_us >= t_last {
            return Some((self.entries.len() - 1, None));
        }
        let (t_first, _, _) = *self.entries.front()?;
        if t_us < t_first {
            return None;
        }
        // Binary search for the first entry with time > t_us.
        let idx = self.entries.partition_point(|(t, _, _)| *t <= t_us);
        let (ta, tb) = (self.entries[idx - 1].0, self.entries[idx].0);
        Some((idx, Some(segment_weight(ta, t_us, tb))))
    }

    /// The NED velocities (m/s) at `t_newest_us − i·step_us` for every `i` of `out`, interpolated
    /// as in [`History::at`] but without the attitude, in one backward walk (the GPS latency fit
    /// asks for dozens of velocities per fix). `false` if the history does not reach back.
    pub fn velocities_back(
        &self,
        t_newest_us: u64,
        step_us: u64,
        out: &mut [Vector3<f64>],
    ) -> bool {
        let Some(&(t_first, _, _)) = self.entries.front() else {
            return false;
        };
        let total_v = self.total.v;
        let corrected = |(_, nav, c): &(u64, NavState, Correction)| nav.v_ned + (total_v - c.v);
        // One merge of the decreasing times with the entries walked newest first: `older` is the
        // newest entry at or before t, `newer` the one after it (`None`: t is at or after the
        // newest entry). Iterating the deque backwards is cheaper than indexing it.
        let idx = self.entries.partition_point(|(t, _, _)| *t <= t_newest_us);
        let mut newer = self.entries.get(idx);
        let mut back = self.entries.range(..idx).rev();
        let mut older = back.next();
        for (i, o) in out.iter_mut().enumerate() {
            let Some(t) = t_newest_us.checked_sub(i as u64 * step_us) else {
                return false;
            };
            if t < t_first {
                return false;
            }
            let a = loop {
                match older {
                    Some(a) if a.0 > t => {
                        newer = Some(a);
                        older = back.next();
                    }
                    Some(a) => break a,
                    // Not reached: the oldest entry is at or before t.
                    None => return false,
                }
            };
            *o = match newer {
                None => corrected(a),
                Some(b) => {
                    let w = segment_weight(a.0, t, b.0);
                    let (va, vb) = (corrected(a), corrected(b));
                    va + (vb - va) * w
                }
            };
        }
        true
    }

    /// Apply the same error correction (as `nominal::correct_nav` does to the current state,
    /// with the radii of curvature at `lat_rad`, `h_m`) to every stored state, in O(1).
    pub fn correct(&mut self, dx: &ErrVec, lat_rad: f64, h_m: f64) {
        let (mn, me) = earth::metres_per_radian(lat_rad, h_m);
        let t = &mut self.total;
        t.lat += dx[POS] / mn;
        t.lon += dx[POS + 1] / me;
        t.h -= dx[POS + 2];
        t.v += dx.fixed_rows::<3>(VEL);
        let dth: Vector3<f64> = dx.fixed_rows::<3>(ATT).into_owned();
        t.q = quat_from_rotvec(&dth) * t.q;
    }
}

/// Linear-interpolation weight of `t` between the entry times `ta` ≤ `t` < `tb` (µs), from `ta`:
/// (t − ta)/(tb − ta), 0 for a repeated time.
fn segment_weight(ta: u64, t: u64, tb: u64) -> f64 {
    if tb > ta {
        (t - ta) as f64 / (tb - ta) as f64
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::nominal::correct_nav;

    fn nav(h: f64) -> NavState {
        NavState {
            lat_rad: 0.1,
            lon_rad: 0.2,
            h_m: h,
            v_ned: Vector3::new(h, 0.0, 0.0),
            q_nb: UnitQuaternion::identity(),
        }
    }

    /// Sample `k`'s time, µs: 5 ms steps moved by up to 1.4 ms, and sample `repeated` at the
    /// time of the one before it, so that every branch of a lookup is used.
    fn uneven_time(k: u64, repeated: u64) -> u64 {
        k * 5_000 + (k % 3) * 700 - u64::from(k == repeated) * 5_700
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

    #[test]
    fn height_at_is_the_height_of_at() {
        let mut h = History::new(1.0);
        let mut dx = ErrVec::zeros();
        for k in 0..400u64 {
            h.push(uneven_time(k, 17), nav(0.37 * k as f64 - 11.0));
            if k % 25 == 24 {
                dx[POS + 2] = 0.013 * k as f64;
                dx[ATT] = 1e-3;
                h.correct(&dx, 0.1, 50.0);
            }
        }
        for t in (0..2_100_000u64)
            .step_by(1_337)
            .chain([1_000_000, 1_995_700, u64::MAX])
        {
            let full = h.at(t).map(|s| s.h_m.to_bits());
            assert_eq!(h.height_at(t).map(f64::to_bits), full, "t = {t}");
        }
        assert!(h.height_at(0).is_none() && h.height_at(1_995_700).is_some());
    }

    #[test]
    fn velocities_back_are_the_velocities_of_at_bit_for_bit() {
        let mut h = History::new(1.0);
        let mut dx = ErrVec::zeros();
        for k in 0..400u64 {
            let mut n = nav(0.37 * k as f64 - 11.0);
            n.v_ned = Vector3::new(
                (0.1 * k as f64).sin(),
                0.3 * k as f64,
                -1.0 / (1.0 + k as f64),
            );
            h.push(uneven_time(k, 317), n);
            if k % 25 == 24 {
                dx[VEL] = 0.013 * k as f64;
                dx[VEL + 2] = -0.7;
                h.correct(&dx, 0.1, 50.0);
            }
        }
        let mut v = [Vector3::zeros(); 41];
        for (t_newest, step) in [
            (1_995_700, 10_000),
            (2_000_000, 7_300),
            (1_400_000, 1),
            (1_600_700, 500),
            (9_999_999, 5_000),
        ] {
            assert!(h.velocities_back(t_newest, step, &mut v), "t = {t_newest}");
            for (i, vi) in v.iter().enumerate() {
                let full = h.at(t_newest - i as u64 * step).expect("inside").v_ned;
                assert_eq!(
                    full.map(f64::to_bits),
                    vi.map(f64::to_bits),
                    "t = {t_newest}, step {i}"
                );
            }
        }
        // Walking past the oldest entry, or before time zero, fails.
        assert!(!h.velocities_back(1_995_700, 40_000, &mut v));
        assert!(!h.velocities_back(100_000, 10_000, &mut v));
        assert!(!h.velocities_back(1_995_700, 100_000, &mut v));
        assert!(h.velocities_back(0, 10_000, &mut []), "nothing asked");
    }

    #[test]
    fn lazy_correction_equals_rewriting_every_entry() {
        let mut lazy = History::new(1.0);
        let mut eager: Vec<(u64, NavState)> = Vec::new();
        let mut dx = ErrVec::zeros();
        for k in 0..100u64 {
            let mut n = nav(k as f64);
            n.q_nb = UnitQuaternion::from_euler_angles(0.01 * k as f64, 0.2, -0.3);
            lazy.push(k * 5_000, n);
            eager.push((k * 5_000, n));
            if k % 10 == 9 {
                dx[POS] = 0.3;
                dx[POS + 2] = -0.1;
                dx[VEL + 1] = 0.05;
                dx[ATT] = 0.01;
                dx[ATT + 2] = -0.02;
                lazy.correct(&dx, 0.1, 50.0);
                for (_, e) in eager.iter_mut() {
                    correct_nav(e, &dx);
                }
            }
        }
        for (t, e) in &eager {
            let l = lazy.at(*t).expect("inside");
            // The lazy sum uses one radius of curvature for the window (here 50 m away in
            // height from some entries): sub-millimetre, 1e-10 rad.
            assert!((l.lat_rad - e.lat_rad).abs() < 1e-10 && (l.h_m - e.h_m).abs() < 1e-9);
            assert!((l.v_ned - e.v_ned).norm() < 1e-12);
            assert!(l.q_nb.angle_to(&e.q_nb) < 1e-12);
        }
        // The velocity-only backward walk agrees with the full query.
        let mut v = [Vector3::zeros(); 41];
        assert!(lazy.velocities_back(497_500, 10_000, &mut v));
        for (i, vi) in v.iter().enumerate() {
            let full = lazy.at(497_500 - i as u64 * 10_000).expect("inside").v_ned;
            assert!((full - vi).norm() < 1e-12, "step {i}: {full} vs {vi}");
        }
        assert!(
            lazy.velocities_back(600_000, 1, &mut v),
            "after the newest: the newest"
        );
        assert!(
            !lazy.velocities_back(300_000, 10_000, &mut v),
            "before the oldest"
        );
    }
}
