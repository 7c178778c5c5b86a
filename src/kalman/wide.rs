//! Running a numeric kernel with the CPU's 256-bit vector instructions (x86-64 AVX2) when it
//! has them, and the portable build's 128-bit ones otherwise.
//!
//! The filter's covariance loops (the update's Joseph sum, the prediction's block products, the
//! covariance health quick test) are independent IEEE 754 additions, multiplications and
//! comparisons per entry. Compiled for AVX2 the compiler runs the same operations four lanes at
//! a time instead of two; each lane rounds exactly as the scalar operation does, so the results
//! are the same to the bit (IEEE 754-2008 §5.4: every basic operation is correctly rounded,
//! whatever the instruction). Fused multiply-add is not enabled: a fused a·b + c rounds once
//! where the portable code rounds twice, which would change the numbers.
//!
//! The instruction set is the CPU's own report (CPUID), read once and cached by the standard
//! library; the check per call is a load and a test.

/// Run `f` (a closure marked `#[inline(always)]` whose kernels are `#[inline(always)]` too, so
/// that they are compiled into it) with AVX2 enabled when the CPU has it; plainly otherwise.
#[inline(always)]
pub fn run<R>(f: impl FnOnce() -> R) -> R {
    run_with_token(
        #[inline(always)]
        move |_| f(),
    )
}

/// `f` inlined into a function compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Proof that the CPU has AVX2: made only by [`Avx2::detect`] after the CPU's report, so a
/// kernel holding one may use AVX2 instructions.
#[derive(Debug, Clone, Copy)]
pub struct Avx2(());

impl Avx2 {
    /// The token, where the CPU reports AVX2.
    #[inline(always)]
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Some(Avx2(()));
            }
        }
        None
    }
}

/// [`run`] that hands `f` the [`Avx2`] token when it runs with AVX2, for kernels written with
/// explicit AVX2 instructions.
#[inline(always)]
pub fn run_with_token<R>(f: impl FnOnce(Option<Avx2>) -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(t) = Avx2::detect() {
            // SAFETY: `with_avx2` only enables AVX2 (and the AVX it implies), and the CPU has
            // just reported that it supports it.
            return unsafe {
                with_avx2(
                    #[inline(always)]
                    move || f(Some(t)),
                )
            };
        }
    }
    f(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Column sums and a Joseph-like entry update over a 30×30 array: the wide build and the
    /// plain one give the same bits.
    #[inline(always)]
    fn kernel(p: &mut [[f64; 30]; 30], k: &[f64; 30], a: &[f64; 30]) -> bool {
        let mut ok = true;
        for (j, col) in p.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v -= k[i] * a[j] + a[i] * k[j];
                ok &= *v * *v <= 0.999 * (k[i] * a[i]).abs() + 1e-3;
            }
        }
        ok
    }

    #[test]
    fn the_wide_build_gives_the_same_bits() {
        let mut p0 = [[0.0; 30]; 30];
        for (j, col) in p0.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v = ((i * 7 + j * 13) % 17) as f64 * 0.37 / (1.0 + j as f64) - 0.9;
            }
        }
        let k: [f64; 30] = std::array::from_fn(|i| 1.0 / (3.0 + i as f64));
        let a: [f64; 30] = std::array::from_fn(|i| (i as f64 * 0.71).sin());
        let (mut plain, mut wide) = (p0, p0);
        let ok_plain = kernel(&mut plain, &k, &a);
        let ok_wide = run(
            #[inline(always)]
            || kernel(&mut wide, &k, &a),
        );
        assert_eq!(ok_plain, ok_wide);
        for (cp, cw) in plain.iter().zip(&wide) {
            for (x, y) in cp.iter().zip(cw) {
                assert_eq!(x.to_bits(), y.to_bits());
            }
        }
        assert_ne!(plain, p0);
    }
}
