//! Range aiding: to a known anchor (UWB, in the local NED frame about the origin) or straight
//! down to flat ground at the origin's height (DISTANCE_SENSOR facing down).
//! Anchor: r = |p − a|, ν = r − |p̂ − a|, H = [(p̂ − a)ᵀ / |p̂ − a| on δp].
//! Down: for small tilt r cos φ cos θ = height above the ground = g_D − p_D, with the ground's
//! down coordinate g_D fixed by the first downward sample (flat ground; the origin's GPS height
//! is too coarse to serve), so z = r cos φ cos θ, ν = z − (g_D − p̂_D), H = [−1 on δp_D]
//! (the tilt's own error is second order and left out).

use crate::estimate::AidKind;
use crate::filter::estimator::Estimator;
use crate::filter::state::{Hmat, POS};
use crate::sample::Range;
use nalgebra::{SMatrix, SVector};

/// Largest tilt (rad) at which a downward range is used.
const MAX_TILT_RAD: f64 = 0.5;

impl Estimator {
    pub(crate) fn on_range(&mut self, t_us: u64, rg: &Range) {
        let Some(origin) = self.origin else {
            self.counters.samples_ignored += 1;
            return;
        };
        let valid = rg.range_m.is_finite() && rg.range_m >= 0.0 && rg.sigma_m > 0.0;
        if !valid || !self.aux_ready() {
            self.counters.samples_ignored += 1;
            return;
        }
        let Some(nav) = self.state_for_update(t_us) else {
            return;
        };
        let p = origin.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
        let mut h = Hmat::<1>::zeros();
        let (z, predicted) = match rg.anchor_ned_m {
            Some(a) => {
                let d = p - a;
                let n = d.norm();
                if n < 0.1 {
                    return;
                }
                h.fixed_view_mut::<1, 3>(0, POS)
                    .copy_from(&(d / n).transpose());
                (rg.range_m, n)
            }
            None => {
                let (roll, pitch, _) = nav.q_nb.euler_angles();
                if roll.abs() > MAX_TILT_RAD || pitch.abs() > MAX_TILT_RAD {
                    return;
                }
                h[(0, POS + 2)] = -1.0;
                let z = rg.range_m * roll.cos() * pitch.cos();
                let ground_d = *self.range_ground_d.get_or_insert(p.z + z);
                (z, ground_d - p.z)
            }
        };
        let r = SMatrix::<f64, 1, 1>::new(rg.sigma_m.powi(2));
        let gate = self.gates.aux1;
        self.fuse(
            AidKind::Range,
            t_us,
            &SVector::<f64, 1>::new(z),
            &SVector::<f64, 1>::new(z - predicted),
            &h,
            &r,
            gate,
        );
    }
}
