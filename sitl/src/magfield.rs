//! The earth's magnetic field at the flying site, a constant NED vector for the small area a
//! scenario covers.

use nalgebra::Vector3;

/// Total intensity, declination (east of true north positive) and inclination (down positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagneticField {
    pub intensity_gauss: f64,
    pub declination_deg: f64,
    pub inclination_deg: f64,
}

impl Default for MagneticField {
    /// CMAC as ArduPilot's SITL models it, measured from `static.tlog` (RAW_IMU mag rotated to NED
    /// by the SIM_STATE attitude, 36 031 samples): B = (0.2320, 0.0521, −0.5277) G, |B| = 0.5788 G,
    /// declination +12.65°, inclination −65.75°.
    fn default() -> Self {
        Self {
            intensity_gauss: 0.5788,
            declination_deg: 12.65,
            inclination_deg: -65.75,
        }
    }
}

impl MagneticField {
    /// B^n = |B| (cos I cos D, cos I sin D, sin I), gauss.
    pub fn ned_gauss(&self) -> Vector3<f64> {
        let (si, ci) = self.inclination_deg.to_radians().sin_cos();
        let (sd, cd) = self.declination_deg.to_radians().sin_cos();
        Vector3::new(ci * cd, ci * sd, si) * self.intensity_gauss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_reproduces_the_measured_cmac_vector() {
        let b = MagneticField::default().ned_gauss();
        assert!(
            (b - Vector3::new(0.2320, 0.0521, -0.5277)).norm() < 1e-3,
            "{b}"
        );
    }
}
