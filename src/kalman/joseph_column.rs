//! One column of the Joseph sum's upper triangle (kalman/update.rs), with the covariance quick
//! test on its new entries: plainly, and with explicit 256-bit AVX instructions where the CPU
//! has AVX2 (every row of the column in groups of four, the last rows as one more group whose
//! extra lanes are computed but neither stored nor tested).
//!
//! Every lane performs the plain expression's IEEE 754 operations in the same order, each
//! correctly rounded (IEEE 754-2008 §5.4), with no fused multiply-add, so both give the same
//! bits; the comparison `_CMP_LE_OQ` is false for NaN, as `<=` is (IEEE 754-2008 §5.11).

use super::wide::Avx2;

/// The entry (i, j) of the Joseph sum: P[(i, j)] − Σ_m (K[(i, m)] A[(j, m)] + U[(i, m)] K[(j, m)]),
/// m ascending, on the column-major arrays (`kc[m][i]` = K[(i, m)], `uc` likewise U;
/// `aj[m]` = A[(j, m)], `kj[m]` = K[(j, m)]).
#[inline(always)]
pub(super) fn entry<const N: usize, const M: usize>(
    pij: f64,
    i: usize,
    kc: &[[f64; N]; M],
    uc: &[[f64; N]; M],
    aj: &[f64; M],
    kj: &[f64; M],
) -> f64 {
    let mut d = if M > 0 {
        kc[0][i] * aj[0] + uc[0][i] * kj[0]
    } else {
        0.0
    };
    for m in 1..M {
        d += kc[m][i] * aj[m] + uc[m][i] * kj[m];
    }
    pij - d
}

/// The inputs of one column: the gain K and U = A − K S (column-major), row j of A and K, the
/// new variances and `dj` = clear_corr2 · P[(j, j)].
#[derive(Clone, Copy)]
pub(super) struct Column<'a, const N: usize, const M: usize> {
    pub kc: &'a [[f64; N]; M],
    pub uc: &'a [[f64; N]; M],
    pub aj: &'a [f64; M],
    pub kj: &'a [f64; M],
    pub diag: &'a [f64; N],
    pub dj: f64,
}

/// The inputs of the whole upper triangle: the gain K, U = A − K S and A = P Cᵀ
/// (column-major), the new variances and the quick test's squared correlation bound.
#[derive(Clone, Copy)]
pub(super) struct Triangle<'a, const N: usize, const M: usize> {
    pub kc: &'a [[f64; N]; M],
    pub uc: &'a [[f64; N]; M],
    pub pc: &'a [[f64; N]; M],
    pub diag: &'a [f64; N],
    pub clear_corr2: f64,
}

/// Columns 0..n, n = min(L, N), of `pp` (column-major, `pp[j][i]` = P[(i, j)]): in column j, rows 0..j
/// replaced by their Joseph entries as [`checked`] does (with dj = clear_corr2 · diag[j]) and
/// P[(j, j)] by diag[j]; true when every new off-diagonal entry passes its test. With the AVX2
/// token all columns in one function compiled for AVX2 (the column kernel inlined there, not
/// called once per column); the same bits and answer either way.
#[inline(always)]
pub(super) fn triangle_checked<const N: usize, const M: usize, const L: usize>(
    avx: Option<Avx2>,
    pp: &mut [[f64; N]; N],
    t: Triangle<'_, N, M>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if avx.is_some() {
        // SAFETY: an `Avx2` token exists only after the CPU reported AVX2 (wide.rs).
        return unsafe { triangle_checked_avx2::<N, M, L>(pp, t) };
    }
    let _ = avx;
    triangle_with::<N, M, L, false>(pp, t)
}

/// [`triangle_checked`] with the AVX2 column kernel (compiled for AVX2, the level the token
/// proves).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn triangle_checked_avx2<const N: usize, const M: usize, const L: usize>(
    pp: &mut [[f64; N]; N],
    t: Triangle<'_, N, M>,
) -> bool {
    triangle_with::<N, M, L, true>(pp, t)
}

/// The column loop of [`triangle_checked`]; `WIDE`: the AVX2 kernel (only from
/// [`triangle_checked_avx2`]).
#[inline(always)]
fn triangle_with<const N: usize, const M: usize, const L: usize, const WIDE: bool>(
    pp: &mut [[f64; N]; N],
    t: Triangle<'_, N, M>,
) -> bool {
    // A length known at compile time (the update's rounded prefix of coupled states).
    let n = if L < N { L } else { N };
    let mut ok = true;
    for (j, col) in pp.iter_mut().enumerate().take(n) {
        let aj: [f64; M] = std::array::from_fn(|m| t.pc[m][j]);
        let kj: [f64; M] = std::array::from_fn(|m| t.kc[m][j]);
        let c = Column {
            kc: t.kc,
            uc: t.uc,
            aj: &aj,
            kj: &kj,
            diag: t.diag,
            dj: t.clear_corr2 * t.diag[j],
        };
        #[cfg(target_arch = "x86_64")]
        let pass = if WIDE {
            // SAFETY: `WIDE` only in `triangle_checked_avx2`, which runs only with the token
            // (the CPU has AVX2).
            unsafe { checked_avx2(col, j, c) }
        } else {
            checked_plain(col, j, c)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let pass = checked_plain(col, j, c);
        ok &= pass;
        col[j] = t.diag[j];
    }
    ok
}

/// Rows 0..j of column `col` (j < N) replaced by their Joseph entries; true when every new
/// entry v has v² ≤ dj · P[(i, i)]. With the AVX2 token the explicit vector kernel, otherwise
/// the plain loop; the same bits and answer.
#[cfg(test)]
#[inline(always)]
pub(super) fn checked<const N: usize, const M: usize>(
    avx: Option<Avx2>,
    col: &mut [f64; N],
    j: usize,
    c: Column<'_, N, M>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if avx.is_some() {
        // SAFETY: an `Avx2` token exists only after the CPU reported AVX2 (wide.rs).
        return unsafe { checked_avx2(col, j, c) };
    }
    let _ = avx;
    checked_plain(col, j, c)
}

#[inline(always)]
fn checked_plain<const N: usize, const M: usize>(
    col: &mut [f64; N],
    j: usize,
    c: Column<'_, N, M>,
) -> bool {
    let mut ok = true;
    for (i, (pij, di)) in col[..j].iter_mut().zip(c.diag.iter()).enumerate() {
        let v = entry(*pij, i, c.kc, c.uc, c.aj, c.kj);
        *pij = v;
        ok &= v * v <= c.dj * di;
    }
    ok
}

/// [`checked_plain`] four rows at a time with AVX (compiled for AVX2, the level the token
/// proves).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn checked_avx2<const N: usize, const M: usize>(
    col: &mut [f64; N],
    j: usize,
    c: Column<'_, N, M>,
) -> bool {
    use std::arch::x86_64::*;
    let j = j.min(N);
    let djv = _mm256_set1_pd(c.dj);
    let ones = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let mut okv = ones;
    // The Joseph entries and their tests of rows i..i + 4 (i + 4 ≤ N).
    let group = |col: &[f64; N], i: usize| -> (__m256d, __m256d, __m256d) {
        debug_assert!(i + 4 <= N);
        // SAFETY: i + 4 ≤ N, so the four f64 read from each array of length N (unaligned
        // loads) are inside it.
        let (p, di) = unsafe {
            (
                _mm256_loadu_pd(col.as_ptr().add(i)),
                _mm256_loadu_pd(c.diag.as_ptr().add(i)),
            )
        };
        let mut d = _mm256_setzero_pd();
        for m in 0..M {
            // SAFETY: as above, for the columns of K and U.
            let (k, u) = unsafe {
                (
                    _mm256_loadu_pd(c.kc[m].as_ptr().add(i)),
                    _mm256_loadu_pd(c.uc[m].as_ptr().add(i)),
                )
            };
            // K[(i, m)] A[(j, m)] + U[(i, m)] K[(j, m)], then added to the sum (the first
            // term is the sum): `entry`'s operations in its order.
            let t = _mm256_add_pd(
                _mm256_mul_pd(k, _mm256_set1_pd(c.aj[m])),
                _mm256_mul_pd(u, _mm256_set1_pd(c.kj[m])),
            );
            d = if m == 0 { t } else { _mm256_add_pd(d, t) };
        }
        let v = _mm256_sub_pd(p, d);
        // v² ≤ dj · P[(i, i)], false for NaN (ordered, quiet).
        let pass = _mm256_cmp_pd::<_CMP_LE_OQ>(_mm256_mul_pd(v, v), _mm256_mul_pd(djv, di));
        (p, v, pass)
    };
    let mut i = 0;
    while i + 4 <= j {
        let (_, v, pass) = group(col, i);
        // SAFETY: i + 4 ≤ j ≤ N.
        unsafe { _mm256_storeu_pd(col.as_mut_ptr().add(i), v) };
        okv = _mm256_and_pd(okv, pass);
        i += 4;
    }
    let mut ok = true;
    if i < j {
        if i + 4 <= N {
            // The last 1 to 3 rows as a full group: lanes i + l ≥ j keep their old value and
            // pass.
            let (p, v, pass) = group(col, i);
            let lane = _mm256_set_epi64x(3, 2, 1, 0);
            let inside =
                _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x((j - i) as i64), lane));
            // SAFETY: i + 4 ≤ N.
            unsafe { _mm256_storeu_pd(col.as_mut_ptr().add(i), _mm256_blendv_pd(p, v, inside)) };
            okv = _mm256_and_pd(okv, _mm256_blendv_pd(ones, pass, inside));
        } else {
            for (r, pij) in col[i..j].iter_mut().enumerate() {
                let v = entry(*pij, i + r, c.kc, c.uc, c.aj, c.kj);
                *pij = v;
                ok &= v * v <= c.dj * c.diag[i + r];
            }
        }
    }
    ok & (_mm256_movemask_pd(okv) == 0xF)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every column length 1..30, M = 0..3, with a NaN and an infinity among the entries and
    /// tight and loose tests: the AVX2 kernel (where the CPU has it) gives the plain one's bits
    /// and answer, and leaves the rows from j on as they were.
    fn same_bits<const M: usize>() {
        const N: usize = 30;
        let kc: [[f64; N]; M] =
            std::array::from_fn(|m| std::array::from_fn(|i| 1.0 / (3.0 + (i + 5 * m) as f64)));
        let uc: [[f64; N]; M] =
            std::array::from_fn(|m| std::array::from_fn(|i| ((i + m) as f64 * 0.71).sin()));
        let aj: [f64; M] = std::array::from_fn(|m| 0.3 - 0.17 * m as f64);
        let kj: [f64; M] = std::array::from_fn(|m| -0.21 + 0.05 * m as f64);
        let diag: [f64; N] = std::array::from_fn(|i| 0.02 + 0.01 * i as f64);
        let mut tested = 0;
        for j in 1..N {
            let cases = [
                (1e3, None),
                (0.05, None),
                (1e3, Some((f64::NAN, (j - 1) / 2))),
                (1e3, Some((f64::NAN, j - 1))),
                (1e3, Some((f64::INFINITY, j - 1))),
                (1e3, Some((f64::NAN, j))),
                (1e3, Some((f64::NAN, (j + 1).min(N - 1)))),
            ];
            for (dj, bad) in cases {
                let mut col: [f64; N] =
                    std::array::from_fn(|i| ((i * 7 + j * 13) % 17) as f64 * 0.037 - 0.3);
                if let Some((x, at)) = bad {
                    col[at] = x;
                }
                let c = Column {
                    kc: &kc,
                    uc: &uc,
                    aj: &aj,
                    kj: &kj,
                    diag: &diag,
                    dj,
                };
                let (mut plain, mut wide) = (col, col);
                let ok_plain = checked(None, &mut plain, j, c);
                let ok_wide = match Avx2::detect() {
                    Some(t) => {
                        tested += 1;
                        checked(Some(t), &mut wide, j, c)
                    }
                    None => checked(None, &mut wide, j, c),
                };
                assert_eq!(ok_plain, ok_wide, "j = {j}, dj = {dj}, {bad:?}");
                for (x, y) in plain.iter().zip(&wide) {
                    assert_eq!(x.to_bits(), y.to_bits(), "j = {j}");
                }
                for (x, y) in plain[j..].iter().zip(&col[j..]) {
                    assert_eq!(x.to_bits(), y.to_bits(), "j = {j}");
                }
                // A non-finite entry among the rows fails; one from row j on is not tested.
                let in_rows = bad.is_some_and(|(_, at)| at < j);
                if dj > 1.0 {
                    assert_eq!(ok_plain, !in_rows, "j = {j}, {bad:?}");
                }
                if M > 0 && !in_rows {
                    assert_ne!(plain[..j], col[..j]);
                }
            }
        }
        if Avx2::detect().is_some() {
            assert_eq!(tested, 7 * (N - 1));
        }
    }

    #[test]
    fn the_avx2_column_gives_the_plain_bits() {
        same_bits::<0>();
        same_bits::<1>();
        same_bits::<2>();
        same_bits::<3>();
    }
}
