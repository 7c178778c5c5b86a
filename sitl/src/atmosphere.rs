//! International Standard Atmosphere troposphere (ICAO Doc 7488, ISO 2533): static pressure and
//! temperature from geopotential altitude, taken here as the altitude above mean sea level.

/// Sea-level pressure p₀, Pa.
pub const SEA_LEVEL_PA: f64 = 101_325.0;
/// Sea-level temperature T₀, K.
const SEA_LEVEL_K: f64 = 288.15;
/// Tropospheric lapse rate L, K/m.
const LAPSE_K_PER_M: f64 = 0.0065;
/// Exponent g₀ M / (R L) = 9.80665 · 0.0289644 / (8.31447 · 0.0065).
const EXPONENT: f64 = 5.255_88;

/// Temperature at `alt_msl_m`, °C: T = T₀ − L h.
pub fn temperature_c(alt_msl_m: f64) -> f64 {
    SEA_LEVEL_K - LAPSE_K_PER_M * alt_msl_m - 273.15
}

/// Static pressure at `alt_msl_m`, Pa: p = p₀ (1 − L h / T₀)^(g₀M/RL).
pub fn pressure_pa(alt_msl_m: f64) -> f64 {
    SEA_LEVEL_PA * (1.0 - LAPSE_K_PER_M * alt_msl_m / SEA_LEVEL_K).powf(EXPONENT)
}

/// Specific gas constant of dry air R = R*/M = 8.31447 / 0.0289644, J/(kg K).
const R_AIR: f64 = 287.053;

/// Sea-level density ρ₀ = p₀ / (R T₀), kg/m³ (1.225).
pub const SEA_LEVEL_DENSITY: f64 = SEA_LEVEL_PA / (R_AIR * SEA_LEVEL_K);

/// Air density at `alt_msl_m`, kg/m³: ρ = p / (R T) (ideal gas, dry air).
pub fn density_kg_m3(alt_msl_m: f64) -> f64 {
    pressure_pa(alt_msl_m) / (R_AIR * (SEA_LEVEL_K - LAPSE_K_PER_M * alt_msl_m))
}

/// Inverse of [`pressure_pa`]: pressure altitude, m.
pub fn altitude_m(pressure_pa: f64) -> f64 {
    SEA_LEVEL_K / LAPSE_K_PER_M * (1.0 - (pressure_pa / SEA_LEVEL_PA).powf(1.0 / EXPONENT))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_standard_atmosphere_table() {
        // ISA table: 1000 m → 89 874.6 Pa, 8.5 °C; 584 m → ≈ 94 - 95 kPa.
        assert!((pressure_pa(1000.0) - 89_874.6).abs() < 1.0);
        assert!((temperature_c(1000.0) - 8.5).abs() < 1e-9);
        assert!((altitude_m(pressure_pa(584.0)) - 584.0).abs() < 1e-6);
        // ISA table: ρ₀ 1.2250 kg/m³, 1000 m → 1.1117 kg/m³.
        assert!((SEA_LEVEL_DENSITY - 1.2250).abs() < 1e-4);
        assert!((density_kg_m3(1000.0) - 1.1117).abs() < 1e-3);
    }
}
