//! External position aiding: a vision / motion-capture system's position in the local NED
//! frame about the estimator's origin (VISION_POSITION_ESTIMATE; the vision frame is taken to be
//! that NED frame). Without a GPS origin the first vision sample defines one at the current
//! nominal position, so vision alone can aid an indoor flight.
//!   ν = z_ned − p̂_ned(t),  H = [I₃ on δp],  R = diag(σ²) from the message (or the decoder's default).

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, POS};
use crate::kalman::chi2;
use crate::sample::{SampleData, VisionPosition};
use nalgebra::Matrix3;

#[derive(Debug, Clone)]
pub(crate) struct VisionSource {
    status: AidStatus,
    /// χ² threshold, 3 degrees of freedom.
    gate: f64,
}

impl VisionSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 3.0),
        }
    }

    fn on_vision(&mut self, core: &mut FilterCore, t_us: u64, v: &VisionPosition) {
        let valid = v.pos_ned_m.iter().all(|x| x.is_finite()) && v.sigma_m.iter().all(|s| *s > 0.0);
        if !valid || !core.aux_ready() {
            core.ignored();
            return;
        }
        let origin = core.origin_or_here();
        let Some(nav) = core.state_for_update(t_us) else {
            return;
        };
        let p_hat = origin.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, POS)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::from_diagonal(&v.sigma_m.component_mul(&v.sigma_m));
        let res = core.fuse(
            &mut self.status,
            t_us,
            &v.pos_ned_m,
            &(v.pos_ned_m - p_hat),
            &h,
            &r,
            self.gate,
        );
        if res.fused() {
            core.position_fused(t_us);
        }
    }
}

impl AidingSource for VisionSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Vision(v) = data else {
            return false;
        };
        self.on_vision(core, t_us, v);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Vision)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Vision.index()] = self.status;
    }
}
