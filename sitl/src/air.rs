//! The air the vehicle flies through: the [`WindField`], the multirotor drag model of the
//! specific force, the air density, and how airborne the vehicle is (on the ground the wheels or
//! skids, not the air, hold it).
//!
//! Drag (multirotor, body FRD, m/s², per body axis i ∈ {x, y}; ArduPilot EKF3
//! `NavEKF3_core::FuseDragForces`, AP_NavEKF3_AirDataFusion.cpp, the model EKF3 fuses with
//! `EK3_DRAG_BCOEF_X/Y` and `EK3_DRAG_MCOEF`; PX4 EKF2 `EKF2_BCOEF_X/Y`, `EKF2_MCOEF` is the same):
//!
//!   f_drag,i = −(ρ / (2 B_i)) v_i |v_i| − M (ρ/ρ₀) v_i,
//!
//! v = C_n^b (v_ned − w_ned) the velocity relative to the air in body axes (m/s), B_i the
//! ballistic coefficient (kg/m², bluff-body drag ∝ v²), M the rotor momentum-drag coefficient
//! (1/s, ∝ v; EKF3 scales it by the density ratio ρ/ρ₀ = 1/EAS2TAS²). No drag along body z: the
//! thrust (which the controller sets) absorbs it. The accelerometer measures the drag, because
//! the thrust is along body z only.

use nalgebra::Vector3;

use crate::atmosphere;
use crate::wind::{WindConfig, WindField};

/// Multirotor drag coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragModel {
    /// Ballistic coefficient along body x, kg/m² (EK3_DRAG_BCOEF_X); 0 = no bluff-body term.
    pub bcoef_x: f64,
    /// Ballistic coefficient along body y, kg/m² (EK3_DRAG_BCOEF_Y); 0 = no bluff-body term.
    pub bcoef_y: f64,
    /// Rotor momentum-drag coefficient, 1/s (EK3_DRAG_MCOEF).
    pub mcoef: f64,
}

impl Default for DragModel {
    /// The values ArduPilot's own autotest uses for its SITL quadcopter (Tools/autotest/
    /// arducopter.py, replay of wind and airspeed: "the suggested values printed out by sitl"):
    /// EK3_DRAG_BCOEF_X = EK3_DRAG_BCOEF_Y = 17.209 kg/m², EK3_DRAG_MCOEF = 0.209 1/s. At 7 m/s
    /// relative to the air that is ≈ 1.6 + 1.4 m/s² of drag.
    fn default() -> Self {
        Self {
            bcoef_x: 17.209,
            bcoef_y: 17.209,
            mcoef: 0.209,
        }
    }
}

impl DragModel {
    pub fn is_valid(&self) -> bool {
        [self.bcoef_x, self.bcoef_y, self.mcoef]
            .iter()
            .all(|c| c.is_finite() && *c >= 0.0)
    }

    /// Drag specific force, body FRD, m/s² (z = 0), for the air-relative velocity `v_rel_body`
    /// (body FRD, m/s) in air of density `rho` (kg/m³). Formula in the module comment.
    pub fn specific_force_body(&self, v_rel_body: &Vector3<f64>, rho: f64) -> Vector3<f64> {
        let axis = |v: f64, b: f64| {
            let bluff = if b > 0.0 {
                rho / (2.0 * b) * v * v.abs()
            } else {
                0.0
            };
            -bluff - self.mcoef * (rho / atmosphere::SEA_LEVEL_DENSITY) * v
        };
        Vector3::new(
            axis(v_rel_body.x, self.bcoef_x),
            axis(v_rel_body.y, self.bcoef_y),
            0.0,
        )
    }
}

/// Height above the ground below which the ground holds the vehicle, m (a margin far above the
/// truth's numerical height error at rest, ~1e-9 m, so that a vehicle at rest never counts as
/// flying and a plane at rest never weathervanes).
pub const GROUND_CONTACT_HEIGHT_M: f64 = 0.1;
/// Height above the ground from which the vehicle is fully airborne, m (skids and wheels leave
/// the ground within the first metres; a smooth C⁴ ramp in between so that the attitude truth
/// keeps continuous body rates).
pub const LIFT_OFF_HEIGHT_M: f64 = 2.0;

/// Wind, drag and air density of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct AirModel {
    pub wind: WindField,
    /// Multirotor drag (ignored for planes, whose attitude already balances their forces).
    pub drag: Option<DragModel>,
    /// Air density, kg/m³: the ISA value at the home altitude (the ≤ 60 m climbs of the built-in
    /// flights change it by < 0.6 %).
    pub density_kg_m3: f64,
}

impl AirModel {
    /// Air at home altitude `home_alt_msl_m`, gusts drawn from `seed`.
    pub fn new(wind: WindConfig, drag: Option<DragModel>, home_alt_msl_m: f64, seed: u64) -> Self {
        Self {
            wind: WindField::new(wind, seed),
            drag,
            density_kg_m3: atmosphere::density_kg_m3(home_alt_msl_m),
        }
    }

    /// 0 up to [`GROUND_CONTACT_HEIGHT_M`], 1 from [`LIFT_OFF_HEIGHT_M`] up, smooth in between.
    pub fn airborne(height_above_ground_m: f64) -> f64 {
        let span = LIFT_OFF_HEIGHT_M - GROUND_CONTACT_HEIGHT_M;
        let ramp = crate::smooth::Ramp::new(GROUND_CONTACT_HEIGHT_M, span, span / 2.0);
        ramp.at(height_above_ground_m).p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drag_opposes_the_air_relative_velocity() {
        let d = DragModel::default();
        let rho = atmosphere::SEA_LEVEL_DENSITY;
        let f = d.specific_force_body(&Vector3::new(7.0, -3.0, 2.0), rho);
        // x: −1.225/(2·17.209)·49 − 0.209·7 = −1.7440 − 1.463.
        assert!((f.x - (-1.225 / (2.0 * 17.209) * 49.0 - 0.209 * 7.0)).abs() < 1e-3);
        assert!(f.y > 0.0 && f.z == 0.0);
        assert_eq!(
            d.specific_force_body(&Vector3::zeros(), rho),
            Vector3::zeros()
        );
    }

    #[test]
    fn airborne_ramps_from_ground_to_lift_off_height() {
        assert_eq!(AirModel::airborne(-0.1), 0.0);
        assert_eq!(AirModel::airborne(0.05), 0.0);
        let mid = (GROUND_CONTACT_HEIGHT_M + LIFT_OFF_HEIGHT_M) / 2.0;
        assert!((AirModel::airborne(mid) - 0.5).abs() < 1e-9);
        assert_eq!(AirModel::airborne(LIFT_OFF_HEIGHT_M + 1.0), 1.0);
    }
}
