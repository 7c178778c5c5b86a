//! The WGS-84 earth as the simulator needs it: radii of curvature, normal gravity, earth rate,
//! transport rate. Constants: NIMA TR8350.2 (*World Geodetic System 1984*, 3rd ed.), equations
//! from Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*,
//! 2nd ed. (cited per function). This crate cannot use `mavins::ins::earth` (mavins depends on
//! us), so the same published formulas are written out here.

use nalgebra::Vector3;

/// Semi-major axis a, m.
pub const SEMI_MAJOR_M: f64 = 6_378_137.0;
/// Flattening f.
pub const FLATTENING: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared e² = f (2 − f).
pub const ECC2: f64 = FLATTENING * (2.0 - FLATTENING);
/// Earth rotation rate Ω, rad/s.
pub const EARTH_RATE_RPS: f64 = 7.292_115e-5;
/// Standard gravity, m/s² (the unit behind "milli-g" in RAW_IMU).
pub const STANDARD_GRAVITY: f64 = 9.806_65;
/// Normal gravity on the equator γ_e, m/s² (TR8350.2 table 3.4).
const GAMMA_EQUATOR: f64 = 9.780_325_335_9;
/// Somigliana's constant k = b γ_p / (a γ_e) − 1 (TR8350.2 eq. 4-1).
const SOMIGLIANA_K: f64 = 0.001_931_852_652_41;
/// m = Ω² a² b / GM (TR8350.2 table 3.4).
const GEODETIC_M: f64 = 0.003_449_786_506_84;

/// Meridian radius R_N and transverse radius R_E at geodetic latitude `lat_rad`, m
/// (Groves eqs. 2.105, 2.106).
pub fn radii_of_curvature(lat_rad: f64) -> (f64, f64) {
    let d = 1.0 - ECC2 * lat_rad.sin().powi(2);
    let r_e = SEMI_MAJOR_M / d.sqrt();
    (SEMI_MAJOR_M * (1.0 - ECC2) / (d * d.sqrt()), r_e)
}

/// Normal gravity magnitude, m/s² (down), at latitude `lat_rad` and height `h_m` above the
/// ellipsoid: Somigliana's closed formula plus the second-order free-air term
/// (TR8350.2 eqs. 4-1 and 4-3; Groves eqs. 2.134, 2.139). It contains the centrifugal
/// acceleration of the earth's rotation, so it is the `g` of the NED velocity equation.
/// The ~1e-8 m/s² north component above the ellipsoid is neglected.
pub fn normal_gravity(lat_rad: f64, h_m: f64) -> f64 {
    let s2 = lat_rad.sin().powi(2);
    let g0 = GAMMA_EQUATOR * (1.0 + SOMIGLIANA_K * s2) / (1.0 - ECC2 * s2).sqrt();
    let a = SEMI_MAJOR_M;
    g0 * (1.0 - 2.0 / a * (1.0 + FLATTENING + GEODETIC_M - 2.0 * FLATTENING * s2) * h_m
        + 3.0 * h_m * h_m / (a * a))
}

/// Gravity vector in NED, m/s².
pub fn gravity_ned(lat_rad: f64, h_m: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, normal_gravity(lat_rad, h_m))
}

/// Earth rate resolved in NED, rad/s: ω_ie^n = Ω (cos L, 0, −sin L) (Groves eq. 5.41).
pub fn earth_rate_ned(lat_rad: f64) -> Vector3<f64> {
    Vector3::new(
        EARTH_RATE_RPS * lat_rad.cos(),
        0.0,
        -EARTH_RATE_RPS * lat_rad.sin(),
    )
}

/// Transport rate (rotation of NED over the ellipsoid), rad/s:
/// ω_en^n = (v_E/(R_E+h), −v_N/(R_N+h), −v_E tan L/(R_E+h)) (Groves eq. 5.44).
pub fn transport_rate_ned(lat_rad: f64, h_m: f64, v_ned: &Vector3<f64>) -> Vector3<f64> {
    let (r_n, r_e) = radii_of_curvature(lat_rad);
    Vector3::new(
        v_ned.y / (r_e + h_m),
        -v_ned.x / (r_n + h_m),
        -v_ned.y * lat_rad.tan() / (r_e + h_m),
    )
}

/// Geodetic position rates (dL/dt, dλ/dt, dh/dt) in rad/s, rad/s, m/s from NED velocity
/// (Groves eq. 5.56, curvilinear position kinematics).
pub fn position_rates(lat_rad: f64, h_m: f64, v_ned: &Vector3<f64>) -> Vector3<f64> {
    let (r_n, r_e) = radii_of_curvature(lat_rad);
    Vector3::new(
        v_ned.x / (r_n + h_m),
        v_ned.y / ((r_e + h_m) * lat_rad.cos()),
        -v_ned.z,
    )
}

/// Metres per radian of latitude and of longitude at (lat, h): dN = (R_N+h) dL,
/// dE = (R_E+h) cos L dλ (Groves eq. 2.119).
pub fn metres_per_radian(lat_rad: f64, h_m: f64) -> (f64, f64) {
    let (r_n, r_e) = radii_of_curvature(lat_rad);
    (r_n + h_m, (r_e + h_m) * lat_rad.cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gravity_matches_tr8350_equator_and_pole() {
        // TR8350.2 table 3.4: γ_e = 9.7803253359, γ_p = 9.8321849378 m/s².
        assert!((normal_gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
        let pole = normal_gravity(std::f64::consts::FRAC_PI_2, 0.0);
        assert!((pole - 9.832_184_937_8).abs() < 1e-8, "{pole}");
        // Free-air gradient ≈ −3.086e-6 s⁻² near mid-latitudes.
        let grad = normal_gravity(0.6, 1000.0) - normal_gravity(0.6, 0.0);
        assert!((grad / 1000.0 + 3.086e-6).abs() < 0.01e-6, "{grad}");
    }

    #[test]
    fn radii_match_published_equator_values() {
        let (r_n, r_e) = radii_of_curvature(0.0);
        // At the equator R_E = a and R_N = a (1 − e²) = b²/a = 6 335 439.327 m.
        assert!((r_e - SEMI_MAJOR_M).abs() < 1e-6);
        assert!((r_n - 6_335_439.327).abs() < 1e-3, "{r_n}");
    }
}
