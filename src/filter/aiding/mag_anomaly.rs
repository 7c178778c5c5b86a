//! The magnetic-anomaly check: the compass field against the World Magnetic Model at the
//! origin, in strength and inclination (PX4 EKF2's EKF2_MAG_CHECK, bits 0 and 1). Near steel,
//! power lines or a motor the measured field is no longer the earth's, and its heading would
//! pull the yaw: such samples are refused while the check fails.
//!
//! Tolerances are EKF2's defaults: EKF2_MAG_CHK_STR = 0.2 gauss on the total intensity,
//! EKF2_MAG_CHK_INC = 20° on the inclination (angle of the field below the horizontal, NED).

use crate::ins::wmm::MagField;
use nalgebra::Vector3;

/// What the check found for one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Anomaly {
    /// Strength and inclination agree with the model (or there is no model to compare).
    None,
    /// |‖m‖ − F| exceeds the strength tolerance (the difference, gauss).
    Strength(f64),
    /// |I − I_wmm| exceeds the inclination tolerance (the difference, rad).
    Inclination(f64),
}

/// The expected field and the tolerances.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AnomalyCheck {
    intensity_gauss: f64,
    inclination_rad: f64,
    strength_tol_gauss: f64,
    inclination_tol_rad: f64,
}

impl AnomalyCheck {
    /// Against `wmm`; a tolerance ≤ 0 turns that half of the check off.
    pub(crate) fn new(wmm: &MagField, strength_tol_gauss: f64, inclination_tol_deg: f64) -> Self {
        Self {
            intensity_gauss: wmm.intensity_gauss,
            inclination_rad: wmm.inclination_rad,
            strength_tol_gauss,
            inclination_tol_rad: inclination_tol_deg.to_radians(),
        }
    }

    /// Check the field `m_n` (NED, gauss: the corrected body field rotated with the estimated
    /// attitude; its norm is the body field's).
    pub(crate) fn check(&self, m_n: &Vector3<f64>) -> Anomaly {
        let d_strength = m_n.norm() - self.intensity_gauss;
        if self.strength_tol_gauss > 0.0 && d_strength.abs() > self.strength_tol_gauss {
            return Anomaly::Strength(d_strength);
        }
        let incl = m_n.z.atan2(m_n.x.hypot(m_n.y));
        let d_incl = incl - self.inclination_rad;
        if self.inclination_tol_rad > 0.0 && d_incl.abs() > self.inclination_tol_rad {
            return Anomaly::Inclination(d_incl);
        }
        Anomaly::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Canberra's field from the WMM: the earth's field passes, a disturbed one does not.
    #[test]
    fn strength_and_inclination_against_the_model() {
        let wmm = crate::ins::wmm::field(-0.6172, 2.6035, 600.0, 2026.5).expect("model");
        let c = AnomalyCheck::new(&wmm, 0.2, 20.0);
        assert_eq!(c.check(&wmm.ned_gauss), Anomaly::None);
        // 10 % stronger: within 0.2 G.
        assert_eq!(c.check(&(wmm.ned_gauss * 1.1)), Anomaly::None);
        // Twice as strong (a magnet nearby).
        assert!(matches!(c.check(&(wmm.ned_gauss * 2.0)), Anomaly::Strength(d) if d > 0.2));
        // Same strength, turned 30° towards the horizontal.
        let h = wmm.ned_gauss.xy().norm();
        let f = wmm.ned_gauss.norm();
        let i = wmm.inclination_rad;
        let tilted = i - 30f64.to_radians().copysign(i);
        let m = Vector3::new(f * tilted.cos(), 0.0, f * tilted.sin());
        assert!(h > 0.1);
        assert!(matches!(c.check(&m), Anomaly::Inclination(d) if d.abs() > 0.3));
        // Off: nothing is flagged.
        let off = AnomalyCheck::new(&wmm, 0.0, 0.0);
        assert_eq!(off.check(&(wmm.ned_gauss * 2.0)), Anomaly::None);
    }
}
