//! Synthetic sideslip fusion for fixed-wing aircraft: a plane flies with its nose into the
//! relative wind, so the sideslip angle β ≈ 0 is a measurement (ArduPilot EKF3
//! `NavEKF3_core::FuseSideslip`, AP_NavEKF3_AirDataFusion.cpp, always on for planes; PX4 EKF2
//! `Ekf::fuseSideslip`, sideslip_fusion.cpp, with EKF2_FUSE_BETA). It ties the heading to the
//! velocity over the air and, through turns, makes the wind observable.
//!
//! Model (body FRD): v_r = C_bn (v_n − w_n) (body_velocity.rs `air_relative`),
//!   β = v_r,y / v_r,x,  z = 0,  ν = 0 − β̂,
//!   H = ∂β/∂v_r · ∂v_r/∂x,  ∂β/∂v_r = (−v_r,y / v_r,x², 1 / v_r,x, 0).
//! R = σ_β² with σ_β = `[filter] sideslip_sd_rad`. Fused every `INTERVAL_US` while airborne
//! (airborne.rs) with the air-relative forward speed above `MIN_AIRSPEED_MPS`.

use super::airborne::Airborne;
use super::body_velocity;
use super::source::{AidingSource, SampleKind};
use crate::estimate::AidStatus;
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::Hmat;
use crate::filter::vehicle::VehicleClass;
use crate::kalman::chi2;
use crate::sample::SampleData;
use nalgebra::{Matrix1, Vector1};

/// Fusion interval, µs (10 Hz, the rate EKF3 fuses synthetic sideslip at, with its airspeed).
const INTERVAL_US: u64 = 100_000;
/// Smallest forward speed through the air for β to mean anything, m/s (below a plane's stall
/// speed, ~10 m/s for small UAVs: on the ground roll or hand launch, β is not controlled).
const MIN_AIRSPEED_MPS: f64 = 8.0;

#[derive(Debug, Clone)]
pub(crate) struct SideslipSource {
    enabled: bool,
    sd_rad: f64,
    status: AidStatus,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
    next_us: u64,
    airborne: Airborne,
}

impl SideslipSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            enabled: cfg.use_sideslip,
            sd_rad: cfg.sideslip_sd_rad,
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 1.0),
            next_us: 0,
            airborne: Airborne::default(),
        }
    }
}

impl AidingSource for SideslipSource {
    fn on_sample(&mut self, _core: &mut FilterCore, _t_us: u64, _data: &SampleData) -> bool {
        false
    }

    fn takes(&self) -> Option<SampleKind> {
        None
    }

    fn takes_imu_steps(&self) -> bool {
        true
    }

    fn on_imu_step(&mut self, core: &mut FilterCore, t_us: u64) {
        if !self.enabled
            || core.vehicle() != VehicleClass::FixedWing
            || core.kind() != FilterKind::Eskf
            || !self.airborne.update(core.nominal().nav.h_m)
            || t_us < self.next_us
        {
            return;
        }
        self.next_us = t_us + INTERVAL_US;
        self.fuse_sideslip(core, t_us);
    }

    fn status(&self, _aid: &mut [AidStatus; 11]) {}

    fn on_unaligned(&mut self) {
        self.next_us = 0;
        self.airborne.reset();
    }
}

impl SideslipSource {
    /// Fuse zero sideslip at `t_us`. Not inlined into `on_imu_step`, so that the IMU steps that
    /// fuse nothing (most: the wrong vehicle, on the ground, between fusions) need no stack frame.
    #[inline(never)]
    fn fuse_sideslip(&mut self, core: &mut FilterCore, t_us: u64) {
        let Some(nav) = core.state_for_update(t_us) else {
            return;
        };
        let (v_r, hv) = body_velocity::air_relative(&nav, &core.nominal().wind_ne_mps);
        if v_r.x < MIN_AIRSPEED_MPS {
            return;
        }
        let beta = v_r.y / v_r.x;
        let dbeta = [-v_r.y / (v_r.x * v_r.x), 1.0 / v_r.x];
        let h: Hmat<1> = hv.row(0) * dbeta[0] + hv.row(1) * dbeta[1];
        let r = Matrix1::new(self.sd_rad * self.sd_rad);
        let z = Vector1::new(0.0);
        if core
            .fuse(
                &mut self.status,
                t_us,
                &z,
                &Vector1::new(-beta),
                &h,
                &r,
                self.gate,
            )
            .fused()
        {
            core.mark_wind_aided();
        }
    }
}
