//! The one gated measurement update, shared by the notes' linear Kalman filter and the
//! aided-INS error-state filter.
//!
//! For a measurement y = C x + z, z ~ N(0, R) (the notes' y_k = C x_k + z_k, Sz = R):
//!   ν = y − C x̂                    innovation
//!   S = C P Cᵀ + R                  innovation covariance
//!   d² = νᵀ S⁻¹ ν                   normalised innovation squared (χ² with m dof)
//!   K = P Cᵀ S⁻¹                    gain
//!   x̂ ← x̂ + K ν
//!   P ← (I − K C) P (I − K C)ᵀ + K R Kᵀ   Joseph form (Bucy & Joseph 1968; Simon,
//!                                          *Optimal State Estimation* 2006, eq. 5.19)
//! The Joseph product is evaluated expanded, P − K (P Cᵀ)ᵀ − (P Cᵀ) Kᵀ + K S Kᵀ
//! = P − K Aᵀ − U Kᵀ with A = P Cᵀ and U = A − K S, which is the same matrix for any gain K
//! (not only the optimal one) at O(N² M) instead of O(N³) cost: the upper triangle, mirrored.
//! A measurement whose d² exceeds the gate threshold (a χ² quantile) is rejected and leaves
//! x̂ and P untouched.

use super::joseph_column::{self, Triangle};
use super::wide::Avx2;
use nalgebra::{SMatrix, SVector};

/// Result of one gated update: everything a status record needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateResult<const M: usize> {
    pub innovation: SVector<f64, M>,
    pub innovation_cov: SMatrix<f64, M, M>,
    /// νᵀ S⁻¹ ν.
    pub nis: f64,
    /// nis / gate threshold (> 1: rejected by the gate).
    pub test_ratio: f64,
    pub outcome: Outcome,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Fused,
    /// Failed the chi-square gate.
    Gated,
    /// S not positive definite, or a non-finite value in the inputs.
    Invalid,
}

impl<const M: usize> UpdateResult<M> {
    pub fn fused(&self) -> bool {
        self.outcome == Outcome::Fused
    }
}

/// Gated Joseph-form update of state `x` and covariance `p` with innovation `innov` = y − C x̂,
/// measurement matrix `c` and measurement covariance `r`. `gate` is the χ² threshold on the NIS
/// (use `f64::INFINITY` for no gate); a gated measurement leaves `x` and `p` untouched and its
/// test ratio is reported.
pub fn gated_update<const N: usize, const M: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    innov: &SVector<f64, M>,
    c: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
) -> UpdateResult<M> {
    update::<N, M, false, N>(x, p, innov, c, r, gate, None, None, None).0
}

/// The bounds of a covariance health quick test (the filter's, filter/guard/cov_health.rs): the
/// largest variance of each state, and the squared correlation below which a pair certainly
/// passes.
#[derive(Debug, Clone, Copy)]
pub struct HealthBounds<'a, const N: usize> {
    pub max_var: &'a [f64; N],
    pub clear_corr2: f64,
}

/// [`gated_update`] that also tells whether the updated covariance certainly passes a health
/// quick test: every variance in (0, `max_var`], every off-diagonal entry a with
/// a² ≤ (`clear_corr2` · P[(j, j)]) · P[(i, i)] (NaN and infinity fail). The test runs on the
/// new entries as the update computes them, instead of a second pass over the matrix; its answer
/// is that of the same comparisons made afterwards. `false` when nothing was fused.
pub fn gated_update_checked<const N: usize, const M: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    innov: &SVector<f64, M>,
    c: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
    bounds: HealthBounds<'_, N>,
) -> (UpdateResult<M>, bool) {
    update::<N, M, true, N>(x, p, innov, c, r, gate, Some(bounds), None, None)
}

/// [`gated_update_checked`] for a `p` whose states from `n` on are uncoupled: every
/// off-diagonal entry of their rows is zero and `c` is zero in their columns (a sensor state
/// nothing has fused yet, such as the wind before any air-data aid). Their rows of P Cᵀ, and
/// so of the gain, are zero, so the update leaves their rows as they are (the sign of a zero
/// aside) and the quick test passes their zero entries: the loops stop at `n`. The same
/// updated state, covariance and answer as [`gated_update_checked`] for such a `p`.
/// `support` is [`support`]`(c)` (the caller has it already: the states the update couples).
#[allow(clippy::too_many_arguments)]
pub fn gated_update_checked_leading<const N: usize, const M: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    innov: &SVector<f64, M>,
    c: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
    bounds: HealthBounds<'_, N>,
    n: usize,
    support: u32,
) -> (UpdateResult<M>, bool) {
    debug_assert_eq!(support, self::support(c), "the support of C");
    let z = Some(support);
    // `n` rounded up to one of a few fixed lengths (the aided INS's usual prefixes of coupled
    // states), so that every loop has a length known at compile time.
    // Run with the wider vector instructions where the CPU has them, the Joseph columns with
    // explicit AVX2 ones (the same bits, wide.rs and joseph_column.rs).
    let b = Some(bounds);
    super::wide::run_with_token(
        #[inline(always)]
        move |t| match n {
            0..=20 => update::<N, M, true, 20>(x, p, innov, c, r, gate, b, t, z),
            21..=23 => update::<N, M, true, 23>(x, p, innov, c, r, gate, b, t, z),
            24..=26 => update::<N, M, true, 26>(x, p, innov, c, r, gate, b, t, z),
            _ => update::<N, M, true, N>(x, p, innov, c, r, gate, b, t, z),
        },
    )
}

/// The update behind [`gated_update`] and [`gated_update_checked`] (`CHECK`: run the quick test;
/// states from `L` on uncoupled, [`gated_update_checked_leading`]). Inlined into its callers,
/// so that [`super::wide::run`] compiles it for the wider instructions; `avx`: the Joseph
/// columns with explicit AVX2 instructions (joseph_column.rs); `support`: [`support`]`(c)`
/// when the caller has it (otherwise C's columns are scanned).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn update<const N: usize, const M: usize, const CHECK: bool, const L: usize>(
    x: &mut SVector<f64, N>,
    p: &mut SMatrix<f64, N, N>,
    innov: &SVector<f64, M>,
    c: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    gate: f64,
    bounds: Option<HealthBounds<'_, N>>,
    avx: Option<Avx2>,
    support: Option<u32>,
) -> (UpdateResult<M>, bool) {
    let n = if L < N { L } else { N };
    let (pct, cpct) = sparse_products(p, c, n, support);
    let s = cpct + r;
    let invalid = UpdateResult {
        innovation: *innov,
        innovation_cov: s,
        nis: f64::NAN,
        test_ratio: f64::NAN,
        outcome: Outcome::Invalid,
    };
    if !innov.iter().all(|v| v.is_finite()) || !s.iter().all(|v| v.is_finite()) {
        return (invalid, false);
    }
    let Some(chol) = s.cholesky() else {
        return (invalid, false);
    };
    // `solve_mut` on a copy: what `solve` does (nalgebra's Cholesky::solve clones and solves
    // in place), without its second copy.
    let mut s_inv_nu = *innov;
    chol.solve_mut(&mut s_inv_nu);
    let nis = innov.dot(&s_inv_nu);
    let test_ratio = nis / gate;
    if test_ratio > 1.0 {
        let gated = UpdateResult {
            innovation: *innov,
            innovation_cov: s,
            nis,
            test_ratio,
            outcome: Outcome::Gated,
        };
        return (gated, false);
    }
    // K = P Cᵀ S⁻¹, computed as (S⁻¹ (P Cᵀ)ᵀ)ᵀ since S is symmetric.
    let mut kt: SMatrix<f64, M, N> = pct.transpose();
    chol.solve_mut(&mut kt);
    let k: SMatrix<f64, N, M> = kt.transpose();
    *x += k * innov;
    // (I − K C) P (I − K C)ᵀ + K R Kᵀ = P − K Aᵀ − A Kᵀ + K S Kᵀ = P − K Aᵀ − U Kᵀ with
    // A = P Cᵀ, U = A − K S (N×M, formed once): two products per entry and measurement row
    // instead of three, element by element on the upper triangle and mirrored (symmetric by
    // construction, no N×N temporaries).
    let u: SMatrix<f64, N, M> = pct - k * s;
    // On the column-major arrays (a[m][i] = a[(i, m)]): fixed sizes, no bounds checks. The
    // upper triangle column by column (a contiguous loop over i the compiler vectorises), then
    // mirrored into the lower one.
    let (kc, pc, uc) = (&k.data.0, &pct.data.0, &u.data.0);
    // The entry (i, j) of the Joseph sum: P[(i, j)] − Σ_m (K[(i, m)] A[(j, m)] + U[(i, m)] K[(j, m)]).
    let entry = |pij: f64, i: usize, aj: &[f64; M], kj: &[f64; M]| {
        joseph_column::entry(pij, i, kc, uc, aj, kj)
    };
    let pp = &mut p.data.0;
    // With the quick test: the new variances first (the same expression as in the loop below,
    // so the same numbers), then each column's entries tested as they are made.
    let mut healthy = CHECK && bounds.is_some();
    let mut diag = [0.0; N];
    let mut clear_corr2 = 0.0;
    if let (true, Some(b)) = (CHECK, bounds) {
        clear_corr2 = b.clear_corr2;
        // Σ_m (K[(i, m)] A[(i, m)] + U[(i, m)] K[(i, m)]) for every i < n at once, m ascending:
        // `entry`'s sum for (i, i), term by term in its order, along the contiguous columns.
        let mut sum = [0.0; N];
        for m in 0..M {
            for (i, s) in sum.iter_mut().enumerate().take(n) {
                let t = kc[m][i] * pc[m][i] + uc[m][i] * kc[m][i];
                *s = if m == 0 { t } else { *s + t };
            }
        }
        // From `n` on the variances are left as they are (their K and U rows are zero), and
        // only tested.
        for (i, d) in diag.iter_mut().enumerate() {
            *d = if i < n { pp[i][i] - sum[i] } else { pp[i][i] };
            healthy &= (*d > 0.0) & (*d <= b.max_var[i]);
        }
    }
    // Columns from `n` on are left as they are (their off-diagonal entries are zero and stay
    // so; their variances, `diag` above, are unchanged).
    if CHECK {
        let t = Triangle {
            kc,
            uc,
            pc,
            diag: &diag,
            clear_corr2,
        };
        healthy &= joseph_column::triangle_checked::<N, M, L>(avx, pp, t);
    } else {
        for (j, col) in pp.iter_mut().enumerate().take(n) {
            let aj: [f64; M] = std::array::from_fn(|m| pc[m][j]);
            let kj: [f64; M] = std::array::from_fn(|m| kc[m][j]);
            for (i, pij) in col[..=j].iter_mut().enumerate() {
                *pij = entry(*pij, i, &aj, &kj);
            }
        }
    }
    for j in 1..n {
        let (left, right) = pp.split_at_mut(j);
        for (col_i, &v) in left.iter_mut().zip(right[0].iter()) {
            col_i[j] = v;
        }
    }
    let fused = UpdateResult {
        innovation: *innov,
        innovation_cov: s,
        nis,
        test_ratio,
        outcome: Outcome::Fused,
    };
    (fused, healthy)
}

/// P Cᵀ (N×M) and C P Cᵀ (M×M), touching only the columns of P where C is not zero (a GPS
/// position fix 6 of the filter's 29, the compass's declination tie 3): O(N·M·nz) instead of
/// O(N²·M).
///
/// The same numbers, to the bit, as the dense products `P * Cᵀ` and `C * (P Cᵀ)` of nalgebra,
/// which for fixed sizes accumulate column by column in ascending order (gemm → gemv → axpy,
/// y ← y + a x): every skipped term is a product with an exact 0 of C, whose sum with the
/// accumulator is the accumulator (the sign of an exact zero aside), given a finite P (the
/// covariance health check, filter/guard/cov_health.rs, runs after every prediction and update
/// of the filter). A non-finite C still poisons S (NaN ≠ 0 keeps its column).
///
/// Rows from `n` on (uncoupled states outside C's columns, [`gated_update_checked_leading`])
/// are left zero: their entries would be products with P's zero off-diagonal entries.
///
/// `support`: the bits of those columns ([`support`]) when the caller has them.
#[inline(always)]
fn sparse_products<const N: usize, const M: usize>(
    p: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, M, N>,
    n: usize,
    support: Option<u32>,
) -> (SMatrix<f64, N, M>, SMatrix<f64, M, M>) {
    // The columns k where some row of C is not zero, ascending.
    let mut nz = [0usize; N];
    let mut n_nz = 0;
    if let Some(mut bits) = support {
        while bits != 0 {
            nz[n_nz] = bits.trailing_zeros() as usize;
            n_nz += 1;
            bits &= bits - 1;
        }
    } else {
        for (k, ck) in c.data.0.iter().enumerate() {
            if ck.iter().any(|v| *v != 0.0) {
                nz[n_nz] = k;
                n_nz += 1;
            }
        }
    }
    let nz = &nz[..n_nz];
    debug_assert!(
        nz.iter().all(|&k| k < n),
        "C has a column among the uncoupled states"
    );
    // Column-major arrays: x[j][i] = x[(i, j)], fixed sizes, no bounds checks in the loops.
    let (pc, cc) = (&p.data.0, &c.data.0);
    let mut pct = SMatrix::<f64, N, M>::zeros();
    for (m, out) in pct.data.0.iter_mut().enumerate() {
        for (first, &k) in nz.iter().enumerate() {
            let h = cc[k][m];
            if first == 0 {
                for (o, pk) in out[..n].iter_mut().zip(pc[k][..n].iter()) {
                    *o = h * pk;
                }
            } else {
                for (o, pk) in out[..n].iter_mut().zip(pc[k][..n].iter()) {
                    *o += h * pk;
                }
            }
        }
    }
    let mut cpct = SMatrix::<f64, M, M>::zeros();
    for (b, out) in cpct.data.0.iter_mut().enumerate() {
        for (first, &k) in nz.iter().enumerate() {
            let y = pct.data.0[b][k];
            for (o, ck) in out.iter_mut().zip(cc[k].iter()) {
                *o = if first == 0 { ck * y } else { *o + ck * y };
            }
        }
    }
    (pct, cpct)
}

/// The columns of C that are not zero, as bits (bit k: some entry of column k is not 0; a NaN
/// counts as not zero), for N ≤ 32 states.
pub fn support<const M: usize, const N: usize>(c: &SMatrix<f64, M, N>) -> u32 {
    const { assert!(N <= 32, "one bit per state in a u32") };
    c.data.0.iter().enumerate().fold(0u32, |m, (k, col)| {
        m | u32::from(col.iter().fold(false, |nz, v| nz | (*v != 0.0))) << k
    })
}

/// P ← (P + Pᵀ)/2: removes the asymmetry that rounding leaves.
pub fn symmetrize<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    symmetrize_leading(p, N);
}

/// (P + Pᵀ)/2 on the leading `k`×`k` block only (where a partial product left rounding
/// asymmetry; the rest is known to be symmetric).
pub fn symmetrize_leading<const N: usize>(p: &mut SMatrix<f64, N, N>, k: usize) {
    for i in 0..k.min(N) {
        for j in (i + 1)..k.min(N) {
            let m = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = m;
            p[(j, i)] = m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

    #[test]
    fn scalar_update_matches_closed_form() {
        // Scalar: K = P/(P+R), P⁺ = P R/(P+R).
        let mut x = SVector::<f64, 1>::new(1.0);
        let mut p = SMatrix::<f64, 1, 1>::new(4.0);
        let c = SMatrix::<f64, 1, 1>::new(1.0);
        let r = SMatrix::<f64, 1, 1>::new(1.0);
        let res = gated_update(&mut x, &mut p, &Vector1::new(2.0), &c, &r, f64::INFINITY);
        assert!(res.fused());
        assert!((x[0] - (1.0 + 0.8 * 2.0)).abs() < 1e-12);
        assert!((p[(0, 0)] - 0.8).abs() < 1e-12);
        assert!((res.nis - 4.0 / 5.0).abs() < 1e-12);
    }

    #[test]
    fn gate_rejects_and_leaves_state() {
        let mut x = Vector2::new(0.0, 0.0);
        let mut p = Matrix2::identity();
        let c = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = SMatrix::<f64, 1, 1>::new(1.0);
        let res = gated_update(&mut x, &mut p, &Vector1::new(10.0), &c, &r, 9.0);
        assert_eq!(res.outcome, Outcome::Gated);
        assert!((res.test_ratio - 50.0 / 9.0).abs() < 1e-12);
        assert_eq!(x, Vector2::zeros());
        assert_eq!(p, Matrix2::identity());
    }

    #[test]
    fn nan_innovation_is_invalid() {
        let mut x = Vector2::new(0.0, 0.0);
        let mut p = Matrix2::identity();
        let c = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = SMatrix::<f64, 1, 1>::new(1.0);
        let res = gated_update(&mut x, &mut p, &Vector1::new(f64::NAN), &c, &r, 9.0);
        assert_eq!(res.outcome, Outcome::Invalid);
        assert_eq!(p, Matrix2::identity());
    }

    #[test]
    fn expanded_joseph_equals_product_form_for_a_suboptimal_gain() {
        // The identity behind the implementation, checked numerically for an arbitrary K.
        let p = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let c = SMatrix::<f64, 1, 2>::new(1.0, 0.5);
        let r = SMatrix::<f64, 1, 1>::new(0.7);
        let k = SMatrix::<f64, 2, 1>::new(0.4, -0.2);
        let a = Matrix2::identity() - k * c;
        let product = a * p * a.transpose() + k * r * k.transpose();
        let pct = p * c.transpose();
        let s = c * pct + r;
        let kpct = k * pct.transpose();
        let expanded = p - kpct - kpct.transpose() + k * s * k.transpose();
        assert!((product - expanded).norm() < 1e-14);
        let u = pct - k * s;
        let two_term = p - kpct - u * k.transpose();
        assert!((product - two_term).norm() < 1e-14);
    }

    #[test]
    fn sparse_products_equal_the_dense_ones_to_the_bit() {
        // A full symmetric P and a C with zero and non-zero columns scattered (a GPS-position
        // shape: an identity block and a second block further on), and a dense C.
        let mut p = SMatrix::<f64, 12, 12>::zeros();
        for i in 0..12 {
            for j in 0..12 {
                p[(i, j)] = ((i * 5 + j * 5 + i * j) % 13) as f64 * 0.37 - 1.1;
            }
            p[(i, i)] += 20.0 + i as f64;
        }
        let mut c = SMatrix::<f64, 3, 12>::zeros();
        for m in 0..3 {
            c[(m, m)] = 1.0;
            c[(m, 7 + m)] = -0.3 * (m as f64 + 1.0);
        }
        c[(1, 11)] = 2.5e-3;
        assert_eq!(support(&c), 0b1011_1000_0111);
        let mut with_nan = SMatrix::<f64, 3, 12>::zeros();
        with_nan[(2, 5)] = f64::NAN;
        assert_eq!(support(&with_nan), 1 << 5);
        let dense = SMatrix::<f64, 3, 12>::from_fn(|i, j| ((i + 2 * j) % 5) as f64 * 0.21 - 0.4);
        for c in [c, dense] {
            let pct = p * c.transpose();
            let (sp, scp) = sparse_products(&p, &c, 12, None);
            assert_eq!(sparse_products(&p, &c, 12, Some(support(&c))), (sp, scp));
            assert_eq!(sp, pct);
            assert_eq!(scp, c * pct);
        }
        // No non-zero column at all: zeros.
        let (sp, scp) = sparse_products(&p, &SMatrix::<f64, 2, 12>::zeros(), 12, Some(0));
        assert_eq!((sp, scp), (SMatrix::zeros(), SMatrix::zeros()));
    }

    /// The quick test by itself, after the fact (filter/guard/cov_health.rs's comparisons).
    fn quick_test<const N: usize>(p: &SMatrix<f64, N, N>, b: HealthBounds<'_, N>) -> bool {
        let d: Vec<f64> = (0..N).map(|i| p[(i, i)]).collect();
        let diag_ok = (0..N).all(|i| d[i] > 0.0 && d[i] <= b.max_var[i]);
        let pairs_ok =
            (0..N).all(|j| (0..j).all(|i| p[(i, j)] * p[(i, j)] <= b.clear_corr2 * d[j] * d[i]));
        diag_ok && pairs_ok
    }

    #[test]
    fn checked_update_is_the_update_and_its_test_is_the_quick_test() {
        let mut p0 = SMatrix::<f64, 9, 9>::zeros();
        for i in 0..9 {
            for j in 0..9 {
                p0[(i, j)] = ((i * 3 + j * 3 + i * j) % 7) as f64 * 0.05;
            }
            p0[(i, i)] += 2.0 + 0.1 * i as f64;
        }
        let mut c3 = SMatrix::<f64, 3, 9>::zeros();
        for m in 0..3 {
            c3[(m, m)] = 1.0;
            c3[(m, 6 + m)] = 0.5;
        }
        let c1 = SMatrix::<f64, 1, 9>::from_fn(|_, j| if j % 4 == 1 { 0.7 } else { 0.0 });
        let wide = [1e3; 9];
        let mut tight = [1e3; 9];
        tight[4] = 1.0; // below the variance the update leaves there
        for (max_var, expect) in [(&wide, true), (&tight, false)] {
            let b = HealthBounds {
                max_var,
                clear_corr2: 1.0 - 1e-9,
            };
            let (mut pa, mut pb) = (p0, p0);
            let (mut xa, mut xb) = (SVector::<f64, 9>::zeros(), SVector::<f64, 9>::zeros());
            let r3 = SMatrix::<f64, 3, 3>::identity() * 0.2;
            let nu3 = SVector::<f64, 3>::new(0.3, -0.1, 0.2);
            let ra = gated_update(&mut xa, &mut pa, &nu3, &c3, &r3, f64::INFINITY);
            let (rb, ok) = gated_update_checked(&mut xb, &mut pb, &nu3, &c3, &r3, f64::INFINITY, b);
            assert_eq!((ra, xa, pa), (rb, xb, pb));
            assert_eq!(ok, quick_test(&pb, b));
            assert_eq!(ok, expect);
            let r1 = SMatrix::<f64, 1, 1>::new(0.05);
            let nu1 = Vector1::new(0.4);
            gated_update(&mut xa, &mut pa, &nu1, &c1, &r1, f64::INFINITY);
            let (_, ok) = gated_update_checked(&mut xb, &mut pb, &nu1, &c1, &r1, f64::INFINITY, b);
            assert_eq!((xa, pa), (xb, pb));
            assert_eq!(ok, quick_test(&pb, b));
        }
        // A correlation pushed to ±1 fails the test: a perfect measurement of x0 − x1 on two
        // states correlated ~1 before.
        let mut p = SMatrix::<f64, 2, 2>::new(1.0, 0.999_999, 0.999_999, 1.0);
        let c = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let b = HealthBounds {
            max_var: &[10.0, 10.0],
            clear_corr2: 1.0 - 1e-9,
        };
        let mut x = SVector::<f64, 2>::zeros();
        let (res, ok) = gated_update_checked(
            &mut x,
            &mut p,
            &Vector1::new(0.0),
            &c,
            &SMatrix::<f64, 1, 1>::new(1e-3),
            9.0,
            b,
        );
        assert!(res.fused());
        assert_eq!(ok, quick_test(&p, b));
        // A gated measurement fuses nothing and answers false.
        let mut p = Matrix2::identity();
        let (res, ok) = gated_update_checked(
            &mut x,
            &mut p,
            &Vector1::new(10.0),
            &c,
            &SMatrix::<f64, 1, 1>::new(1.0),
            9.0,
            b,
        );
        assert_eq!((res.outcome, ok), (Outcome::Gated, false));
    }

    #[test]
    fn the_leading_update_is_the_update_for_trailing_uncoupled_states() {
        // States 24..30 uncoupled (their own variances only), C zero there.
        const N: usize = 30;
        let mut p0 = SMatrix::<f64, N, N>::zeros();
        for i in 0..24 {
            for j in 0..24 {
                p0[(i, j)] = ((i * 3 + j * 3 + i * j) % 7) as f64 * 0.01;
            }
        }
        for i in 0..N {
            p0[(i, i)] += 2.0 + 0.1 * i as f64;
        }
        let mut c = SMatrix::<f64, 2, N>::zeros();
        c[(0, 1)] = 1.0;
        c[(0, 17)] = -0.5;
        c[(1, 23)] = 2.0;
        let r = SMatrix::<f64, 2, 2>::identity() * 0.3;
        let nu = SVector::<f64, 2>::new(0.4, -0.2);
        let max_var = [1e3; N];
        let b = HealthBounds {
            max_var: &max_var,
            clear_corr2: 1.0 - 1e-9,
        };
        for n in [24, 25, 26, 27, N] {
            let (mut pa, mut pb) = (p0, p0);
            let (mut xa, mut xb) = (SVector::<f64, N>::zeros(), SVector::<f64, N>::zeros());
            let ra = gated_update_checked(&mut xa, &mut pa, &nu, &c, &r, f64::INFINITY, b);
            let rb = gated_update_checked_leading(
                &mut xb,
                &mut pb,
                &nu,
                &c,
                &r,
                f64::INFINITY,
                b,
                n,
                support(&c),
            );
            assert_eq!((ra, xa, pa), (rb, xb, pb), "n = {n}");
            assert_ne!(pb.fixed_view::<24, 24>(0, 0), p0.fixed_view::<24, 24>(0, 0));
            assert_eq!(pb.fixed_view::<6, 6>(24, 24), p0.fixed_view::<6, 6>(24, 24));
        }
    }

    #[test]
    fn joseph_keeps_covariance_psd_with_tiny_r() {
        let mut x = Vector2::zeros();
        let mut p = Matrix2::new(1e6, 0.0, 0.0, 1e6);
        let c = SMatrix::<f64, 1, 2>::new(1.0, 1.0);
        let r = SMatrix::<f64, 1, 1>::new(1e-9);
        for _ in 0..100 {
            gated_update(&mut x, &mut p, &Vector1::new(0.0), &c, &r, f64::INFINITY);
        }
        let eig = p.symmetric_eigenvalues();
        assert!(eig.iter().all(|e| *e >= -1e-9), "{eig:?}");
    }
}
