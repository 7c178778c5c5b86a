//! True-airspeed fusion from a pitot's measured differential pressure (ArduPilot EKF3
//! `NavEKF3_core::FuseAirspeed`, AP_NavEKF3_AirDataFusion.cpp; PX4 EKF2 `Ekf::fuseAirspeed`,
//! airspeed_fusion.cpp). Only the measurement is fused (SCALED_PRESSURE.press_diff, decoded in
//! link/decode/air_data.rs), never the autopilot's own airspeed estimate (VFR_HUD.airspeed,
//! synthetic when no sensor is fitted).
//!
//! Measurement (Bernoulli, incompressible): TAS_pitot = √(2 Δp / ρ), m/s, with ρ the ISA density
//! at the estimated altitude (drag.rs `isa_density`, ICAO Doc 7488).
//! Model: TAS_pitot = k |v_n − w_n| (NED, m/s; the wind horizontal), independent of attitude,
//! with k the pitot's scale factor (state `ASPD`): a real pitot's pressure is off by its
//! installation (position error, tube, ARSPD_RATIO ≠ 2/ρ₀), so k is learnt in flight from GPS as
//! PX4's airspeed_selector WindEstimator learns `tas_scale` and ArduPilot's ARSPD_AUTOCAL learns
//! 1/√ARSPD_RATIO (Airspeed_Calibration.cpp), here inside the main filter.
//!   H = k uᵀ on δv, −k u_NE on δw, |v − w| on δk, u = (v̂ − ŵ)/|v̂ − ŵ|.
//! R = σ² with σ = `[filter] airspeed_sd_mps` (EKF3's EK3_EAS_M_NSE, PX4's EKF2_EAS_NOISE and
//! ASPD_TAS_NOISE, 1.4 m/s). Gated at χ²₁(`aux_gate_prob`) as EKF3's EK3_EAS_I_GATE gates it.
//! Fused while airborne (airborne.rs) and above `MIN_TAS_MPS`.

use super::airborne::Airborne;
use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::aiding::drag::isa_density;
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ASPD, VEL, WIND};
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
        // Bernoulli: Δp = ½ ρ V² (Pa, kg/m³, m/s).
        let tas = (2.0 * a.diff_pressure_pa.max(0.0) / isa_density(nav.h_m)).sqrt();
        if tas < MIN_TAS_MPS {
            return;
        }
        let n = core.nominal();
        let (w, k) = (n.wind_ne_mps, n.airspeed_scale);
        let rel = nav.v_ned - Vector3::new(w.x, w.y, 0.0);
        let speed = rel.norm();
        if speed < 1.0 {
            return;
        }
        let u = rel / speed;
        let mut h = Hmat::<1>::zeros();
        for i in 0..3 {
            h[(0, VEL + i)] = k * u[i];
        }
        for j in 0..2 {
            h[(0, WIND + j)] = -k * u[j];
        }
        h[(0, ASPD)] = speed;
        let r = Matrix1::new(self.sd_mps * self.sd_mps);
        let z = Vector1::new(tas);
        if core
            .fuse(
                &mut self.status,
                t_us,
                &z,
                &Vector1::new(tas - k * speed),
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

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Airspeed)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Airspeed.index()] = self.status;
    }

    fn on_unaligned(&mut self) {
        self.airborne.reset();
    }
}
