//! The WGS-84 earth: radii of curvature, normal gravity, earth rate and transport rate in NED.
//! Constants from NIMA TR8350.2 (*Department of Defense World Geodetic System 1984*, 3rd ed.).

use nalgebra::Vector3;

/// Semi-major axis, m.
pub const A: f64 = 6_378_137.0;
/// Flattening.
pub const F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared e² = f (2 − f).
pub const E2: f64 = F * (2.0 - F);
/// Earth rotation rate, rad/s.
pub const OMEGA_IE: f64 = 7.292_115e-5;
/// Normal gravity at the equator, m/s² (TR8350.2 Table 3.4).
const GAMMA_E: f64 = 9.780_325_335_9;
/// Somigliana constant k = (b γ_p)/(a γ_e) − 1.
const SOMIGLIANA_K: f64 = 0.001_931_852_652_41;
/// m = ω² a² b / GM.
const M_RATIO: f64 = 0.003_449_786_506_84;

/// The latitude-dependent WGS-84 quantities at one geodetic latitude, from a single sin/cos
/// (the mechanization needs all of them at every IMU step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Local {
    pub sin_lat: f64,
    pub cos_lat: f64,
    /// Meridian (north) and prime-vertical (east) radii of curvature, m.
    pub r_n: f64,
    pub r_e: f64,
}

impl Local {
    /// Radii of curvature at geodetic latitude (Groves, *Principles of GNSS, Inertial, and
    /// Multisensor Integrated Navigation Systems*, 2nd ed., eqs. 2.105–2.106):
    /// R_E = a / √(1 − e² sin²φ), R_N = a (1 − e²) / (1 − e² sin²φ)^(3/2).
    pub fn at(lat_rad: f64) -> Self {
        let (sin_lat, cos_lat) = lat_rad.sin_cos();
        let d = 1.0 - E2 * sin_lat * sin_lat;
        let sd = d.sqrt();
        Self {
            sin_lat,
            cos_lat,
            r_n: A * (1.0 - E2) / (d * sd),
            r_e: A / sd,
        }
    }

    /// Normal gravity magnitude (m/s², positive down) at height `h_m` above the ellipsoid:
    /// Somigliana's formula with the second-order free-air correction (TR8350.2 eqs. 4-1, 4-3).
    pub fn normal_gravity(&self, h_m: f64) -> f64 {
        let s2 = self.sin_lat * self.sin_lat;
        let g0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / (1.0 - E2 * s2).sqrt();
        g0 * (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h_m + 3.0 * h_m * h_m / (A * A))
    }

    /// Earth rate resolved in NED, rad/s: ω_ie^n = Ω (cos φ, 0, −sin φ) (Groves eq. 5.41).
    pub fn earth_rate_ned(&self) -> Vector3<f64> {
        Vector3::new(OMEGA_IE * self.cos_lat, 0.0, -OMEGA_IE * self.sin_lat)
    }

    /// Transport rate of the NED frame over the ellipsoid, rad/s:
    /// ω_en^n = (v_E/(R_E+h), −v_N/(R_N+h), −v_E tan φ/(R_E+h)) (Groves eq. 5.44).
    pub fn transport_rate_ned(&self, h_m: f64, v_ned: &Vector3<f64>) -> Vector3<f64> {
        let tan_lat = self.sin_lat / self.cos_lat;
        Vector3::new(
            v_ned.y / (self.r_e + h_m),
            -v_ned.x / (self.r_n + h_m),
            -v_ned.y * tan_lat / (self.r_e + h_m),
        )
    }

    /// Metres per radian of latitude and longitude at height `h_m`:
    /// dN = (R_N+h) dφ, dE = (R_E+h) cos φ dλ.
    pub fn metres_per_radian(&self, h_m: f64) -> (f64, f64) {
        (self.r_n + h_m, (self.r_e + h_m) * self.cos_lat)
    }
}

/// Meridian (north) and prime-vertical (east) radii of curvature at geodetic latitude, m.
pub fn radii(lat_rad: f64) -> (f64, f64) {
    let l = Local::at(lat_rad);
    (l.r_n, l.r_e)
}

/// Normal gravity magnitude (m/s², positive down) at geodetic latitude and ellipsoid height.
pub fn normal_gravity(lat_rad: f64, h_m: f64) -> f64 {
    Local::at(lat_rad).normal_gravity(h_m)
}

/// Gravity vector in NED, m/s² (plumb-bob direction taken as the ellipsoid normal).
pub fn gravity_ned(lat_rad: f64, h_m: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, normal_gravity(lat_rad, h_m))
}

/// Earth rate resolved in NED, rad/s (see [`Local::earth_rate_ned`]).
pub fn earth_rate_ned(lat_rad: f64) -> Vector3<f64> {
    Local::at(lat_rad).earth_rate_ned()
}

/// Transport rate of the NED frame, rad/s (see [`Local::transport_rate_ned`]).
pub fn transport_rate_ned(lat_rad: f64, h_m: f64, v_ned: &Vector3<f64>) -> Vector3<f64> {
    Local::at(lat_rad).transport_rate_ned(h_m, v_ned)
}

/// Metres per radian of latitude and longitude at a position (see [`Local::metres_per_radian`]).
pub fn metres_per_radian(lat_rad: f64, h_m: f64) -> (f64, f64) {
    Local::at(lat_rad).metres_per_radian(h_m)
}

/// NED offset (m) of (lat, lon, h) from an origin, on the local tangent plane at the origin
/// (small-offset approximation, adequate to centimetres within a few km).
pub fn ned_offset(origin: (f64, f64, f64), lat_rad: f64, lon_rad: f64, h_m: f64) -> Vector3<f64> {
    let (mn, me) = metres_per_radian(origin.0, origin.2);
    Vector3::new(
        (lat_rad - origin.0) * mn,
        (lon_rad - origin.1) * me,
        -(h_m - origin.2),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_matches_published_values() {
        // TR8350.2: γ_e = 9.7803253359 at the equator, γ_p = 9.8321849378 at the poles.
        assert!((normal_gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
        assert!((normal_gravity(std::f64::consts::FRAC_PI_2, 0.0) - 9.832_184_937_8).abs() < 1e-8);
        // Free-air gradient ≈ −3.086e-6 s⁻² at mid latitudes.
        let grad = normal_gravity(0.78, 1000.0) - normal_gravity(0.78, 0.0);
        assert!((grad / 1000.0 + 3.086e-6).abs() < 0.01e-6, "{grad}");
    }

    #[test]
    fn radii_at_equator_and_pole() {
        let (rn, re) = radii(0.0);
        assert!((re - A).abs() < 1e-6);
        assert!((rn - A * (1.0 - E2)).abs() < 1e-6);
        let (rn, re) = radii(std::f64::consts::FRAC_PI_2);
        assert!((rn - re).abs() < 1e-6);
    }
}
