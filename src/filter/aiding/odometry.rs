//! Odometry aiding: ODOMETRY's body velocity (body FRD, m/s) through the body-velocity model
//! (body_velocity.rs): ν = z − Ĉ_bn v̂, H = [Ĉ_bn on δv, Ĉ_bn [v̂×] on δθ], R = σ² I.

use super::body_velocity;
use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::kalman::chi2;
use crate::sample::{Odometry, SampleData};
use nalgebra::Matrix3;

#[derive(Debug, Clone)]
pub(crate) struct OdometrySource {
    status: AidStatus,
    /// χ² threshold, 3 degrees of freedom.
    gate: f64,
}

impl OdometrySource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 3.0),
        }
    }

    fn on_odometry(&mut self, core: &mut FilterCore, t_us: u64, o: &Odometry) {
        if !core.aux_ready() || !o.vel_body_mps.iter().all(|x| x.is_finite()) || o.sigma_mps <= 0.0
        {
            core.ignored();
            return;
        }
        let Some((v_b, h)) = body_velocity::model(core, t_us) else {
            return;
        };
        let r = Matrix3::identity() * o.sigma_mps.powi(2);
        core.fuse(
            &mut self.status,
            t_us,
            &o.vel_body_mps,
            &(o.vel_body_mps - v_b),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for OdometrySource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Odometry(o) = data else {
            return false;
        };
        self.on_odometry(core, t_us, o);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Odometry)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Odometry.index()] = self.status;
    }
}
