//! Covariance and state health, checked after every prediction and update (as PX4 EKF2's
//! covariance checks do, `EKF::fixCovarianceErrors`): nothing non-finite, no negative or
//! runaway variance, no correlation beyond ±1, symmetric. A fault is repaired — a non-finite or
//! negative block reset to its prior variance, a runaway variance capped, correlations clipped,
//! the matrix symmetrised — and reported so the estimator can raise an event. A healthy matrix
//! is left bit for bit as it was.

use crate::filter::state::{
    Cov, ASPD, ATT, BA, BARO, BG, DECL, GND, GPSB, MAGB, MAGE, N, NAMES, POS, VEL, WIND,
};

/// The error-state blocks: (first index, length, prior variance on reset, largest variance).
/// Prior variances: position 1 km and velocity 10 m/s (anything a GPS fix can then correct),
/// attitude 30° (large, still inside the filter's small-angle reach), biases at several times
/// the alignment priors of config_default.toml, the compass offset 100 mG (gauss²), the earth field
/// 100 mG (a fifth of the earth's field). Caps: 10 000 km, 1 km/s, π rad, 10× the priors; the compass
/// offset 1.8 G (ArduPilot's COMPASS_OFS_MAX, 1800 mG); the earth field 1 G (twice the strongest
/// earth field, 0.66 G near the poles); the ground under a rangefinder as the position;
/// the wind: prior 10 m/s, cap 100 m/s (no vehicle flies in more); the pitot's airspeed scale:
/// prior 0.2 (twice `airspeed_scale_init_sd`), cap 0.5 (a pressure ratio off by more than 2×
/// is a broken pitot, not a calibration).
pub const BLOCKS: [(usize, usize, f64, f64); 13] = [
    (POS, 3, 1e6, 1e14),
    (VEL, 3, 1e2, 1e6),
    (ATT, 3, 0.274, 9.87),
    (BG, 3, 1e-4, 1e-3),
    (BA, 3, 1.0, 10.0),
    (BARO, 1, 1e4, 1e6),
    (DECL, 1, 0.274, 9.87),
    (GPSB, 3, 1e2, 1e4),
    (MAGB, 3, 1e-2, 3.24),
    (MAGE, 3, 1e-2, 1.0),
    (GND, 1, 1e6, 1e14),
    (WIND, 2, 1e2, 1e4),
    (ASPD, 1, 0.04, 0.25),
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

/// The largest variance of each state (its block's cap; 1e6 for a state in no block, as
/// `block_of`), built once at compile time.
pub const MAX_VAR: [f64; N] = {
    let mut m = [1e6; N];
    let mut b = BLOCKS.len();
    // Backwards, so that the first block holding a state wins, as in `block_of`.
    while b > 0 {
        b -= 1;
        let (s, l, _, max) = BLOCKS[b];
        let mut i = s;
        while i < s + l && i < N {
            m[i] = max;
            i += 1;
        }
    }
    m
};

/// Squared correlation below which an entry certainly passes the ±1 test of step 3 (a margin
/// of 1e-9 far above rounding, so no square root is needed to be sure). With [`MAX_VAR`], the
/// bounds of the quick test that the filter's update also runs on the entries it makes
/// (filter/core.rs, `kalman::update::gated_update_checked_leading`).
pub const CLEAR_CORR2: f64 = 1.0 - 1e-9;

/// True when `p` certainly passes every check of [`check_and_repair`], so that the full check
/// would change nothing: every variance positive and under its cap, every entry finite,
/// symmetric within the tolerance and with a correlation clearly inside ±1. One pass over the
/// upper triangle, no square roots, O(N²) multiply-compares. A NaN or infinity fails one of the
/// comparisons (NaN compares false; ∞ exceeds every cap and every bound), so a matrix with one
/// goes to the full check.
fn clearly_healthy(p: &Cov) -> bool {
    let mut diag = [0.0; N];
    let mut ok = true;
    let mut scale = 0.0f64;
    for (i, d) in diag.iter_mut().enumerate() {
        *d = p[(i, i)];
        ok &= *d > 0.0 && *d <= MAX_VAR[i];
        scale = scale.max(*d);
    }
    if !ok {
        return false;
    }
    let tol = ASYMMETRY_TOL * scale;
    // The pair (a, b) = (p[(i, j)], p[(j, i)]) passes when symmetric within the tolerance and
    // its correlation is clearly inside ±1 (`dj` = CLEAR_CORR2 · p[(j, j)]).
    let pass = |a: f64, b: f64, dj: f64, di: f64| ((a - b).abs() <= tol) & (a * a <= dj * di);
    // Column-major storage, c[j][i] = p[(i, j)]: fixed sizes, so no bounds checks. Two columns
    // at a time: their mirrors p[(j, i)], p[(j + 1, i)] sit side by side in column i.
    let c = &p.data.0;
    let mut j = 1;
    while j + 1 < N {
        let (dj0, dj1) = (CLEAR_CORR2 * diag[j], CLEAR_CORR2 * diag[j + 1]);
        for i in 0..j {
            ok &=
                pass(c[j][i], c[i][j], dj0, diag[i]) & pass(c[j + 1][i], c[i][j + 1], dj1, diag[i]);
        }
        ok &= pass(c[j + 1][j], c[j][j + 1], dj1, diag[j]);
        j += 2;
    }
    if j < N {
        let dj = CLEAR_CORR2 * diag[j];
        for i in 0..j {
            ok &= pass(c[j][i], c[i][j], dj, diag[i]);
        }
    }
    ok
}

/// [`clearly_healthy`] for a matrix that is exactly symmetric: only the upper triangle is read
/// (each column's entries above the diagonal, contiguous: a loop the compiler vectorises), and
/// the symmetry test, which passes for every finite pair of an exactly symmetric matrix, is
/// left out. A NaN or infinity fails the correlation comparison, so the answer is that of
/// [`clearly_healthy`] for every exactly symmetric matrix. The states from `n` on are
/// uncoupled (every off-diagonal entry of their rows zero, which passes once the variances
/// do): only their variances are read.
#[inline(always)]
fn clearly_healthy_symmetric<const L: usize>(p: &Cov) -> bool {
    let n = if L < N { L } else { N };
    let mut diag = [0.0; N];
    let mut ok = true;
    for (i, d) in diag.iter_mut().enumerate() {
        *d = p[(i, i)];
        ok &= *d > 0.0 && *d <= MAX_VAR[i];
    }
    if !ok {
        return false;
    }
    // Two columns at a time (j, j + 1) over the rows above both, sharing the loads of the
    // variances; then the one entry (j, j + 1) the pair's second column has on top.
    let c = &p.data.0;
    let mut j = 1;
    while j + 1 < n {
        let (dj0, dj1) = (CLEAR_CORR2 * diag[j], CLEAR_CORR2 * diag[j + 1]);
        ok &= c[j][..j]
            .iter()
            .zip(&c[j + 1][..j])
            .zip(&diag[..j])
            .fold(true, |acc, ((&a, &b), &di)| {
                acc & (a * a <= dj0 * di) & (b * b <= dj1 * di)
            });
        let b = c[j + 1][j];
        ok &= b * b <= dj1 * diag[j];
        j += 2;
    }
    if j < n {
        let dj = CLEAR_CORR2 * diag[j];
        ok &= c[j][..j]
            .iter()
            .zip(&diag[..j])
            .fold(true, |acc, (&a, &di)| acc & (a * a <= dj * di));
    }
    ok
}

/// Check `p` and repair it in place.
pub fn check_and_repair(p: &mut Cov) -> Findings {
    // A healthy matrix (every prediction and update on the logs) is recognised in one pass;
    // only a doubtful one runs the full check.
    if clearly_healthy(p) {
        return Findings::default();
    }
    repair(p)
}

/// [`check_and_repair`] for a covariance kept exactly symmetric by construction, as the filter
/// core keeps its own (every write mirrored: filter/predict.rs, kalman/update.rs, the core's
/// resets and priors; debug builds assert it here): the quick test reads the upper triangle
/// only. Same findings and the same repaired matrix as [`check_and_repair`] for such a matrix.
/// The states from `n` on are uncoupled (`clearly_healthy_symmetric`).
pub fn check_and_repair_symmetric(p: &mut Cov, n: usize) -> Findings {
    debug_assert!(
        p.iter()
            .zip(p.transpose().iter())
            .all(|(a, b)| a.to_bits() == b.to_bits() || a.is_nan()),
        "the filter's covariance is kept exactly symmetric"
    );
    if clearly_healthy_leading(p, n) {
        return Findings::default();
    }
    repair(p)
}

/// [`clearly_healthy_symmetric`] with `n` rounded up to one of a few fixed lengths (the error
/// state's usual prefixes of coupled states: navigation and GPS bias, then the compass offset,
/// then the earth field), so that every loop has a length known at compile time.
/// Run with the wider vector instructions where the CPU has them (the same answer,
/// kalman/wide.rs).
fn clearly_healthy_leading(p: &Cov, n: usize) -> bool {
    crate::kalman::wide::run(
        #[inline(always)]
        || match n {
            0..=20 => clearly_healthy_symmetric::<20>(p),
            21..=23 => clearly_healthy_symmetric::<23>(p),
            24..=26 => clearly_healthy_symmetric::<26>(p),
            _ => clearly_healthy_symmetric::<N>(p),
        },
    )
}

/// The full check and repair of a matrix the quick test did not pass.
fn repair(p: &mut Cov) -> Findings {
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

    #[test]
    fn the_quick_test_passes_only_what_the_full_check_leaves_alone() {
        let mut healthy = Cov::zeros();
        for i in 0..N {
            healthy[(i, i)] = MAX_VAR[i] * 0.5;
        }
        healthy[(0, 3)] = 0.3 * (healthy[(0, 0)] * healthy[(3, 3)]).sqrt();
        healthy[(3, 0)] = healthy[(0, 3)];
        assert!(clearly_healthy(&healthy));
        // Each fault alone makes the quick test defer to the full check, which repairs it.
        // (row, column, value, mirrored): the last one breaks symmetry (tolerance 1e-9 of the
        // largest variance, 5e4 here).
        let faults: [(usize, usize, f64, bool); 6] = [
            (2, 2, f64::NAN, true),
            (5, 9, f64::INFINITY, true),
            (8, 8, -1.0, true),
            (15, 15, 2.0 * MAX_VAR[15], true),
            (
                0,
                3,
                1.000_000_1 * (healthy[(0, 0)] * healthy[(3, 3)]).sqrt(),
                true,
            ),
            (0, 1, 1e6, false),
        ];
        for (i, j, v, mirrored) in faults {
            let mut p = healthy;
            p[(i, j)] = v;
            if mirrored {
                p[(j, i)] = v;
            }
            assert!(!clearly_healthy(&p), "fault at ({i}, {j}) = {v}");
            assert!(check_and_repair(&mut p).any(), "fault at ({i}, {j}) = {v}");
        }
        // Every off-diagonal entry, either triangle, is looked at.
        for i in 0..N {
            for j in (0..N).filter(|&j| j != i) {
                let mut p = healthy;
                p[(i, j)] = f64::NAN;
                assert!(!clearly_healthy(&p), "NaN at ({i}, {j}) passed");
            }
        }
        // The symmetric quick test agrees on every mirrored fault, and on the healthy matrix.
        assert!(clearly_healthy_symmetric::<N>(&healthy));
        for (i, j, v, mirrored) in faults.iter().copied().filter(|f| f.3) {
            let mut p = healthy;
            p[(i, j)] = v;
            if mirrored {
                p[(j, i)] = v;
            }
            assert!(
                !clearly_healthy_symmetric::<N>(&p),
                "fault at ({i}, {j}) = {v}"
            );
            let mut q = p;
            assert_eq!(
                check_and_repair_symmetric(&mut p, N),
                check_and_repair(&mut q)
            );
            assert_eq!(p, q);
        }
        for i in 0..N {
            for j in (0..N).filter(|&j| j != i) {
                let mut p = healthy;
                p[(i, j)] = f64::INFINITY;
                p[(j, i)] = f64::INFINITY;
                assert!(
                    !clearly_healthy_symmetric::<N>(&p),
                    "inf at ({i}, {j}) passed"
                );
            }
        }
        // A correlation just inside the margin is left to the full check, which keeps it.
        let mut p = healthy;
        let c = (1.0 - 1e-10) * (p[(0, 0)] * p[(3, 3)]).sqrt();
        p[(0, 3)] = c;
        p[(3, 0)] = c;
        assert!(!clearly_healthy(&p));
        assert!(!clearly_healthy_symmetric::<N>(&p));
        let before = p;
        assert!(!check_and_repair(&mut p).any());
        assert_eq!(p, before);
    }

    #[test]
    fn the_leading_test_is_the_whole_one_for_trailing_uncoupled_states() {
        let mut healthy = Cov::zeros();
        for i in 0..N {
            healthy[(i, i)] = MAX_VAR[i] * 0.25;
        }
        for (i, j) in [(0, 3), (4, 12), (6, 10), (2, 18), (15, 20), (21, 24)] {
            let c = 0.3 * (healthy[(i, i)] * healthy[(j, j)]).sqrt();
            healthy[(i, j)] = c;
            healthy[(j, i)] = c;
        }
        // States from 25 on uncoupled: every leading length from 25 answers as the whole test.
        for n in 25..=N {
            assert!(clearly_healthy_leading(&healthy, n));
        }
        for (i, j, v) in [
            (1, 7, 1e9),
            (5, 24, f64::NAN),
            (27, 27, -1.0),
            (29, 29, 1.0),
        ] {
            let mut p = healthy;
            p[(i, j)] = v;
            p[(j, i)] = v;
            for n in 25..=N {
                assert!(!clearly_healthy_leading(&p, n), "({i}, {j}) = {v}, n = {n}");
            }
        }
    }
}
