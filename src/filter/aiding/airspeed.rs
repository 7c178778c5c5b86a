//! True-airspeed fusion from a pitot's measured differential pressure (ArduPilot EKF3
//! `NavEKF3_core::FuseAirspeed`, AP_NavEKF3_AirDataFusion.cpp; PX4 EKF2 `Ekf::fuseAirspeed`,
//! airspeed_fusion.cpp). Only the measurement is fused (SCALED_PRESSURE.press_diff, decoded in
//! link/decode/air_data.rs), never the autopilot's own airspeed estimate (VFR_HUD.airspeed).
//!
//! Measurement (Bernoulli, incompressible): EAS = √(2 Δp / ρ₀), TAS = EAS √(ρ₀/ρ) = √(2 Δp / ρ)
//! with ρ the ISA density at the estimated altitude (drag.rs `isa_density`, ICAO Doc 7488), m/s.
//! Model: TAS = |v_n − w_n| (NED, m/s; the wind horizontal), independent of attitude;
//!   H = uᵀ on δv, −u_NE on δw, u = (v̂ − ŵ)/|v̂ − ŵ|.
//! R = σ² with σ = `[filter] airspeed_sd_mps` (EKF3's EK3_EAS_M_NSE and PX4's EKF2_EAS_NOISE,
//! 1.4 m/s). Fused while airborne (airborne.rs) and above `MIN_TAS_MPS`.

use super::airborne::Airborne;
use super::source::AidingSource;
use crate::estimate::AidStatus;
use crate::filter::aiding::drag::isa_density;
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, VEL, WIND};
use crate::kalman::chi2;
use crate::sample::{Airspeed, SampleData};
use nalgebra::{Matrix1, Vector1, Vector3};

/// Smallest true airspeed fused, m/s (a pitot reads noise at rest; below a plane's stall speed).
const MIN_TAS_MPS: f64 = 8.0;

#[derive(Debug, Clone)]
pub(crate) struct AirspeedSource {
    enabled: bool,
    sd_mps: f64,
    status: AidStatus,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
    airborne: Airborne,
}

impl AirspeedSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            enabled: cfg.use_airspeed,
            sd_mps: cfg.airspeed_sd_mps,
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 1.0),
            airborne: Airborne::default(),
        }
    }

    fn on_airspeed(&mut self, core: &mut FilterCore, t_us: u64, a: &Airspeed) {
        if !self.enabled
            || !core.is_aligned()
            || core.kind() != FilterKind::Eskf
            || !self.airborne.update(core.nominal().nav.h_m)
        {
            core.ignored();
            return;
        }
        let Some(nav) = core.state_for_update(t_us) else {
            return;
        };
        let tas = (2.0 * a.diff_pressure_pa.max(0.0) / isa_density(nav.h_m)).sqrt();
        if tas < MIN_TAS_MPS {
            return;
        }
        let w = core.nominal().wind_ne_mps;
        let rel = nav.v_ned - Vector3::new(w.x, w.y, 0.0);
        let speed = rel.norm();
        if speed < 1.0 {
            return;
        }
        let u = rel / speed;
        let mut h = Hmat::<1>::zeros();
        for i in 0..3 {
            h[(0, VEL + i)] = u[i];
        }
        for k in 0..2 {
            h[(0, WIND + k)] = -u[k];
        }
        let r = Matrix1::new(self.sd_mps * self.sd_mps);
        let z = Vector1::new(tas);
        if core
            .fuse(
                &mut self.status,
                t_us,
                &z,
                &Vector1::new(tas - speed),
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

impl AidingSource for AirspeedSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Airspeed(a) = data else {
            return false;
        };
        self.on_airspeed(core, t_us, a);
        true
    }

    fn status(&self, _aid: &mut [AidStatus; 10]) {}

    fn on_unaligned(&mut self) {
        self.airborne.reset();
    }
}
