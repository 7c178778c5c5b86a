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
//! Fused only on a multirotor (vehicle.rs) that is airborne: more than `LIFT_OFF_M` above the
//! lowest height since alignment, until it is back within `TOUCH_DOWN_M` (on the ground the
//! skids, not the air, hold it; the heights are where the skids and ground effect are left
//! behind, as the simulator's air model, mavins-sitl air.rs, ramps it over the first 2 m).

use super::body_velocity;
use super::source::AidingSource;
use crate::estimate::AidStatus;
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, WIND};
use crate::filter::vehicle::VehicleClass;
use crate::filter::FilterKind;
use crate::kalman::chi2;
use crate::sample::SampleData;
use nalgebra::{Matrix2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// The `[drag]` table: the multirotor drag model and its measurement noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DragConfig {
    /// Ballistic coefficient along body x, kg/m² (EK3_DRAG_BCOEF_X, PX4 EKF2_BCOEF_X); 0 leaves
    /// the bluff-body term out. Default 0 = off, as EKF3 ships it (drag fusion runs when any
    /// coefficient is > 0). `mavins calibrate drag FLIGHT.tlog` fits it.
    pub bcoef_x: f64,
    /// Ballistic coefficient along body y, kg/m² (EK3_DRAG_BCOEF_Y, PX4 EKF2_BCOEF_Y); default 0.
    pub bcoef_y: f64,
    /// Rotor momentum-drag coefficient, 1/s (EK3_DRAG_MCOEF, PX4 EKF2_MCOEF); default 0 as EKF3's.
    pub mcoef: f64,
    /// 1-σ of the averaged specific-force measurement, m/s² (EK3_DRAG_M_NSE default).
    pub noise_mps2: f64,
}

impl Default for DragConfig {
    fn default() -> Self {
        Self {
            bcoef_x: 0.0,
            bcoef_y: 0.0,
            mcoef: 0.0,
            noise_mps2: 0.5,
        }
    }
}

impl DragConfig {
    /// Drag fusion runs when a coefficient is set (EKF3: EK3_DRAG_BCOEF_X/Y or MCOEF > 0).
    pub fn enabled(&self) -> bool {
        self.bcoef_x > 0.0 || self.bcoef_y > 0.0 || self.mcoef > 0.0
    }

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
/// Height above the lowest height since alignment from which the vehicle is airborne, m.
const LIFT_OFF_M: f64 = 2.0;
/// Height under which it is on the ground again, m.
const TOUCH_DOWN_M: f64 = 1.0;

#[derive(Debug, Clone)]
pub(crate) struct DragSource {
    cfg: DragConfig,
    status: AidStatus,
    /// χ² threshold, 2 degrees of freedom.
    gate: f64,
    /// Window start, µs, and the sum and count of bias-corrected body specific force in it.
    window: Option<(u64, Vector2<f64>, u32)>,
    /// Lowest height since alignment (MSL, m), and whether the vehicle is airborne.
    ground_h_m: Option<f64>,
    airborne: bool,
}

impl DragSource {
    pub(crate) fn new(cfg: &crate::filter::FilterConfig) -> Self {
        Self {
            cfg: cfg.drag.clone(),
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 2.0),
            window: None,
            ground_h_m: None,
            airborne: false,
        }
    }

    /// Whether the vehicle is airborne at height `h_m` (MSL, m); tracks the ground height.
    fn update_airborne(&mut self, h_m: f64) -> bool {
        let ground = self.ground_h_m.get_or_insert(h_m);
        if !self.airborne {
            *ground = ground.min(h_m);
        }
        let above = h_m - *ground;
        self.airborne = if self.airborne {
            above > TOUCH_DOWN_M
        } else {
            above > LIFT_OFF_M
        };
        self.airborne
    }

    fn fuse_window(&mut self, core: &mut FilterCore, t0: u64, t1: u64, f_mean: Vector2<f64>) {
        let Some(nav) = core.state_for_update(t0 + (t1 - t0) / 2) else {
            return;
        };
        let w = core.nominal().wind_ne_mps;
        let wind_n = Vector3::new(w.x, w.y, 0.0);
        let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
        let v_r = c_bn * (nav.v_ned - wind_n);
        let rho = isa_density(nav.h_m);
        let (f, d) = self.cfg.force_and_slope(v_r.x, v_r.y, rho);
        // Jacobian of v_r (body) in δv, δθ and δw: the body-velocity model at v̂_r,n.
        let air = crate::ins::mechanization::NavState {
            v_ned: nav.v_ned - wind_n,
            ..nav
        };
        let hv = body_velocity::jacobian(&air);
        let mut h = Hmat::<2>::zeros();
        for i in 0..2 {
            let mut row = hv.row(i) * d[i];
            for k in 0..2 {
                row[WIND + k] = -c_bn[(i, k)] * d[i];
            }
            h.row_mut(i).copy_from(&row);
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

    fn on_imu_step(&mut self, core: &mut FilterCore, t_us: u64) {
        if !self.cfg.enabled()
            || core.vehicle() != VehicleClass::Multirotor
            || core.kind() != FilterKind::Eskf
            || !self.update_airborne(core.nominal().nav.h_m)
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

    fn status(&self, _aid: &mut [AidStatus; 10]) {}

    fn on_unaligned(&mut self) {
        self.window = None;
        self.ground_h_m = None;
        self.airborne = false;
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
