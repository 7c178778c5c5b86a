//! The autopilot's own attitude (ATTITUDE) as a measurement — off by default, so that the
//! comparison with the autopilot's EKF stays independent.
//!
//! With q_true = exp(δθ) ⊗ q̂: ν = rotvec(q_meas ⊗ q̂⁻¹) (NED, rad), H = [I₃ on δθ], R = σ² I.

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ATT};
use crate::ins::rotation::rotvec_from_quat;
use crate::kalman::chi2;
use crate::sample::{Attitude, SampleData};
use nalgebra::{Matrix3, SVector};

#[derive(Debug, Clone)]
pub(crate) struct AttitudeSource {
    status: AidStatus,
    /// χ² threshold, 3 degrees of freedom, at a fixed 0.9999 (a trusted, optional input).
    gate: f64,
}

impl AttitudeSource {
    pub(crate) fn new(_cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(0.9999, 3.0),
        }
    }

    // Not inlined into `on_sample` (see `AidingSource::on_sample`).
    #[inline(never)]
    fn on_attitude(&mut self, core: &mut FilterCore, t_us: u64, a: &Attitude) {
        if !core.cfg().use_attitude || !core.is_aligned() || core.kind() != FilterKind::Eskf {
            return;
        }
        if !a.q_nb.coords.iter().all(|v| v.is_finite()) {
            core.ignored();
            return;
        }
        let Some(nav) = core.state_for_update(t_us) else {
            return;
        };
        let innov: SVector<f64, 3> = rotvec_from_quat(&(a.q_nb * nav.q_nb.inverse()));
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, ATT)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::identity() * core.cfg().attitude_sd_deg.to_radians().powi(2);
        let (roll, pitch, yaw) = a.q_nb.euler_angles();
        core.fuse(
            &mut self.status,
            t_us,
            &SVector::<f64, 3>::new(roll, pitch, yaw),
            &innov,
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for AttitudeSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Attitude(a) = data else {
            return false;
        };
        self.on_attitude(core, t_us, a);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Attitude)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Attitude.index()] = self.status;
    }
}
