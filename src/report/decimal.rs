//! Fast decimal formatting of `f64` for the CSV, byte-identical to std's `{:.N}` and `{:.Ne}`.
//!
//! std formats the exact binary value, correctly rounded (ties to even), through Grisu with a
//! Dragon4 fallback: exact but slow. Here the value is scaled by an exact power of ten in one
//! rounded f64 multiply (or divide), which is correctly rounded to within half an ulp; when the
//! scaled value is far enough from a rounding tie (.5) the nearest integer of the computed and of
//! the exact product agree, and the digits are printed from that integer. Anything else (near a
//! tie, too large for the bound, tiny exponents, ∞) goes to std, and NaN is std's `NaN`, so the
//! output bytes are the same in every case. The precision is a constant of each call site, so
//! the digit loops unroll and the divisions are by constants.

use std::io::Write as _;

/// Exact powers of ten representable in f64 (10^22 is the largest exact one).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];
/// The same powers as integers, up to the 10^12 a precision may ask for.
const POW10_U64: [u64; 13] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
    10_000_000_000,
    100_000_000_000,
    1_000_000_000_000,
];
/// Largest scaled magnitude handled here: below 2^40 one ulp is ≤ 2^-12, so the computed
/// product is within 1.2e-4 of the exact one.
const MAX_SCALED: f64 = (1u64 << 40) as f64;
/// Distance from a tie (fraction .5) below which std decides; well above the 1.2e-4 error.
const TIE_GUARD: f64 = 1e-3;
/// log10(2): a binary exponent times this is the decimal exponent, to within one.
const LOG10_2: f64 = std::f64::consts::LOG10_2;

/// Below 2^53 every f64 is exact as an integer part: `x as u64` is `x.floor()` for 0 ≤ x < 2^53.
const EXACT_INT: f64 = (1u64 << 53) as f64;

/// `x` (≥ 0) rounded to the nearest integer if `x`'s fraction is clearly away from .5. The
/// integer part by truncation and the rounding by the fraction (no tie gets here), which is
/// `x.floor()` and `x.round()` without the libm calls.
#[inline]
fn round_clear(x: f64) -> Option<u64> {
    if !(0.0..EXACT_INT).contains(&x) {
        return None;
    }
    // Through i64: the same exact truncation below 2^53, in one conversion each way.
    let int = x as i64;
    let frac = x - int as f64;
    ((frac - 0.5).abs() > TIE_GUARD).then_some(int as u64 + u64::from(frac > 0.5))
}

/// "00" to "99": two decimal digits per table look-up.
const DIGIT_PAIRS: &[u8; 200] = b"\
    0001020304050607080910111213141516171819\
    2021222324252627282930313233343536373839\
    4041424344454647484950515253545556575859\
    6061626364656667686970717273747576777879\
    8081828384858687888990919293949596979899";

/// Room for a sign, 20 integer digits, the point, 12 decimals and a separator (also for
/// `d.ddde-308` and a separator).
const SCRATCH: usize = 35;

/// Write the `width` decimal digits of `n` < 10^`width`, zero-padded, ending just before
/// `buf[end]`, two digits per look-up. With a constant `width` the loop unrolls.
#[inline(always)]
fn digits_back(buf: &mut [u8], mut end: usize, mut n: u64, width: usize) {
    let mut left = width;
    while left >= 2 {
        let pair = 2 * (n % 100) as usize;
        n /= 100;
        end -= 2;
        buf[end] = DIGIT_PAIRS[pair];
        buf[end + 1] = DIGIT_PAIRS[pair + 1];
        left -= 2;
    }
    if left == 1 {
        // What is left of n < 10^width is its first digit (< 10).
        debug_assert!(n < 10);
        buf[end - 1] = b'0' + n as u8;
    }
}

/// Number of decimal digits of `n` (1 for 0).
#[inline(always)]
fn decimal_width(n: u64) -> usize {
    let mut width = 1;
    let mut bound = 10;
    while width < 20 && n >= bound {
        width += 1;
        bound = bound.saturating_mul(10);
    }
    width
}

/// What std prints for a NaN at any precision, fixed or exponent.
const NAN: &[u8] = b"NaN";

/// One line of text being formatted: numbers are written straight into a buffer that is kept at
/// its full length (zeroed once, grown only for an unusually long line), of which the first
/// `len` bytes are the line. No allocation and no copy per number.
#[derive(Debug, Clone)]
pub struct Line {
    bytes: Vec<u8>,
    len: usize,
    /// The rare number std formats, before it is appended.
    spill: Vec<u8>,
}

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

impl Line {
    pub fn new() -> Self {
        Self {
            bytes: vec![0; 1024],
            len: 0,
            spill: Vec::new(),
        }
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The line so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len]
    }

    /// The `n` bytes after the line, to write into (then [`Self::len`] grows by what was used).
    #[inline(always)]
    fn room(&mut self, n: usize) -> &mut [u8] {
        if self.len + n > self.bytes.len() {
            self.bytes.resize(self.len + n, 0);
        }
        &mut self.bytes[self.len..self.len + n]
    }

    #[inline]
    pub fn push(&mut self, b: u8) {
        self.room(1)[0] = b;
        self.len += 1;
    }

    #[inline]
    pub fn extend(&mut self, s: &[u8]) {
        self.room(s.len()).copy_from_slice(s);
        self.len += s.len();
    }

    /// Append `v` as `format!("{v:.P$}")` would (`P` ≤ 12).
    #[inline]
    pub fn fixed<const P: usize>(&mut self, v: f64) {
        self.fixed_sep::<P>(v, None);
    }

    /// [`Self::fixed`], then the byte `sep` (a column separator) in the same write.
    #[inline]
    pub fn fixed_then<const P: usize>(&mut self, v: f64, sep: u8) {
        self.fixed_sep::<P>(v, Some(sep));
    }

    #[inline(always)]
    fn fixed_sep<const P: usize>(&mut self, v: f64, sep: Option<u8>) {
        let y = v.abs() * POW10[P];
        // `y < MAX_SCALED` is false for NaN and ±∞ as well.
        match if P <= 12 && y < MAX_SCALED {
            round_clear(y)
        } else {
            None
        } {
            Some(n) => self.scaled::<P>(v.is_sign_negative(), n, sep),
            None => self.fixed_std::<P>(v, sep),
        }
    }

    /// What std prints for `{v:.P$}`, for the values the fast path leaves to it.
    #[cold]
    #[inline(never)]
    fn fixed_std<const P: usize>(&mut self, v: f64, sep: Option<u8>) {
        if v.is_nan() {
            self.extend(NAN);
        } else {
            self.spill.clear();
            let _ = write!(self.spill, "{v:.P$}");
            self.extend_spill();
        }
        self.extend(sep.as_slice());
    }

    /// Append `v` as `format!("{v:.P$e}")` would (`P` ≤ 12).
    #[inline]
    pub fn exp<const P: usize>(&mut self, v: f64) {
        self.exp_sep::<P>(v, None);
    }

    /// [`Self::exp`], then the byte `sep` (a column separator) in the same write.
    #[inline]
    pub fn exp_then<const P: usize>(&mut self, v: f64, sep: u8) {
        self.exp_sep::<P>(v, Some(sep));
    }

    #[inline(always)]
    fn exp_sep<const P: usize>(&mut self, v: f64, sep: Option<u8>) {
        if let Some((n, e)) = exp_digits::<P>(v.abs()) {
            self.scaled::<P>(v.is_sign_negative(), n, None);
            let mag = u64::from(e.unsigned_abs());
            let width = decimal_width(mag);
            let neg = usize::from(e < 0);
            let mut end = 1 + neg + width;
            let dst = self.room(SCRATCH);
            dst[0] = b'e';
            dst[1] = b'-';
            digits_back(dst, end, mag, width);
            if let Some(b) = sep {
                dst[end] = b;
                end += 1;
            }
            self.len += end;
        } else {
            self.exp_std::<P>(v, sep);
        }
    }

    /// What std prints for `{v:.P$e}`, for the values the fast path leaves to it.
    #[cold]
    #[inline(never)]
    fn exp_std<const P: usize>(&mut self, v: f64, sep: Option<u8>) {
        if v.is_nan() {
            self.extend(NAN);
        } else {
            self.spill.clear();
            let _ = write!(self.spill, "{v:.P$e}");
            self.extend_spill();
        }
        self.extend(sep.as_slice());
    }

    fn extend_spill(&mut self) {
        let spill = std::mem::take(&mut self.spill);
        self.extend(&spill);
        self.spill = spill;
    }

    /// Append the sign, then `n` / 10^P with `P` (≤ 12) decimals, written left to right at their
    /// final places (widths first, then the digits from the right), then `sep` if any.
    #[inline(always)]
    fn scaled<const P: usize>(&mut self, negative: bool, n: u64, sep: Option<u8>) {
        let unit = POW10_U64[P];
        let int = n / unit;
        let int_width = decimal_width(int);
        let sign = usize::from(negative);
        let point = usize::from(P > 0);
        let width = sign + int_width + point + P;
        let dst = self.room(SCRATCH);
        dst[0] = b'-';
        if P > 0 {
            digits_back(dst, width, n % unit, P);
            dst[width - P - 1] = b'.';
        }
        digits_back(dst, sign + int_width, int, int_width);
        if let Some(b) = sep {
            dst[width] = b;
        }
        self.len += width + usize::from(sep.is_some());
    }
}

/// `a / p`, out of line (see `exp_digits`).
#[cold]
#[inline(never)]
fn divide(a: f64, p: f64) -> f64 {
    a / p
}

/// The `P + 1` significant digits of `a` > 0 as an integer in [10^P, 10^(P+1)), and the
/// decimal exponent; `None` when std must decide.
#[inline]
fn exp_digits<const P: usize>(a: f64) -> Option<(u64, i32)> {
    if !(a.is_finite() && a >= f64::MIN_POSITIVE) || P > 12 {
        return None;
    }
    let lo = POW10[P];
    let hi = POW10[P + 1];
    // a = m · 2^k with m in [1, 2) (a normal number): log10(a) lies in [k·log10 2, k·log10 2 +
    // 0.302), so this is the decimal exponent or one below it; the steps below settle it.
    let k = ((a.to_bits() >> 52) & 0x7FF) as i32 - 1023;
    let e_approx = f64::from(k) * LOG10_2;
    // floor() without the libm call: |e_approx| < 400, exact as an i32 truncation.
    let mut e = e_approx as i32;
    if f64::from(e) > e_approx {
        e -= 1;
    }
    // `a` scaled to P + 1 digits before the point: a · 10^(P − e); a division only for the
    // rare values above 10^P, kept out of line so the common case never waits for one.
    let scaled = |e: i32| -> Option<f64> {
        let k = P as i32 - e;
        let p = *POW10.get(k.unsigned_abs() as usize)?;
        Some(if k >= 0 { a * p } else { divide(a, p) })
    };
    let mut s = scaled(e)?;
    if s < lo {
        e -= 1;
        s = scaled(e)?;
    } else if s >= hi {
        e += 1;
        s = scaled(e)?;
    }
    let mut n = round_clear(s)?;
    if n as f64 >= hi {
        n /= 10;
        e += 1;
    }
    (n as f64 >= lo && (n as f64) < hi).then_some((n, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The formatters at a precision chosen at run time, after some text already in the line
    /// (a number never depends on what precedes it).
    fn with_prec(v: f64, p: usize, exp: bool) -> String {
        let mut line = Line::new();
        line.extend(b"x,");
        macro_rules! at {
            ($($p:literal)*) => {
                match p {
                    $($p => if exp {
                        line.exp::<$p>(v);
                        line.exp_then::<$p>(v, b';');
                    } else {
                        line.fixed::<$p>(v);
                        line.fixed_then::<$p>(v, b';');
                    },)*
                    _ => unreachable!("precision {p} not under test"),
                }
            };
        }
        at!(0 1 2 3 4 5 6 7 8 9 10 11 12);
        // The number twice, the second time with its separator.
        let text = String::from_utf8(line.as_bytes().to_vec()).expect("ASCII");
        let text = text.strip_prefix("x,").map(str::to_owned).unwrap_or(text);
        let Some(one) = text.strip_suffix(';') else {
            return format!("no separator after {text}");
        };
        let half = one.len() / 2;
        if one.len() % 2 != 0 || one[..half] != one[half..] {
            return format!("not the same twice: {one}");
        }
        one[..half].to_owned()
    }

    fn fixed(v: f64, p: usize) -> String {
        with_prec(v, p, false)
    }

    fn exp(v: f64, p: usize) -> String {
        with_prec(v, p, true)
    }

    #[test]
    fn edge_values_match_std() {
        let vals = [
            0.0,
            -0.0,
            0.125,
            -0.001,
            0.5,
            1.5,
            2.5,
            9.9996e-5,
            9.99999e-6,
            1e-5,
            1e22,
            1e-30,
            123456.0,
            -35.123456789,
            149.16543210987,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            f64::MAX,
        ];
        for v in vals {
            for p in [0, 3, 4, 5, 6, 8, 9] {
                assert_eq!(fixed(v, p), format!("{v:.p$}"), "{v} .{p}");
                assert_eq!(exp(v, p), format!("{v:.p$e}"), "{v} .{p}e");
            }
        }
    }

    #[test]
    fn random_values_at_every_scale_match_std() {
        // An LCG over bit patterns and over "decimal-looking" values (ties and near-ties).
        let mut x = 0x9E37_79B9_7F4A_7C15_u64;
        let mut next = || {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            x
        };
        for i in 0..200_000 {
            let r = next();
            let v = if i % 2 == 0 {
                f64::from_bits(r)
            } else {
                let mant = (r >> 11) as f64 / (1u64 << 53) as f64;
                let exp = (r % 24) as i32 - 12;
                let v = (mant * 1e6).round() / 1e6 * 10f64.powi(exp);
                if r & 1 == 1 {
                    -v
                } else {
                    v
                }
            };
            for p in [3, 4, 5, 6, 8, 9] {
                assert_eq!(fixed(v, p), format!("{v:.p$}"), "{v:e} .{p}");
            }
            assert_eq!(exp(v, 3), format!("{v:.3e}"), "{v:e} .3e");
        }
    }

    #[test]
    fn a_long_line_grows_and_matches_std() {
        let mut line = Line::new();
        let mut want = String::new();
        for i in 0..400 {
            let v = (i as f64 - 200.0) * 1234.56789 + 1e-7 * i as f64;
            line.fixed::<9>(v);
            line.push(b',');
            line.exp::<3>(v);
            line.push(b',');
            want.push_str(&format!("{v:.9},{v:.3e},"));
        }
        line.fixed::<9>(1e300);
        want.push_str(&format!("{:.9}", 1e300));
        assert!(
            line.as_bytes().len() > 1024,
            "the line outgrew its first buffer"
        );
        assert_eq!(
            String::from_utf8(line.as_bytes().to_vec()).expect("ASCII"),
            want
        );
        line.clear();
        line.fixed::<2>(-0.5);
        assert_eq!(line.as_bytes(), format!("{:.2}", -0.5).as_bytes());
    }
}
