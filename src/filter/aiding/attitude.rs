//! The autopilot's own attitude (ATTITUDE) as a measurement — off by default, so that the
//! comparison with the autopilot's EKF stays independent.
//!
//! With q_true = exp(δθ) ⊗ q̂: ν = rotvec(q_meas ⊗ q̂⁻¹) (NED, rad), H = [I₃ on δθ], R = σ² I.

use crate::estimate::AidKind;
use crate::filter::estimator::Estimator;
use crate::filter::state::{Hmat, ATT};
use crate::ins::rotation::rotvec_from_quat;
use crate::sample::Attitude;
use nalgebra::{Matrix3, SVector};

impl Estimator {
    pub(crate) fn on_attitude(&mut self, t_us: u64, a: &Attitude) {
        if !self.cfg.use_attitude
            || !self.aligned
            || self.kind() != crate::filter::config::FilterKind::Eskf
        {
            return;
        }
        if !a.q_nb.coords.iter().all(|v| v.is_finite()) {
            self.counters.samples_ignored += 1;
            return;
        }
        let Some(nav) = self.state_for_update(t_us) else {
            return;
        };
        let innov: SVector<f64, 3> = rotvec_from_quat(&(a.q_nb * nav.q_nb.inverse()));
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, ATT)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::identity() * self.cfg.attitude_sd_deg.to_radians().powi(2);
        let (roll, pitch, yaw) = a.q_nb.euler_angles();
        let gate = self.gates.attitude;
        self.fuse(
            AidKind::Attitude,
            t_us,
            &SVector::<f64, 3>::new(roll, pitch, yaw),
            &innov,
            &h,
            &r,
            gate,
        );
    }
}
