//! Whether the vehicle is airborne, for the air-data aids (drag.rs, sideslip.rs): more than
//! `LIFT_OFF_M` above the lowest height since alignment, until it is back within `TOUCH_DOWN_M`.
//! On the ground the skids or wheels, not the air, hold the vehicle; the heights are where skids
//! and ground effect are left behind (the simulator's air model, mavins-sitl air.rs, ramps
//! ground contact out over the first 2 m). Without the autopilot's armed/landed state this is
//! what the estimator can tell by itself (EKF3 and EKF2 take it from the vehicle's land detector).

/// Height above the lowest height since alignment from which the vehicle is airborne, m.
pub(crate) const LIFT_OFF_M: f64 = 2.0;
/// Height under which it is on the ground again, m.
const TOUCH_DOWN_M: f64 = 1.0;

#[derive(Debug, Clone, Default)]
pub(crate) struct Airborne {
    /// Lowest height since alignment while on the ground (MSL, m).
    ground_h_m: Option<f64>,
    airborne: bool,
}

impl Airborne {
    /// Whether the vehicle is airborne at height `h_m` (MSL, m); tracks the ground height.
    pub(crate) fn update(&mut self, h_m: f64) -> bool {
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

    /// Forget the ground (a new alignment).
    pub(crate) fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lift_off_and_touch_down_with_hysteresis() {
        let mut a = Airborne::default();
        assert!(!a.update(100.0));
        assert!(!a.update(99.5)); // the ground is the lowest point
        assert!(!a.update(101.4));
        assert!(a.update(101.6));
        assert!(a.update(100.6)); // still above the touch-down height
        assert!(!a.update(100.4));
        a.reset();
        assert!(!a.update(200.0));
    }
}
