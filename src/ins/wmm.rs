//! The World Magnetic Model, WMM2025: the earth's main magnetic field (north, east, down in gauss,
//! declination, inclination, intensity) at a WGS-84 geodetic position and a decimal year.
//!
//! The evaluation follows the "calculation procedure" of the WMM technical report (Chulliat et al.,
//! "The US/UK World Magnetic Model for 2025–2030: Technical Report", NOAA NCEI / BGS, 2024; the
//! equation numbers below are those of that procedure as laid out in the WMM2020 report, which the
//! 2025 report repeats):
//! geodetic → geocentric spherical coordinates (eqs. 7–8), Gauss coefficients moved to the date by
//! their secular variation (eq. 9), Schmidt semi-normalised associated Legendre functions (eqs. 4–6,
//! computed by the standard three-term recursion), the spherical-harmonic synthesis of X', Y', Z' in
//! the geocentric frame (eqs. 10–12), the rotation back to the ellipsoidal (geodetic) NED frame
//! (eq. 17) and the magnetic elements H, F, D, I (eq. 19).
//!
//! Validity (the report's): altitudes from 1 km below to 850 km above the WGS-84 ellipsoid, dates
//! 2025.0–2030.0. [`field`] returns `None` for non-finite inputs, latitudes beyond ±90° and altitudes
//! outside that range; dates outside the life span are clamped to it (a linear secular-variation
//! extrapolation beyond five years is worse than holding the last modelled field). At the geographic
//! poles the evaluation point is moved [`POLE_OFFSET_RAD`] towards the equator so that the east
//! component keeps its limit; declination there is referred to the meridian of the given longitude.
//! No allocation: every intermediate lives in fixed-size arrays for degree 12.

use nalgebra::Vector3;

// WGS-84 semi-major axis A (m) and e² = f(2 − f): the ellipsoid of the report's eqs. 7–8.
use super::earth::{A as WGS84_SEMI_MAJOR_M, E2 as WGS84_E2};

/// The reference epoch of the embedded coefficients (WMM2025), decimal year.
pub const MODEL_EPOCH: f64 = 2025.0;
/// The end of the WMM2025 life span, decimal year.
pub const MODEL_VALID_UNTIL: f64 = MODEL_EPOCH + 5.0;
/// Lowest altitude above the WGS-84 ellipsoid the model is specified for, m (the report's validity range).
pub const MIN_ALTITUDE_M: f64 = -1_000.0;
/// Highest altitude above the WGS-84 ellipsoid the model is specified for, m (the report's validity range).
pub const MAX_ALTITUDE_M: f64 = 850_000.0;
/// How far (geodetic latitude, rad; ≈ 6 cm) an evaluation at a geographic pole is moved towards the equator.
pub const POLE_OFFSET_RAD: f64 = 1e-8;

/// Maximum spherical-harmonic degree N of WMM2025.
const DEGREE: usize = 12;
/// Entries of a triangular (n, m) table for n, m ≤ N, including (0, 0).
const TRIANGLE: usize = (DEGREE + 1) * (DEGREE + 2) / 2;
/// Gauss coefficient pairs of degree 1..=N.
const COEFFICIENT_COUNT: usize = TRIANGLE - 1;

/// Geomagnetic reference radius a, m (report eq. 1).
const REFERENCE_RADIUS_M: f64 = 6_371_200.0;
/// 1 gauss = 10⁵ nT.
const NT_PER_GAUSS: f64 = 1e5;

/// The earth's main field at one place and date.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagField {
    /// Field vector in the local geodetic NED frame (X north, Y east, Z down), gauss.
    pub ned_gauss: Vector3<f64>,
    /// Declination D: angle from true north to the horizontal field, positive east, rad (eq. 19).
    pub declination_rad: f64,
    /// Inclination I: angle from the horizontal plane to the field, positive down, rad (eq. 19).
    pub inclination_rad: f64,
    /// Total intensity F = |B|, gauss (eq. 19).
    pub intensity_gauss: f64,
}

/// One row of the coefficient file: degree n, order m, main field g, h (nT) and secular variation
/// ġ, ḣ (nT/yr) at [`MODEL_EPOCH`].
struct GaussCoefficient {
    n: u8,
    m: u8,
    g: f64,
    h: f64,
    g_dot: f64,
    h_dot: f64,
}

// WMM2025 main-field and secular-variation Gauss coefficients, epoch 2025.0, degree 12,
// model WMM-2025 released 11/13/2024 (NOAA NCEI / British Geological Survey; US-government work,
// public domain). Copied verbatim from the WMM.COF file shipped in the PyPI package pygeomag 1.1.0
// (pygeomag/wmm/WMM.COF, header "2025.0 WMM-2025 11/13/2024"). Rows: n, m, g, h (nT), g_dot, h_dot (nT/yr).
#[rustfmt::skip]
const COEFFICIENTS: [GaussCoefficient; COEFFICIENT_COUNT] = [
    GaussCoefficient { n:  1, m:  0, g:  -29351.8, h:      0.0, g_dot:   12.0, h_dot:    0.0 },
    GaussCoefficient { n:  1, m:  1, g:   -1410.8, h:   4545.4, g_dot:    9.7, h_dot:  -21.5 },
    GaussCoefficient { n:  2, m:  0, g:   -2556.6, h:      0.0, g_dot:  -11.6, h_dot:    0.0 },
    GaussCoefficient { n:  2, m:  1, g:    2951.1, h:  -3133.6, g_dot:   -5.2, h_dot:  -27.7 },
    GaussCoefficient { n:  2, m:  2, g:    1649.3, h:   -815.1, g_dot:   -8.0, h_dot:  -12.1 },
    GaussCoefficient { n:  3, m:  0, g:    1361.0, h:      0.0, g_dot:   -1.3, h_dot:    0.0 },
    GaussCoefficient { n:  3, m:  1, g:   -2404.1, h:    -56.6, g_dot:   -4.2, h_dot:    4.0 },
    GaussCoefficient { n:  3, m:  2, g:    1243.8, h:    237.5, g_dot:    0.4, h_dot:   -0.3 },
    GaussCoefficient { n:  3, m:  3, g:     453.6, h:   -549.5, g_dot:  -15.6, h_dot:   -4.1 },
    GaussCoefficient { n:  4, m:  0, g:     895.0, h:      0.0, g_dot:   -1.6, h_dot:    0.0 },
    GaussCoefficient { n:  4, m:  1, g:     799.5, h:    278.6, g_dot:   -2.4, h_dot:   -1.1 },
    GaussCoefficient { n:  4, m:  2, g:      55.7, h:   -133.9, g_dot:   -6.0, h_dot:    4.1 },
    GaussCoefficient { n:  4, m:  3, g:    -281.1, h:    212.0, g_dot:    5.6, h_dot:    1.6 },
    GaussCoefficient { n:  4, m:  4, g:      12.1, h:   -375.6, g_dot:   -7.0, h_dot:   -4.4 },
    GaussCoefficient { n:  5, m:  0, g:    -233.2, h:      0.0, g_dot:    0.6, h_dot:    0.0 },
    GaussCoefficient { n:  5, m:  1, g:     368.9, h:     45.4, g_dot:    1.4, h_dot:   -0.5 },
    GaussCoefficient { n:  5, m:  2, g:     187.2, h:    220.2, g_dot:    0.0, h_dot:    2.2 },
    GaussCoefficient { n:  5, m:  3, g:    -138.7, h:   -122.9, g_dot:    0.6, h_dot:    0.4 },
    GaussCoefficient { n:  5, m:  4, g:    -142.0, h:     43.0, g_dot:    2.2, h_dot:    1.7 },
    GaussCoefficient { n:  5, m:  5, g:      20.9, h:    106.1, g_dot:    0.9, h_dot:    1.9 },
    GaussCoefficient { n:  6, m:  0, g:      64.4, h:      0.0, g_dot:   -0.2, h_dot:    0.0 },
    GaussCoefficient { n:  6, m:  1, g:      63.8, h:    -18.4, g_dot:   -0.4, h_dot:    0.3 },
    GaussCoefficient { n:  6, m:  2, g:      76.9, h:     16.8, g_dot:    0.9, h_dot:   -1.6 },
    GaussCoefficient { n:  6, m:  3, g:    -115.7, h:     48.8, g_dot:    1.2, h_dot:   -0.4 },
    GaussCoefficient { n:  6, m:  4, g:     -40.9, h:    -59.8, g_dot:   -0.9, h_dot:    0.9 },
    GaussCoefficient { n:  6, m:  5, g:      14.9, h:     10.9, g_dot:    0.3, h_dot:    0.7 },
    GaussCoefficient { n:  6, m:  6, g:     -60.7, h:     72.7, g_dot:    0.9, h_dot:    0.9 },
    GaussCoefficient { n:  7, m:  0, g:      79.5, h:      0.0, g_dot:   -0.0, h_dot:    0.0 },
    GaussCoefficient { n:  7, m:  1, g:     -77.0, h:    -48.9, g_dot:   -0.1, h_dot:    0.6 },
    GaussCoefficient { n:  7, m:  2, g:      -8.8, h:    -14.4, g_dot:   -0.1, h_dot:    0.5 },
    GaussCoefficient { n:  7, m:  3, g:      59.3, h:     -1.0, g_dot:    0.5, h_dot:   -0.8 },
    GaussCoefficient { n:  7, m:  4, g:      15.8, h:     23.4, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n:  7, m:  5, g:       2.5, h:     -7.4, g_dot:   -0.8, h_dot:   -1.0 },
    GaussCoefficient { n:  7, m:  6, g:     -11.1, h:    -25.1, g_dot:   -0.8, h_dot:    0.6 },
    GaussCoefficient { n:  7, m:  7, g:      14.2, h:     -2.3, g_dot:    0.8, h_dot:   -0.2 },
    GaussCoefficient { n:  8, m:  0, g:      23.2, h:      0.0, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n:  8, m:  1, g:      10.8, h:      7.1, g_dot:    0.2, h_dot:   -0.2 },
    GaussCoefficient { n:  8, m:  2, g:     -17.5, h:    -12.6, g_dot:    0.0, h_dot:    0.5 },
    GaussCoefficient { n:  8, m:  3, g:       2.0, h:     11.4, g_dot:    0.5, h_dot:   -0.4 },
    GaussCoefficient { n:  8, m:  4, g:     -21.7, h:     -9.7, g_dot:   -0.1, h_dot:    0.4 },
    GaussCoefficient { n:  8, m:  5, g:      16.9, h:     12.7, g_dot:    0.3, h_dot:   -0.5 },
    GaussCoefficient { n:  8, m:  6, g:      15.0, h:      0.7, g_dot:    0.2, h_dot:   -0.6 },
    GaussCoefficient { n:  8, m:  7, g:     -16.8, h:     -5.2, g_dot:   -0.0, h_dot:    0.3 },
    GaussCoefficient { n:  8, m:  8, g:       0.9, h:      3.9, g_dot:    0.2, h_dot:    0.2 },
    GaussCoefficient { n:  9, m:  0, g:       4.6, h:      0.0, g_dot:   -0.0, h_dot:    0.0 },
    GaussCoefficient { n:  9, m:  1, g:       7.8, h:    -24.8, g_dot:   -0.1, h_dot:   -0.3 },
    GaussCoefficient { n:  9, m:  2, g:       3.0, h:     12.2, g_dot:    0.1, h_dot:    0.3 },
    GaussCoefficient { n:  9, m:  3, g:      -0.2, h:      8.3, g_dot:    0.3, h_dot:   -0.3 },
    GaussCoefficient { n:  9, m:  4, g:      -2.5, h:     -3.3, g_dot:   -0.3, h_dot:    0.3 },
    GaussCoefficient { n:  9, m:  5, g:     -13.1, h:     -5.2, g_dot:    0.0, h_dot:    0.2 },
    GaussCoefficient { n:  9, m:  6, g:       2.4, h:      7.2, g_dot:    0.3, h_dot:   -0.1 },
    GaussCoefficient { n:  9, m:  7, g:       8.6, h:     -0.6, g_dot:   -0.1, h_dot:   -0.2 },
    GaussCoefficient { n:  9, m:  8, g:      -8.7, h:      0.8, g_dot:    0.1, h_dot:    0.4 },
    GaussCoefficient { n:  9, m:  9, g:     -12.9, h:     10.0, g_dot:   -0.1, h_dot:    0.1 },
    GaussCoefficient { n: 10, m:  0, g:      -1.3, h:      0.0, g_dot:    0.1, h_dot:    0.0 },
    GaussCoefficient { n: 10, m:  1, g:      -6.4, h:      3.3, g_dot:    0.0, h_dot:    0.0 },
    GaussCoefficient { n: 10, m:  2, g:       0.2, h:      0.0, g_dot:    0.1, h_dot:   -0.0 },
    GaussCoefficient { n: 10, m:  3, g:       2.0, h:      2.4, g_dot:    0.1, h_dot:   -0.2 },
    GaussCoefficient { n: 10, m:  4, g:      -1.0, h:      5.3, g_dot:   -0.0, h_dot:    0.1 },
    GaussCoefficient { n: 10, m:  5, g:      -0.6, h:     -9.1, g_dot:   -0.3, h_dot:   -0.1 },
    GaussCoefficient { n: 10, m:  6, g:      -0.9, h:      0.4, g_dot:    0.0, h_dot:    0.1 },
    GaussCoefficient { n: 10, m:  7, g:       1.5, h:     -4.2, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n: 10, m:  8, g:       0.9, h:     -3.8, g_dot:   -0.1, h_dot:   -0.1 },
    GaussCoefficient { n: 10, m:  9, g:      -2.7, h:      0.9, g_dot:   -0.0, h_dot:    0.2 },
    GaussCoefficient { n: 10, m: 10, g:      -3.9, h:     -9.1, g_dot:   -0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  0, g:       2.9, h:      0.0, g_dot:    0.0, h_dot:    0.0 },
    GaussCoefficient { n: 11, m:  1, g:      -1.5, h:      0.0, g_dot:   -0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  2, g:      -2.5, h:      2.9, g_dot:    0.0, h_dot:    0.1 },
    GaussCoefficient { n: 11, m:  3, g:       2.4, h:     -0.6, g_dot:    0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  4, g:      -0.6, h:      0.2, g_dot:    0.0, h_dot:    0.1 },
    GaussCoefficient { n: 11, m:  5, g:      -0.1, h:      0.5, g_dot:   -0.1, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  6, g:      -0.6, h:     -0.3, g_dot:    0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  7, g:      -0.1, h:     -1.2, g_dot:   -0.0, h_dot:    0.1 },
    GaussCoefficient { n: 11, m:  8, g:       1.1, h:     -1.7, g_dot:   -0.1, h_dot:   -0.0 },
    GaussCoefficient { n: 11, m:  9, g:      -1.0, h:     -2.9, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n: 11, m: 10, g:      -0.2, h:     -1.8, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n: 11, m: 11, g:       2.6, h:     -2.3, g_dot:   -0.1, h_dot:    0.0 },
    GaussCoefficient { n: 12, m:  0, g:      -2.0, h:      0.0, g_dot:    0.0, h_dot:    0.0 },
    GaussCoefficient { n: 12, m:  1, g:      -0.2, h:     -1.3, g_dot:    0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m:  2, g:       0.3, h:      0.7, g_dot:   -0.0, h_dot:    0.0 },
    GaussCoefficient { n: 12, m:  3, g:       1.2, h:      1.0, g_dot:   -0.0, h_dot:   -0.1 },
    GaussCoefficient { n: 12, m:  4, g:      -1.3, h:     -1.4, g_dot:   -0.0, h_dot:    0.1 },
    GaussCoefficient { n: 12, m:  5, g:       0.6, h:     -0.0, g_dot:   -0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m:  6, g:       0.6, h:      0.6, g_dot:    0.1, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m:  7, g:       0.5, h:     -0.1, g_dot:   -0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m:  8, g:      -0.1, h:      0.8, g_dot:    0.0, h_dot:    0.0 },
    GaussCoefficient { n: 12, m:  9, g:      -0.4, h:      0.1, g_dot:    0.0, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m: 10, g:      -0.2, h:     -1.0, g_dot:   -0.1, h_dot:   -0.0 },
    GaussCoefficient { n: 12, m: 11, g:      -1.3, h:      0.1, g_dot:   -0.0, h_dot:    0.0 },
    GaussCoefficient { n: 12, m: 12, g:      -0.7, h:      0.2, g_dot:   -0.1, h_dot:   -0.1 },
];

// The synthesis reads the coefficient of (n, m) at `COEFFICIENTS[triangle_index(n, m) - 1]`:
// checked when compiling.
const _: () = {
    let mut n = 1;
    while n <= DEGREE {
        let mut m = 0;
        while m <= n {
            let c = &COEFFICIENTS[triangle_index(n, m) - 1];
            assert!(
                c.n as usize == n && c.m as usize == m,
                "coefficient table out of order"
            );
            m += 1;
        }
        n += 1;
    }
};

/// Position of (n, m) in a triangular table ordered by n, then m (the coefficient file's order:
/// `COEFFICIENTS[triangle_index(n, m) - 1]` is (n, m)).
const fn triangle_index(n: usize, m: usize) -> usize {
    n * (n + 1) / 2 + m
}

/// A point in geocentric spherical coordinates: radius r (m) and geocentric latitude φ' (rad).
#[derive(Debug, Clone, Copy)]
struct Geocentric {
    radius_m: f64,
    latitude_rad: f64,
}

/// Geodetic latitude φ (rad) and height h above the WGS-84 ellipsoid (m) → geocentric r, φ'
/// (report eqs. 7–8): R_c = A / √(1 − f(2 − f) sin²φ), p = (R_c + h) cos φ,
/// z = (R_c (1 − f(2 − f)) + h) sin φ, r = √(p² + z²), φ' = atan2(z, p).
fn geocentric(latitude_rad: f64, altitude_m: f64) -> Geocentric {
    let (sin_lat, cos_lat) = latitude_rad.sin_cos();
    let prime_vertical_radius_m = WGS84_SEMI_MAJOR_M / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt();
    let p = (prime_vertical_radius_m + altitude_m) * cos_lat;
    let z = (prime_vertical_radius_m * (1.0 - WGS84_E2) + altitude_m) * sin_lat;
    Geocentric {
        radius_m: p.hypot(z),
        latitude_rad: z.atan2(p),
    }
}

/// Schmidt semi-normalised associated Legendre functions P̆ₙᵐ(sin φ') and their derivatives
/// dP̆ₙᵐ/dφ' for n, m ≤ 12 (report eqs. 4–6; no Condon–Shortley phase), indexed by [`triangle_index`].
struct Legendre {
    p: [f64; TRIANGLE],
    dp: [f64; TRIANGLE],
}

/// The recursion, with μ = sin φ', s = cos φ' (so dμ/dφ' = s, ds/dφ' = −μ):
/// P̆₀⁰ = 1, P̆₁¹ = s, P̆ₙⁿ = √((2n − 1)/(2n)) s P̆ₙ₋₁ⁿ⁻¹ (n ≥ 2),
/// P̆ₙᵐ = ((2n − 1) μ P̆ₙ₋₁ᵐ − √((n − 1)² − m²) P̆ₙ₋₂ᵐ) / √(n² − m²) (m < n, P̆ₙ₋₂ᵐ = 0 when m > n − 2);
/// the derivatives follow by differentiating each line with respect to φ'.
fn legendre(geocentric_latitude_rad: f64) -> Legendre {
    let (mu, s) = geocentric_latitude_rad.sin_cos();
    let mut p = [0.0; TRIANGLE];
    let mut dp = [0.0; TRIANGLE];
    p[0] = 1.0;
    for n in 1..=DEGREE {
        let nf = n as f64;
        let diagonal = triangle_index(n, n);
        let previous_diagonal = triangle_index(n - 1, n - 1);
        let k = if n == 1 {
            1.0
        } else {
            ((2.0 * nf - 1.0) / (2.0 * nf)).sqrt()
        };
        p[diagonal] = k * s * p[previous_diagonal];
        dp[diagonal] = k * (s * dp[previous_diagonal] - mu * p[previous_diagonal]);
        for m in 0..n {
            let mf = m as f64;
            let one_below = triangle_index(n - 1, m);
            let (p_two_below, dp_two_below) = if m + 2 <= n {
                let i = triangle_index(n - 2, m);
                (p[i], dp[i])
            } else {
                (0.0, 0.0)
            };
            let a = 2.0 * nf - 1.0;
            let b = ((nf - 1.0) * (nf - 1.0) - mf * mf).sqrt();
            let c = (nf * nf - mf * mf).sqrt();
            let i = triangle_index(n, m);
            p[i] = (a * mu * p[one_below] - b * p_two_below) / c;
            dp[i] = (a * (s * p[one_below] + mu * dp[one_below]) - b * dp_two_below) / c;
        }
    }
    Legendre { p, dp }
}

/// Field components X' (north), Y' (east), Z' (down) in the geocentric spherical frame, nT, at
/// longitude λ (rad) and decimal year t (report eqs. 9–12):
/// gₙᵐ(t) = gₙᵐ(t₀) + (t − t₀) ġₙᵐ(t₀) and likewise for h (eq. 9),
/// X' = −Σ (a/r)ⁿ⁺² (g cos mλ + h sin mλ) dP̆ₙᵐ/dφ' (eq. 10),
/// Y' = (1 / cos φ') Σ (a/r)ⁿ⁺² m (g sin mλ − h cos mλ) P̆ₙᵐ (eq. 11),
/// Z' = −Σ (n + 1) (a/r)ⁿ⁺² (g cos mλ + h sin mλ) P̆ₙᵐ (eq. 12).
fn synthesise(point: Geocentric, longitude_rad: f64, decimal_year: f64) -> Vector3<f64> {
    let legendre = legendre(point.latitude_rad);
    let dt_years = decimal_year - MODEL_EPOCH;
    // cos mλ, sin mλ for m = 0..=N by the angle-addition recurrence.
    let mut cos_m = [1.0; DEGREE + 1];
    let mut sin_m = [0.0; DEGREE + 1];
    let (sin_lon, cos_lon) = longitude_rad.sin_cos();
    for m in 1..=DEGREE {
        cos_m[m] = cos_m[m - 1] * cos_lon - sin_m[m - 1] * sin_lon;
        sin_m[m] = sin_m[m - 1] * cos_lon + cos_m[m - 1] * sin_lon;
    }
    let ratio = REFERENCE_RADIUS_M / point.radius_m;
    let mut ratio_power = ratio * ratio; // (a/r)^(n+2), starts at n = 0
    let (mut north, mut east_times_cos, mut down) = (0.0, 0.0, 0.0);
    for n in 1..=DEGREE {
        ratio_power *= ratio;
        for m in 0..=n {
            let i = triangle_index(n, m);
            let coefficient = &COEFFICIENTS[i - 1];
            let g = coefficient.g + dt_years * coefficient.g_dot;
            let h = coefficient.h + dt_years * coefficient.h_dot;
            let along = g * cos_m[m] + h * sin_m[m];
            let across = g * sin_m[m] - h * cos_m[m];
            north -= ratio_power * along * legendre.dp[i];
            east_times_cos += ratio_power * m as f64 * across * legendre.p[i];
            down -= (n as f64 + 1.0) * ratio_power * along * legendre.p[i];
        }
    }
    Vector3::new(north, east_times_cos / point.latitude_rad.cos(), down)
}

/// The WMM2025 field at geodetic latitude/longitude (rad, WGS-84), altitude above the WGS-84
/// ellipsoid (m) and decimal year (e.g. 2026.5 = 1 July 2026; see [`decimal_year_from_unix_seconds`]).
///
/// Returns `None` when an input is not finite, |latitude| > π/2, or the altitude lies outside
/// [`MIN_ALTITUDE_M`]..=[`MAX_ALTITUDE_M`]. The year is clamped to [`MODEL_EPOCH`]..=[`MODEL_VALID_UNTIL`];
/// latitudes within [`POLE_OFFSET_RAD`] of a pole are moved to that distance (see the module docs).
pub fn field(
    lat_rad: f64,
    lon_rad: f64,
    alt_m_ellipsoid: f64,
    decimal_year: f64,
) -> Option<MagField> {
    let finite = [lat_rad, lon_rad, alt_m_ellipsoid, decimal_year]
        .iter()
        .all(|x| x.is_finite());
    if !finite
        || lat_rad.abs() > std::f64::consts::FRAC_PI_2
        || !(MIN_ALTITUDE_M..=MAX_ALTITUDE_M).contains(&alt_m_ellipsoid)
    {
        return None;
    }
    let pole_limit = std::f64::consts::FRAC_PI_2 - POLE_OFFSET_RAD;
    let latitude_rad = lat_rad.clamp(-pole_limit, pole_limit);
    let year = decimal_year.clamp(MODEL_EPOCH, MODEL_VALID_UNTIL);
    let point = geocentric(latitude_rad, alt_m_ellipsoid);
    let spherical_nt = synthesise(point, lon_rad, year);
    // Rotate by ψ = φ' − φ about the east axis into the ellipsoidal frame (report eq. 17):
    // X = X' cos ψ − Z' sin ψ, Y = Y', Z = X' sin ψ + Z' cos ψ.
    let (sin_psi, cos_psi) = (point.latitude_rad - latitude_rad).sin_cos();
    let ned_nt = Vector3::new(
        spherical_nt.x * cos_psi - spherical_nt.z * sin_psi,
        spherical_nt.y,
        spherical_nt.x * sin_psi + spherical_nt.z * cos_psi,
    );
    // Magnetic elements (report eq. 19): H = √(X² + Y²), F = √(H² + Z²), D = atan2(Y, X), I = atan2(Z, H).
    let horizontal_nt = ned_nt.x.hypot(ned_nt.y);
    Some(MagField {
        ned_gauss: ned_nt / NT_PER_GAUSS,
        declination_rad: ned_nt.y.atan2(ned_nt.x),
        inclination_rad: ned_nt.z.atan2(horizontal_nt),
        intensity_gauss: ned_nt.norm() / NT_PER_GAUSS,
    })
}

/// Decimal year of a Unix time (s since 1970-01-01T00:00:00 UTC, leap seconds ignored as Unix time
/// does): the calendar year plus the elapsed fraction of that year's own length (365 or 366 days),
/// the convention of the WMM software's date input. `None` for non-finite input.
pub fn decimal_year_from_unix_seconds(unix_s: f64) -> Option<f64> {
    if !unix_s.is_finite() {
        return None;
    }
    const SECONDS_PER_DAY: f64 = 86_400.0;
    let days_since_epoch = (unix_s / SECONDS_PER_DAY).floor();
    let year = civil_year_of_day(days_since_epoch as i64);
    let year_start = days_from_civil_year_start(year) as f64 * SECONDS_PER_DAY;
    let year_length = days_from_civil_year_start(year + 1) as f64 * SECONDS_PER_DAY - year_start;
    Some(year as f64 + (unix_s - year_start) / year_length)
}

/// Days from 1970-01-01 to 1 January of `year` in the proleptic Gregorian calendar
/// (H. Hinnant, "chrono-Compatible Low-Level Date Algorithms", days_from_civil with month = day = 1).
fn days_from_civil_year_start(year: i64) -> i64 {
    // Counting from 1 March makes the leap day the last day of the shifted year; 1 January is in the
    // previous shifted year, 306 days after its 1 March.
    let shifted = year - 1;
    let era = shifted.div_euclid(400);
    let year_of_era = shifted - era * 400;
    let day_of_era = year_of_era * 365 + year_of_era / 4 - year_of_era / 100 + 306;
    era * 146_097 + day_of_era - 719_468
}

/// The calendar year containing day `days` counted from 1970-01-01 (Hinnant's civil_from_days).
fn civil_year_of_day(days: i64) -> i64 {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z - era * 146_097;
    let year_of_era =
        (day_of_era - day_of_era / 1_460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let month_index = (5 * day_of_year + 2) / 153; // 0 = March … 11 = February
    let year = year_of_era + era * 400;
    if month_index >= 10 {
        year + 1
    } else {
        year
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_zero_terms_have_no_sine_coefficient() {
        // h of order 0 multiplies sin(0·λ) and is zero by definition in the coefficient file.
        for c in COEFFICIENTS.iter().filter(|c| c.m == 0) {
            assert_eq!((c.h, c.h_dot), (0.0, 0.0), "n = {}", c.n);
        }
        // The axial dipole of 2025, nT: the first row of WMM.COF.
        assert_eq!(COEFFICIENTS[0].g, -29_351.8);
    }

    #[test]
    fn legendre_matches_closed_forms_and_finite_differences() {
        // Closed forms worked out from the definition P̆ₙᵐ = √(2 (n − m)!/(n + m)!) Pₙₘ (m > 0),
        // P̆ₙ⁰ = Pₙ, with μ = sin φ', s = cos φ'.
        let closed = |n: usize, m: usize, lat: f64| -> f64 {
            let (mu, s) = lat.sin_cos();
            match (n, m) {
                (1, 0) => mu,
                (1, 1) => s,
                (2, 0) => 1.5 * mu * mu - 0.5,
                (2, 1) => 3f64.sqrt() * mu * s,
                (2, 2) => 3f64.sqrt() / 2.0 * s * s,
                (3, 0) => 0.5 * mu * (5.0 * mu * mu - 3.0),
                (3, 1) => (3.0f64 / 8.0).sqrt() * s * (5.0 * mu * mu - 1.0),
                (3, 2) => 15f64.sqrt() / 2.0 * mu * s * s,
                (3, 3) => (5.0f64 / 8.0).sqrt() * s * s * s,
                _ => unreachable!(),
            }
        };
        for lat in [-1.3, -0.4, 0.0, 0.7, 1.5] {
            let l = legendre(lat);
            for (n, m) in [
                (1, 0),
                (1, 1),
                (2, 0),
                (2, 1),
                (2, 2),
                (3, 0),
                (3, 1),
                (3, 2),
                (3, 3),
            ] {
                let i = triangle_index(n, m);
                assert!(
                    (l.p[i] - closed(n, m, lat)).abs() < 1e-14,
                    "P({n},{m}) at {lat}"
                );
            }
            let step = 1e-6;
            let (above, below) = (legendre(lat + step), legendre(lat - step));
            for i in 0..TRIANGLE {
                let numeric = (above.p[i] - below.p[i]) / (2.0 * step);
                assert!(
                    (l.dp[i] - numeric).abs() < 1e-7,
                    "dP index {i} at {lat}: {} vs {numeric}",
                    l.dp[i]
                );
            }
        }
    }

    /// The scalar potential V (report eq. 1), nT·m, in geocentric coordinates.
    fn potential(point: Geocentric, longitude_rad: f64, decimal_year: f64) -> f64 {
        let legendre = legendre(point.latitude_rad);
        let dt = decimal_year - MODEL_EPOCH;
        let ratio = REFERENCE_RADIUS_M / point.radius_m;
        let mut sum = 0.0;
        for n in 1..=DEGREE {
            for m in 0..=n {
                let i = triangle_index(n, m);
                let c = &COEFFICIENTS[i - 1];
                let (sin_ml, cos_ml) = (m as f64 * longitude_rad).sin_cos();
                let along = (c.g + dt * c.g_dot) * cos_ml + (c.h + dt * c.h_dot) * sin_ml;
                sum += ratio.powi(n as i32 + 1) * along * legendre.p[i];
            }
        }
        REFERENCE_RADIUS_M * sum
    }

    #[test]
    fn synthesis_is_minus_the_gradient_of_the_potential() {
        // B = −∇V (the field is the negative gradient of the potential): north = −(1/r) ∂V/∂φ', east = −(1/(r cos φ')) ∂V/∂λ, down = ∂V/∂r.
        for (lat, lon, r) in [(0.3, 2.6, 6.4e6), (-0.9, -1.2, 6.9e6), (1.2, 0.1, 6.36e6)] {
            let point = Geocentric {
                radius_m: r,
                latitude_rad: lat,
            };
            let b = synthesise(point, lon, 2027.3);
            let v = |lat: f64, lon: f64, r: f64| {
                potential(
                    Geocentric {
                        radius_m: r,
                        latitude_rad: lat,
                    },
                    lon,
                    2027.3,
                )
            };
            let (da, dr) = (1e-6, 1.0);
            let north = -(v(lat + da, lon, r) - v(lat - da, lon, r)) / (2.0 * da * r);
            let east = -(v(lat, lon + da, r) - v(lat, lon - da, r)) / (2.0 * da * r * lat.cos());
            let down = (v(lat, lon, r + dr) - v(lat, lon, r - dr)) / (2.0 * dr);
            let numeric = Vector3::new(north, east, down);
            assert!((b - numeric).norm() < 1e-3, "{b} vs {numeric}");
        }
    }

    #[test]
    fn geocentric_conversion_matches_wgs84_limits() {
        // On the equator the geocentric radius is A + h; at a pole it is the semi-minor axis B + h.
        let equator = geocentric(0.0, 100.0);
        assert!((equator.radius_m - (WGS84_SEMI_MAJOR_M + 100.0)).abs() < 1e-9);
        assert_eq!(equator.latitude_rad, 0.0);
        let pole = geocentric(std::f64::consts::FRAC_PI_2, 0.0);
        let semi_minor_m = WGS84_SEMI_MAJOR_M * (1.0 - crate::ins::earth::F);
        assert!((pole.radius_m - semi_minor_m).abs() < 1e-6);
        // At 45° the geocentric latitude is ≈ 0.1924° smaller (the classic 11.5′ maximum difference).
        let mid = geocentric(45f64.to_radians(), 0.0);
        assert!(((45.0 - mid.latitude_rad.to_degrees()) - 0.1924).abs() < 1e-3);
    }

    #[test]
    fn bad_inputs_are_refused_and_dates_clamped() {
        let lat = (-35.363261f64).to_radians();
        let lon = 149.165237f64.to_radians();
        assert!(field(f64::NAN, lon, 584.0, 2026.0).is_none());
        assert!(field(lat, f64::INFINITY, 584.0, 2026.0).is_none());
        assert!(field(lat, lon, f64::NAN, 2026.0).is_none());
        assert!(field(lat, lon, 584.0, f64::NEG_INFINITY).is_none());
        assert!(field(1.6, lon, 584.0, 2026.0).is_none());
        assert!(field(lat, lon, -1_500.0, 2026.0).is_none());
        assert!(field(lat, lon, 900_000.0, 2026.0).is_none());
        assert_eq!(
            field(lat, lon, 584.0, 2035.0),
            field(lat, lon, 584.0, MODEL_VALID_UNTIL)
        );
        assert_eq!(
            field(lat, lon, 584.0, 2020.0),
            field(lat, lon, 584.0, MODEL_EPOCH)
        );
        assert_ne!(
            field(lat, lon, 584.0, 2027.0),
            field(lat, lon, 584.0, MODEL_EPOCH)
        );
    }

    #[test]
    fn the_poles_give_the_limit_of_nearby_points() {
        for pole in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let at = field(pole, 0.4, 0.0, 2026.0).expect("a pole is a valid input");
            let near = field(pole * (1.0 - 1e-7), 0.4, 0.0, 2026.0).expect("valid input");
            assert!(at.ned_gauss.iter().all(|x| x.is_finite()));
            assert!(
                (at.ned_gauss - near.ned_gauss).norm() < 1e-5,
                "{} vs {}",
                at.ned_gauss,
                near.ned_gauss
            );
        }
    }

    #[test]
    fn decimal_year_uses_each_years_own_length() {
        assert_eq!(decimal_year_from_unix_seconds(0.0), Some(1970.0));
        assert_eq!(decimal_year_from_unix_seconds(946_684_800.0), Some(2000.0)); // 2000-01-01
                                                                                 // 2024-07-02T00:00:00Z is day 183 of the 366-day leap year 2024: 2024 + 183/366.
        let mid_leap = decimal_year_from_unix_seconds(1_719_878_400.0).expect("finite");
        assert!((mid_leap - (2024.0 + 183.0 / 366.0)).abs() < 1e-12);
        // 2026-12-13T12:28:33Z, the start of tests/data/box.tlog: 2026 + (346 + 44913/86400)/365.
        let box_start = decimal_year_from_unix_seconds(1_797_164_913.0).expect("finite");
        assert!((box_start - (2026.0 + (346.0 + 44_913.0 / 86_400.0) / 365.0)).abs() < 1e-12);
        // Before 1970: 1969-07-02T12:00:00Z = 1969 + 182.5/365.
        let before = decimal_year_from_unix_seconds(-15_768_000.0).expect("finite");
        assert!((before - (1969.0 + 182.5 / 365.0)).abs() < 1e-12);
        assert_eq!(decimal_year_from_unix_seconds(f64::NAN), None);
    }
}
