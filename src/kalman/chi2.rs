//! Chi-square distribution: CDF and quantiles for innovation gates and NEES/NIS bounds.
//!
//! The CDF is the regularised lower incomplete gamma function P(k/2, x/2), evaluated by its
//! series for x < a + 1 and by Lentz's continued fraction otherwise (Press et al.,
//! *Numerical Recipes*, 3rd ed., §6.2). Quantiles invert it by bisection on a bracket.

/// ln Γ(a) for a > 0 (Lanczos approximation, g = 7, n = 9; Numerical Recipes §6.1).
pub fn ln_gamma(a: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // Reflection: Γ(a) Γ(1 − a) = π / sin(π a).
        let pi = std::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut sum = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        sum += g / (a + i as f64);
    }
    let t = a + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + sum.ln()
}

/// Regularised lower incomplete gamma P(a, x) = γ(a, x) / Γ(a), a > 0, x ≥ 0.
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 || !x.is_finite() || a <= 0.0 {
        return if x.is_infinite() && x > 0.0 { 1.0 } else { 0.0 };
    }
    let ln_front = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // Series: γ(a,x) = e^{−x} x^a Σ x^n / (a (a+1) … (a+n)).
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut ap = a;
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        (sum.ln() + ln_front).exp().min(1.0)
    } else {
        // Continued fraction for Q(a,x) (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (1.0 - (ln_front.exp() * h)).clamp(0.0, 1.0)
    }
}

/// Chi-square CDF with `dof` degrees of freedom.
pub fn cdf(x: f64, dof: f64) -> f64 {
    gamma_p(0.5 * dof, 0.5 * x)
}

/// Chi-square quantile: the x with cdf(x, dof) = p, for 0 < p < 1.
pub fn quantile(p: f64, dof: f64) -> f64 {
    let p = p.clamp(1e-15, 1.0 - 1e-15);
    let mut lo = 0.0;
    let mut hi = dof.max(1.0);
    while cdf(hi, dof) < p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid, dof) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi.max(1.0) {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Two-sided interval for the *average* of `n` independent chi-square(`dof`) values at
/// confidence `conf` (Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking
/// and Navigation*, §5.4.2: n·NEES̄ ~ χ²(n·dof)).
pub fn average_interval(conf: f64, dof: f64, n: usize) -> (f64, f64) {
    let n = n.max(1) as f64;
    let tail = 0.5 * (1.0 - conf);
    (
        quantile(tail, n * dof) / n,
        quantile(1.0 - tail, n * dof) / n,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    // Reference quantiles from standard chi-square tables (e.g. NIST/SEMATECH handbook §1.3.6.7.4).
    #[test]
    fn quantiles_match_tables() {
        let cases = [
            (0.95, 1.0, 3.841),
            (0.99, 1.0, 6.635),
            (0.95, 2.0, 5.991),
            (0.95, 3.0, 7.815),
            (0.999, 3.0, 16.266),
            (0.05, 10.0, 3.940),
            (0.975, 100.0, 129.561),
        ];
        for (p, k, want) in cases {
            let got = quantile(p, k);
            assert!((got - want).abs() < 2e-3, "p={p} k={k}: {got} vs {want}");
        }
    }

    #[test]
    fn cdf_of_exponential_case() {
        // dof = 2: CDF = 1 − exp(−x/2) exactly.
        for x in [0.1, 1.0, 3.0, 10.0, 40.0] {
            assert!((cdf(x, 2.0) - (1.0 - (-x / 2.0f64).exp())).abs() < 1e-12);
        }
    }

    #[test]
    fn average_interval_narrows_with_n() {
        let (l1, h1) = average_interval(0.95, 3.0, 1);
        let (l50, h50) = average_interval(0.95, 3.0, 50);
        assert!(l1 < l50 && l50 < 3.0 && 3.0 < h50 && h50 < h1);
        // Bar-Shalom's example: 50 runs, dof 2 → [1.5, 2.6] (two-sided 95 %).
        let (l, h) = average_interval(0.95, 2.0, 50);
        assert!((l - 1.5).abs() < 0.02 && (h - 2.6).abs() < 0.02, "{l} {h}");
    }
}
