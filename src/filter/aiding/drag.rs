//! Multirotor drag fusion: the accelerometer's body x/y specific force is the air's drag, a
//! function of the velocity relative to the air, so it observes the wind and bounds the
//! velocity error when GPS is lost (ArduPilot EKF3 `NavEKF3_core::FuseDragForces`,
//! AP_NavEKF3_AirDataFusion.cpp; PX4 EKF2 `Ekf::fuseDrag`, drag_fusion.cpp).
//!
//! Model, per body axis i ∈ {x, y} (body FRD, m/s²):
//!   v_r = C_bn (v_n − w_n)                               air-relative velocity, body FRD, m/s
//!   f_i = −(ρ / (2 B_i)) v_r,i |v_r,i| − M (ρ/ρ₀) v_r,i   bluff-body (EK3_DRAG_BCOEF_X/Y, kg/m²)
//!                                                        plus rotor momentum drag (EK3_DRAG_MCOEF, 1/s)
//! with ρ the ISA density at the estimated altitude (ICAO Doc 7488) and ρ₀ = 1.225 kg/m³. No
//! term along body z: the thrust, which the controller sets, absorbs it.
//! Linearised (error state, C_nb,true = (I + [δθ×]) Ĉ_nb, as aiding/body_velocity.rs):
//!   δv_r = Ĉ_bn δv + Ĉ_bn [v̂_r,n ×] δθ − Ĉ_bn E δw   (E: the horizontal NED columns)
//!   ∂f_i/∂v_r,i = D_i = −(ρ/B_i)|v_r,i| − M ρ/ρ₀,  H_i = D_i · row i of δv_r's Jacobian.
//! The measurement is the bias-corrected specific force averaged over `INTERVAL_US` (both
//! stacks average the accelerometer between drag fusions), compared with the model at the
//! window's middle; R = σ² I with σ = `[drag] noise_mps2` (EK3_DRAG_M_NSE). Like EKF3, the
//! accelerometer bias gets no Jacobian (the drag model's error would leak into it).
//!
//! Fused only on a multirotor (vehicle.rs) that is airborne (airborne.rs).

use super::airborne::Airborne;
use super::body_velocity;
use super::source::{AidingSource, SampleKind};
use crate::estimate::AidStatus;
use crate::filter::config::{DragConfig, FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::Hmat;
use crate::filter::vehicle::VehicleClass;
use crate::kalman::chi2;
use crate::sample::SampleData;
use nalgebra::{Matrix2, Vector2};

impl DragConfig {
    /// Drag specific force along body x and y (m/s²) at air-relative body velocity `vx`, `vy`
    /// (m/s) in air of density `rho` (kg/m³), and its slope ∂f_i/∂v_i (1/s). Formula in the
    /// module comment.
    pub fn force_and_slope(&self, vx: f64, vy: f64, rho: f64) -> ([f64; 2], [f64; 2]) {
        let axis = |v: f64, b: f64| {
            let m = self.mcoef * rho / SEA_LEVEL_DENSITY;
            if b > 0.0 {
                (
                    -rho / (2.0 * b) * v * v.abs() - m * v,
                    -rho / b * v.abs() - m,
                )
            } else {
                (-m * v, -m)
            }
        };
        let (fx, dx) = axis(vx, self.bcoef_x);
        let (fy, dy) = axis(vy, self.bcoef_y);
        ([fx, fy], [dx, dy])
    }
}

/// ISA sea-level density, kg/m³ (ICAO Doc 7488).
pub const SEA_LEVEL_DENSITY: f64 = 1.225;

/// ISA troposphere density at geopotential height `h_m` (m): ρ₀ (1 − L h / T₀)^(g/(R L) − 1),
/// L = 0.0065 K/m, T₀ = 288.15 K, exponent 4.2559 (ICAO Doc 7488).
pub fn isa_density(h_m: f64) -> f64 {
    let h = h_m.clamp(-500.0, 11_000.0);
    SEA_LEVEL_DENSITY * (1.0 - 2.255_77e-5 * h).powf(4.255_9)
}

/// Averaging window of the specific force, µs (10 Hz fusion, as EKF3 limits drag fusion to).
const INTERVAL_US: u64 = 100_000;

#[derive(Debug, Clone)]
pub(crate) struct DragSource {
    cfg: DragConfig,
    status: AidStatus,
    /// χ² threshold, 2 degrees of freedom.
    gate: f64,
    /// Window start, µs, and the sum and count of bias-corrected body specific force in it.
    window: Option<(u64, Vector2<f64>, u32)>,
    airborne: Airborne,
}

impl DragSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            cfg: cfg.drag.clone(),
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 2.0),
            window: None,
            airborne: Airborne::default(),
        }
    }

    fn fuse_window(&mut self, core: &mut FilterCore, t0: u64, t1: u64, f_mean: Vector2<f64>) {
        let Some(nav) = core.state_for_update(t0 + (t1 - t0) / 2) else {
            return;
        };
        let (v_r, hv) = body_velocity::air_relative(&nav, &core.nominal().wind_ne_mps);
        let rho = isa_density(nav.h_m);
        let (f, d) = self.cfg.force_and_slope(v_r.x, v_r.y, rho);
        // H_i = D_i · (row i of v_r's Jacobian in δv, δθ, δw).
        let mut h = Hmat::<2>::zeros();
        for (i, di) in d.iter().enumerate() {
            h.row_mut(i).copy_from(&(hv.row(i) * *di));
        }
        let r = Matrix2::identity() * self.cfg.noise_mps2.powi(2);
        let innov = f_mean - Vector2::new(f[0], f[1]);
        if core
            .fuse(&mut self.status, t1, &f_mean, &innov, &h, &r, self.gate)
            .fused()
        {
            core.mark_wind_aided();
        }
    }
}

impl AidingSource for DragSource {
    fn on_sample(&mut self, _core: &mut FilterCore, _t_us: u64, _data: &SampleData) -> bool {
        false
    }

    fn takes(&self) -> Option<SampleKind> {
        None
    }

    /// Only when configured (the configuration is fixed for the source's life; a disabled
    /// source's step would do nothing).
    fn takes_imu_steps(&self) -> bool {
        self.cfg.enabled()
    }

    fn on_imu_step(&mut self, core: &mut FilterCore, t_us: u64) {
        if !self.cfg.enabled()
            || core.vehicle() != VehicleClass::Multirotor
            || core.kind() != FilterKind::Eskf
            || !self.airborne.update(core.nominal().nav.h_m)
        {
            self.window = None;
            return;
        }
        let f = core.body_accel();
        let (t0, sum, n) = self.window.get_or_insert((t_us, Vector2::zeros(), 0));
        *sum += Vector2::new(f.x, f.y);
        *n += 1;
        if t_us.saturating_sub(*t0) >= INTERVAL_US && *n > 0 {
            let (t0, mean) = (*t0, *sum / f64::from(*n));
            self.window = None;
            self.fuse_window(core, t0, t_us, mean);
        }
    }

    fn status(&self, _aid: &mut [AidStatus; 11]) {}

    fn on_unaligned(&mut self) {
        self.window = None;
        self.airborne.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_matches_the_simulator_formula_and_its_slope() {
        // The simulator's own figures (mavins-sitl air.rs): x at 7 m/s with B = 17.209,
        // M = 0.209, sea-level air: −1.225/(2·17.209)·49 − 0.209·7.
        let c = DragConfig {
            bcoef_x: 17.209,
            bcoef_y: 17.209,
            mcoef: 0.209,
            noise_mps2: 0.5,
        };
        let (f, d) = c.force_and_slope(7.0, -3.0, SEA_LEVEL_DENSITY);
        assert!((f[0] - (-1.7440 - 1.463)).abs() < 1e-3, "{f:?}");
        assert!(f[1] > 0.0);
        // Slope against a central difference.
        let e = 1e-6;
        let (fp, _) = c.force_and_slope(7.0 + e, -3.0, SEA_LEVEL_DENSITY);
        let (fm, _) = c.force_and_slope(7.0 - e, -3.0, SEA_LEVEL_DENSITY);
        assert!(((fp[0] - fm[0]) / (2.0 * e) - d[0]).abs() < 1e-6);
        assert!(!DragConfig::default().enabled());
    }

    #[test]
    fn isa_density_at_altitude() {
        // ICAO standard atmosphere table: 1.1117 kg/m³ at 1000 m.
        assert!((isa_density(1000.0) - 1.1117).abs() < 1e-3);
        assert!((isa_density(0.0) - SEA_LEVEL_DENSITY).abs() < 1e-12);
    }
}
