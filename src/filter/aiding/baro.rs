//! Barometric height aiding, with the baro-bias state.
//!
//! Pressure altitude from the ICAO standard atmosphere (troposphere; ICAO Doc 7488):
//!   h_baro = (T₀/L) (1 − (p/p₀)^(R L / g₀)) = 44 330.77 m · (1 − (p / 101 325 Pa)^0.190 263)
//! Model: h_baro = h + b_baro + n, n ~ N(0, σ²), h = −p_D, so
//!   ν = h_baro − (ĥ + b̂),  H = [∂/∂δp_D = −1, ∂/∂δb_baro = +1].
//! The reading is valid `age_us` before its stamp (the sender's baro filtering, stamped by the
//! decoder from the `[delays]` table).

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus, Health};
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, BARO, POS};
use crate::kalman::chi2;
use crate::sample::{Baro, SampleData};
use nalgebra::{SMatrix, SVector};

/// ISA pressure altitude, m, of a static pressure in Pa.
pub fn pressure_altitude_m(pressure_pa: f64) -> f64 {
    44_330.77 * (1.0 - (pressure_pa / 101_325.0).powf(0.190_263))
}

#[derive(Debug, Clone)]
pub(crate) struct BaroSource {
    status: AidStatus,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
}

impl BaroSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.baro_gate_prob, 1.0),
        }
    }

    // Not inlined into `on_sample` (see `AidingSource::on_sample`).
    #[inline(never)]
    fn on_baro(&mut self, core: &mut FilterCore, t_us: u64, b: &Baro) {
        if !(b.pressure_pa.is_finite() && b.pressure_pa > 1_000.0 && b.pressure_pa < 120_000.0) {
            tracing::warn!(t_us, p = b.pressure_pa, "baro sample out of range rejected");
            core.ignored();
            return;
        }
        let h_baro = pressure_altitude_m(b.pressure_pa);
        core.latest.baro_h_m = Some(h_baro);
        if !core.is_aligned() || core.kind() != FilterKind::Eskf {
            return;
        }
        let Some(h_m) = core.height_for_update(t_us.saturating_sub(b.age_us)) else {
            return;
        };
        let predicted = h_m + core.nominal().baro_bias_m;
        let mut h = Hmat::<1>::zeros();
        h[(0, POS + 2)] = -1.0;
        h[(0, BARO)] = 1.0;
        let r = SMatrix::<f64, 1, 1>::new(core.cfg().baro_sd_m.powi(2));
        core.fuse(
            &mut self.status,
            t_us,
            &SVector::<f64, 1>::new(h_baro),
            &SVector::<f64, 1>::new(h_baro - predicted),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for BaroSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Baro(b) = data else {
            return false;
        };
        self.on_baro(core, t_us, b);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Baro)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Baro.index()] = self.status;
    }

    fn health(&self, h: &mut Health) {
        h.vertical_ok = self.status.fused;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isa_reference_points() {
        // ICAO standard atmosphere table: 0 m → 101 325 Pa, 1 000 m → 89 874.6 Pa, 5 000 m → 54 019.9 Pa.
        assert!(pressure_altitude_m(101_325.0).abs() < 1e-9);
        assert!((pressure_altitude_m(89_874.6) - 1000.0).abs() < 0.5);
        assert!((pressure_altitude_m(54_019.9) - 5000.0).abs() < 2.0);
    }
}
