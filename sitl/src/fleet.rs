//! Several simulated vehicles at once (a swarm SITL): vehicle `k` (0-based) of `n` is the base
//! configuration with system id `k + 1`, seed `base seed + k` (its own sensor noise) and its home
//! moved [`SPACING_M`] north per row and east per column of a square grid (its own path over the
//! ground), so that no two vehicles share a position or a noise stream. `udp` streams them all
//! over one socket, each answering the commands addressed to its own system id.

use crate::error::SitlError;
use crate::geo::metres_per_radian;
use crate::simulator::SimConfig;

/// Most vehicles in one run: MAVLink system ids are 1..=255 (0 is broadcast, common.xml).
pub const MAX_VEHICLES: usize = 255;
/// Distance between neighbouring homes, m: several times the largest built-in path (the box is
/// 40 m, fig8 60 m across), so that tracks never cross.
pub const SPACING_M: f64 = 200.0;

/// The configurations of `n` vehicles derived from `base` (vehicle 0 is `base` itself with
/// system id 1).
pub fn fleet_configs(base: &SimConfig, n: usize) -> Result<Vec<SimConfig>, SitlError> {
    if n == 0 || n > MAX_VEHICLES {
        return Err(SitlError::Config(format!(
            "--vehicles must be 1..={MAX_VEHICLES} (MAVLink system ids), got {n}"
        )));
    }
    let cols = (n as f64).sqrt().ceil() as usize;
    let o = base.origin;
    // Home offset on the ellipsoid: dL = dN / (R_N + h), dλ = dE / ((R_E + h) cos L)
    // (Groves eq. 2.119, via `metres_per_radian`); m → rad → degrees.
    let (m_per_rad_n, m_per_rad_e) = metres_per_radian(o.lat_deg.to_radians(), o.alt_msl_m);
    Ok((0..n)
        .map(|k| {
            let mut c = base.clone();
            c.system_id = (k + 1) as u8;
            c.seed = base.seed.wrapping_add(k as u64);
            let (row, col) = ((k / cols) as f64, (k % cols) as f64);
            c.origin.lat_deg += (row * SPACING_M / m_per_rad_n).to_degrees();
            c.origin.lon_deg += (col * SPACING_M / m_per_rad_e).to_degrees();
            c
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicles_get_their_own_ids_seeds_and_homes() {
        let base = SimConfig::default();
        let v = fleet_configs(&base, 10).expect("10 vehicles");
        assert_eq!(v.len(), 10);
        assert_eq!(v[0], base);
        let ids: Vec<u8> = v.iter().map(|c| c.system_id).collect();
        assert_eq!(ids, (1..=10).collect::<Vec<u8>>());
        assert_eq!(v[9].seed, base.seed + 9);
        // Vehicle 1 is one grid step east (4 columns for 10 vehicles), vehicle 4 one step north.
        let (mn, me) = metres_per_radian(base.origin.lat_deg.to_radians(), base.origin.alt_msl_m);
        let east = (v[1].origin.lon_deg - base.origin.lon_deg).to_radians() * me;
        let north = (v[4].origin.lat_deg - base.origin.lat_deg).to_radians() * mn;
        assert!((east - SPACING_M).abs() < 1e-6, "{east}");
        assert!((north - SPACING_M).abs() < 1e-6, "{north}");
        assert!(fleet_configs(&base, 0).is_err());
        assert!(fleet_configs(&base, 256).is_err());
    }
}
