//! Covariance and state health, checked after every prediction and update (as PX4 EKF2's
//! covariance checks do, `EKF::fixCovarianceErrors`): nothing non-finite, no negative or
//! runaway variance, no correlation beyond ±1, symmetric. A fault is repaired — a non-finite or
//! negative block reset to its prior variance, a runaway variance capped, correlations clipped,
//! the matrix symmetrised — and reported so the estimator can raise an event. A healthy matrix
//! is left bit for bit as it was.

use crate::filter::state::{Cov, ATT, BA, BARO, BG, DECL, GPSB, MAGB, N, NAMES, POS, VEL, WIND};

/// The error-state blocks: (first index, length, prior variance on reset, largest variance).
/// Prior variances: position 1 km and velocity 10 m/s (anything a GPS fix can then correct),
/// attitude 30° (large, still inside the filter's small-angle reach), biases at several times
/// the alignment priors of config_default.toml, the compass offset 100 mG (gauss²), the wind
/// 10 m/s. Caps: 10 000 km, 1 km/s, π rad, 10× the priors; the compass offset 1.8 G (ArduPilot's
/// COMPASS_OFS_MAX, 1800 mG); the wind 100 m/s (no vehicle flies in more).
pub const BLOCKS: [(usize, usize, f64, f64); 10] = [
    (POS, 3, 1e6, 1e14),
    (VEL, 3, 1e2, 1e6),
    (ATT, 3, 0.274, 9.87),
    (BG, 3, 1e-4, 1e-3),
    (BA, 3, 1.0, 10.0),
    (BARO, 1, 1e4, 1e6),
    (DECL, 1, 0.274, 9.87),
    (GPSB, 3, 1e2, 1e4),
    (MAGB, 3, 1e-2, 3.24),
    (WIND, 2, 1e2, 1e4),
];

/// Relative asymmetry above which the matrix is symmetrised.
const ASYMMETRY_TOL: f64 = 1e-9;

/// What was found (and repaired).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Findings {
    /// Blocks reset for non-finite or non-positive variance (their state names).
    pub reset: Vec<&'static str>,
    /// Variances capped.
    pub capped: usize,
    /// Correlations clipped to ±1.
    pub clipped: usize,
    pub symmetrised: bool,
}

impl Findings {
    pub fn any(&self) -> bool {
        !self.reset.is_empty() || self.capped > 0 || self.clipped > 0 || self.symmetrised
    }
}

fn block_of(i: usize) -> (usize, usize, f64, f64) {
    BLOCKS
        .iter()
        .copied()
        .find(|&(s, l, _, _)| (s..s + l).contains(&i))
        .unwrap_or((i, 1, 1.0, 1e6))
}

fn reset(p: &mut Cov, start: usize, len: usize, var: f64) {
    for i in start..start + len {
        for j in 0..N {
            p[(i, j)] = 0.0;
            p[(j, i)] = 0.0;
        }
        p[(i, i)] = var;
    }
}

/// Check `p` and repair it in place.
pub fn check_and_repair(p: &mut Cov) -> Findings {
    let mut f = Findings::default();
    // 1. Non-finite entries or non-positive variances: reset the block of each row concerned.
    for i in 0..N {
        let bad_row = !p[(i, i)].is_finite()
            || p[(i, i)] <= 0.0
            || (0..N).any(|j| !p[(i, j)].is_finite() || !p[(j, i)].is_finite());
        if bad_row {
            let (s, l, var, _) = block_of(i);
            reset(p, s, l, var);
            if !f.reset.contains(&NAMES[s]) {
                f.reset.push(NAMES[s]);
            }
        }
    }
    // 2. Runaway variances: cap (the row's correlations scaled with the standard deviation).
    for i in 0..N {
        let (_, _, _, max) = block_of(i);
        if p[(i, i)] > max {
            let k = (max / p[(i, i)]).sqrt();
            for j in 0..N {
                if j != i {
                    p[(i, j)] *= k;
                    p[(j, i)] *= k;
                }
            }
            p[(i, i)] = max;
            f.capped += 1;
        }
    }
    // 3. Symmetry, then correlations inside ±1.
    let scale = (0..N).map(|i| p[(i, i)]).fold(0.0, f64::max);
    let asym = (0..N)
        .flat_map(|i| (i + 1..N).map(move |j| (i, j)))
        .any(|(i, j)| (p[(i, j)] - p[(j, i)]).abs() > ASYMMETRY_TOL * scale);
    if asym {
        *p = (*p + p.transpose()) * 0.5;
        f.symmetrised = true;
    }
    for i in 0..N {
        for j in i + 1..N {
            let lim = (p[(i, i)] * p[(j, j)]).sqrt();
            if p[(i, j)].abs() > lim * (1.0 + 1e-12) {
                let c = p[(i, j)].signum() * lim;
                p[(i, j)] = c;
                p[(j, i)] = c;
                f.clipped += 1;
            }
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_has_exactly_one_block() {
        for (i, name) in NAMES.iter().enumerate() {
            let n = BLOCKS
                .iter()
                .filter(|&&(s, l, _, _)| (s..s + l).contains(&i))
                .count();
            assert_eq!(n, 1, "state {i} ({name}) is in {n} blocks");
        }
    }

    #[test]
    fn a_healthy_matrix_is_untouched_and_faults_are_repaired() {
        let mut p = Cov::zeros();
        for (s, l, var, _) in BLOCKS {
            for i in s..s + l {
                p[(i, i)] = var;
            }
        }
        p[(0, 3)] = 0.1;
        p[(3, 0)] = 0.1;
        let before = p;
        assert!(!check_and_repair(&mut p).any());
        assert_eq!(p, before);

        p[(4, 4)] = f64::NAN;
        p[(7, 7)] = -1e-3;
        p[(15, 15)] = 1e30;
        p[(0, 1)] = 2e6;
        let f = check_and_repair(&mut p);
        assert_eq!(f.reset, vec!["dvn", "dthn"]);
        assert_eq!(f.capped, 1);
        assert!(f.symmetrised);
        assert!(p.iter().all(|v| v.is_finite()));
        assert_eq!(p[(4, 4)], BLOCKS[1].2);
        assert_eq!(p[(7, 7)], BLOCKS[2].2);
        assert_eq!(p[(15, 15)], BLOCKS[5].3);
        assert!(p[(0, 1)] <= 1e6 * (1.0 + 1e-12) && p[(0, 1)] == p[(1, 0)]);
        assert!(!check_and_repair(&mut p).any(), "repair is complete");
    }
}
