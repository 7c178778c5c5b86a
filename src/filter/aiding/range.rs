//! Range aiding: to a known anchor (UWB, in the local NED frame about the origin) or straight
//! down to flat ground at the origin's height (DISTANCE_SENSOR facing down).
//! Anchor: r = |p − a|, ν = r − |p̂ − a|, H = [(p̂ − a)ᵀ / |p̂ − a| on δp].
//! Down: for small tilt r cos φ cos θ = height above the ground = g_D − p_D, with the ground's
//! down coordinate g_D a state (flat ground, as PX4 EKF2's terrain vertical position), set by
//! the first downward sample to p̂_D + z with the height's uncertainty at that moment
//! (`FilterCore::set_ground_d`): so z = r cos φ cos θ, ν = z − (ĝ_D − p̂_D),
//! H = [−1 on δp_D, +1 on δg] (the tilt's own error is second order and left out).

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, GND, POS};
use crate::kalman::chi2;
use crate::sample::{Range, SampleData};
use nalgebra::{SMatrix, SVector};

/// Largest tilt (rad) at which a downward range is used.
const MAX_TILT_RAD: f64 = 0.5;

#[derive(Debug, Clone)]
pub(crate) struct RangeSource {
    status: AidStatus,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
}

impl RangeSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 1.0),
        }
    }

    fn on_range(&mut self, core: &mut FilterCore, t_us: u64, rg: &Range) {
        let Some(origin) = core.origin() else {
            core.ignored();
            return;
        };
        let valid = rg.range_m.is_finite() && rg.range_m >= 0.0 && rg.sigma_m > 0.0;
        if !valid || !core.aux_ready() {
            core.ignored();
            return;
        }
        let Some(nav) = core.state_for_update(t_us) else {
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
                h[(0, GND)] = 1.0;
                let z = rg.range_m * roll.cos() * pitch.cos();
                let ground_d = match core.ground_d() {
                    Some(g) => g,
                    None => {
                        core.set_ground_d(p.z + z, rg.sigma_m.powi(2));
                        p.z + z
                    }
                };
                (z, ground_d - p.z)
            }
        };
        let r = SMatrix::<f64, 1, 1>::new(rg.sigma_m.powi(2));
        core.fuse(
            &mut self.status,
            t_us,
            &SVector::<f64, 1>::new(z),
            &SVector::<f64, 1>::new(z - predicted),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for RangeSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Range(r) = data else {
            return false;
        };
        self.on_range(core, t_us, r);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Range)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Range.index()] = self.status;
    }
}
