//! Fast decimal formatting of `f64` for the CSV, byte-identical to std's `{:.N}` and `{:.Ne}`.
//!
//! std formats the exact binary value, correctly rounded (ties to even), through Grisu with a
//! Dragon4 fallback: exact but slow. Here the value is scaled by an exact power of ten in one
//! rounded f64 multiply (or divide), which is correctly rounded to within half an ulp; when the
//! scaled value is far enough from a rounding tie (.5) the nearest integer of the computed and of
//! the exact product agree, and the digits are printed from that integer. Anything else (near a
//! tie, too large for the bound, tiny exponents, NaN/∞) goes to std, so the output bytes are the
//! same in every case.

use std::io::Write as _;

/// Exact powers of ten representable in f64 (10^22 is the largest exact one).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];
/// Largest scaled magnitude handled here: below 2^40 one ulp is ≤ 2^-12, so the computed
/// product is within 1.2e-4 of the exact one.
const MAX_SCALED: f64 = (1u64 << 40) as f64;
/// Distance from a tie (fraction .5) below which std decides; well above the 1.2e-4 error.
const TIE_GUARD: f64 = 1e-3;

/// Below 2^53 every f64 is exact as an integer part: `x as u64` is `x.floor()` for 0 ≤ x < 2^53.
const EXACT_INT: f64 = (1u64 << 53) as f64;

/// `x` (≥ 0) rounded to the nearest integer if `x`'s fraction is clearly away from .5. The
/// integer part by truncation and the rounding by the fraction (no tie gets here), which is
/// `x.floor()` and `x.round()` without the libm calls.
fn round_clear(x: f64) -> Option<u64> {
    if !(0.0..EXACT_INT).contains(&x) {
        return None;
    }
    let int = x as u64;
    let frac = x - int as f64;
    ((frac - 0.5).abs() > TIE_GUARD).then_some(int + u64::from(frac > 0.5))
}

/// "00" to "99": two decimal digits per table look-up.
const DIGIT_PAIRS: &[u8; 200] = b"\
    0001020304050607080910111213141516171819\
    2021222324252627282930313233343536373839\
    4041424344454647484950515253545556575859\
    6061626364656667686970717273747576777879\
    8081828384858687888990919293949596979899";

/// Fill `slot` with the lowest `slot.len()` decimal digits of `n`, zero-padded, two digits per
/// look-up from the right.
fn write_digits(slot: &mut [u8], mut n: u64) {
    let mut end = slot.len();
    while end >= 2 {
        let pair = 2 * (n % 100) as usize;
        n /= 100;
        slot[end - 2..end].copy_from_slice(&DIGIT_PAIRS[pair..pair + 2]);
        end -= 2;
    }
    if end == 1 {
        slot[0] = b'0' + (n % 10) as u8;
    }
}

/// Number of decimal digits of `n` (1 for 0).
fn decimal_width(n: u64) -> usize {
    let mut width = 1;
    let mut m = n / 10;
    while m > 0 {
        width += 1;
        m /= 10;
    }
    width
}

/// Append `n` in decimal.
fn push_uint(out: &mut Vec<u8>, n: u64) {
    let mut d = [0_u8; 20];
    let width = decimal_width(n);
    write_digits(&mut d[..width], n);
    out.extend_from_slice(&d[..width]);
}

/// Append `v` as `format!("{v:.prec$}")` would (prec ≤ 12).
pub fn push_fixed(out: &mut Vec<u8>, v: f64, prec: usize) {
    let scale = POW10[prec.min(12)];
    let a = v.abs();
    let y = a * scale;
    let n = if prec <= 12 && v.is_finite() && y < MAX_SCALED {
        round_clear(y)
    } else {
        None
    };
    match n {
        Some(n) => push_scaled(out, v.is_sign_negative(), n, prec),
        None => {
            let _ = write!(out, "{v:.prec$}");
        }
    }
}

/// Append the sign, then `n` / 10^prec with `prec` (≤ 12) decimals: built right to left in one
/// buffer (decimals, point, integer part, sign) and appended at once.
fn push_scaled(out: &mut Vec<u8>, negative: bool, n: u64, prec: usize) {
    // 12 decimals + point + 20 integer digits + sign.
    let mut buf = [0_u8; 34];
    let prec = prec.min(12);
    let unit = POW10[prec] as u64;
    let mut at = buf.len();
    if prec > 0 {
        write_digits(&mut buf[at - prec..at], n % unit);
        at -= prec + 1;
        buf[at] = b'.';
    }
    let int = n / unit;
    let width = decimal_width(int);
    write_digits(&mut buf[at - width..at], int);
    at -= width;
    if negative {
        at -= 1;
        buf[at] = b'-';
    }
    out.extend_from_slice(&buf[at..]);
}

/// Append `v` as `format!("{v:.prec$e}")` would (prec ≤ 12).
pub fn push_exp(out: &mut Vec<u8>, v: f64, prec: usize) {
    if let Some((n, e)) = exp_digits(v.abs(), prec) {
        push_scaled(out, v.is_sign_negative(), n, prec);
        out.push(b'e');
        if e < 0 {
            out.push(b'-');
        }
        push_uint(out, u64::from(e.unsigned_abs()));
    } else {
        let _ = write!(out, "{v:.prec$e}");
    }
}

/// The `prec + 1` significant digits of `a` > 0 as an integer in [10^prec, 10^(prec+1)), and the
/// decimal exponent; `None` when std must decide.
fn exp_digits(a: f64, prec: usize) -> Option<(u64, i32)> {
    if !(a.is_finite() && a > 0.0) || prec > 12 {
        return None;
    }
    let lo = POW10[prec];
    let hi = POW10[prec + 1];
    let mut e = a.log10().floor() as i32;
    // `a` scaled to prec + 1 digits before the point: a · 10^(prec − e).
    let scaled = |e: i32| -> Option<f64> {
        let k = prec as i32 - e;
        let p = *POW10.get(k.unsigned_abs() as usize)?;
        Some(if k >= 0 { a * p } else { a / p })
    };
    let mut s = scaled(e)?;
    // log10 can be one off next to a power of ten.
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
    (n as f64 >= lo).then_some((n, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(v: f64, p: usize) -> String {
        let mut s = Vec::new();
        push_fixed(&mut s, v, p);
        String::from_utf8(s).expect("ASCII")
    }

    fn exp(v: f64, p: usize) -> String {
        let mut s = Vec::new();
        push_exp(&mut s, v, p);
        String::from_utf8(s).expect("ASCII")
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
}
