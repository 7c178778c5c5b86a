//! Wheel-speed aiding: forward speed along body x (WHEEL_DISTANCE differenced, m/s), the first
//! row of the body-velocity model (body_velocity.rs): ν = z − (Ĉ_bn v̂)_x, R = σ².

use super::body_velocity;
use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, N};
use crate::kalman::chi2;
use crate::sample::{SampleData, WheelSpeed};
use nalgebra::{SMatrix, SVector};

#[derive(Debug, Clone)]
pub(crate) struct WheelSource {
    status: AidStatus,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
}

impl WheelSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 1.0),
        }
    }

    fn on_wheel_speed(&mut self, core: &mut FilterCore, t_us: u64, w: &WheelSpeed) {
        if !core.aux_ready() || !w.speed_mps.is_finite() || w.sigma_mps <= 0.0 {
            core.ignored();
            return;
        }
        let Some((v_b, h3)) = body_velocity::model(core, t_us) else {
            return;
        };
        let h: Hmat<1> = h3.fixed_view::<1, N>(0, 0).into_owned();
        let z = SVector::<f64, 1>::new(w.speed_mps);
        let r = SMatrix::<f64, 1, 1>::new(w.sigma_mps.powi(2));
        core.fuse(
            &mut self.status,
            t_us,
            &z,
            &SVector::<f64, 1>::new(w.speed_mps - v_b.x),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for WheelSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::WheelSpeed(w) = data else {
            return false;
        };
        self.on_wheel_speed(core, t_us, w);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::WheelSpeed)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::WheelSpeed.index()] = self.status;
    }
}
