//! Fast text for numbers in the solution writers: the same characters as std's `{}`.
//!
//! std's `Display` for `f64` prints the shortest decimal that reads back to the same bits, never
//! in exponent form (`1e300` prints as `1` and 300 zeros, `1e-7` as `0.0000001`), `-0` for
//! negative zero, `NaN`, `inf` and `-inf`. [`push_f64`] takes the shortest digits from `zmij`
//! (Schubfach/xjb: the same shortest-and-closest digits) and lays them out as std does;
//! `zmij`'s own text differs only in layout (`1.0` for one, `1e300` for large and small
//! magnitudes). The tests compare with `format!("{}")` over random bit patterns of every
//! exponent, subnormals, integers and the special values.

/// Append `v` to `out` exactly as `write!(out, "{v}")` would.
pub fn push_f64(out: &mut String, v: f64) {
    if !v.is_finite() {
        out.push_str(if v.is_nan() {
            "NaN"
        } else if v > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v);
    if let Some((k, q)) = halfway(v) {
        // v = (k / 2) 10^q exactly: when zmij's digits are the lower of the two equally near
        // shortest candidates (it rounds half to even), std's are the upper one.
        let (neg, digits, exp) = decimal(s);
        if (digits, exp) == trimmed((k - 1) / 2, q) {
            let (digits, exp) = trimmed(k.div_ceil(2), q);
            return push_digits(out, neg, digits, exp);
        }
    }
    if !has_exponent(s.as_bytes()) {
        // zmij's plain form is std's, except that integers end in ".0".
        out.push_str(s.strip_suffix(".0").unwrap_or(s));
    } else {
        let (neg, digits, exp) = decimal(s);
        push_digits(out, neg, digits, exp);
    }
}

/// Whether zmij's text is its exponent form: an `e` then 1 to 3 digits, maybe after a `-`, so
/// 2 to 5 bytes from the end (`e5`, `e-324`); its plain form has none. Four compares, no search.
fn has_exponent(b: &[u8]) -> bool {
    let at = |k: usize| b.len() >= k && b[b.len() - k] == b'e';
    at(2) | at(3) | at(4) | at(5)
}

/// Append `u` as `write!(out, "{u}")` would.
pub fn push_u32(out: &mut String, u: u32) {
    out.push_str(itoa::Buffer::new().format(u));
}

/// When `|v|` is exactly `(k / 2) 10^q` for an odd `k` (a decimal ending in 5, which may lie
/// halfway between two shortest candidates): `(k, q)`. With `|v| = m 2^e`, `m` odd, that needs
/// `q = e + 1` and `k = m 5^-q` (q < 0) or `m = k 5^q` (q ≥ 0).
fn halfway(v: f64) -> Option<(u64, i32)> {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1 << 52) - 1);
    let (mut m, mut e) = if biased == 0 {
        (frac, -1074)
    } else {
        (frac | 1 << 52, biased - 1075)
    };
    if m == 0 {
        return None;
    }
    let t = m.trailing_zeros();
    m >>= t;
    e += t as i32;
    let q = e + 1;
    // 5^28 > 2^64: `checked_pow` below would overflow (the same `None`, found sooner).
    if !(-27..=27).contains(&q) {
        return None;
    }
    let k = if q < 0 {
        5u64.checked_pow(q.unsigned_abs())?.checked_mul(m)?
    } else {
        let p = 5u64.checked_pow(q.unsigned_abs())?;
        if !m.is_multiple_of(p) {
            return None;
        }
        m / p
    };
    Some((k, q))
}

/// `digits 10^exp` without trailing zeros in `digits`.
fn trimmed(mut digits: u64, mut exp: i32) -> (u64, i32) {
    while digits != 0 && digits.is_multiple_of(10) {
        digits /= 10;
        exp += 1;
    }
    (digits, exp)
}

/// zmij's text `[-]d[.ddd][e±n]` as (negative, digits, exponent): `digits 10^exponent`, trimmed.
fn decimal(s: &str) -> (bool, u64, i32) {
    let (neg, s) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s),
    };
    let (mantissa, mut exp) = match s.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (s, 0),
    };
    let mut digits = 0u64;
    let mut after_point = false;
    for b in mantissa.bytes() {
        if b == b'.' {
            after_point = true;
        } else {
            digits = digits * 10 + u64::from(b - b'0');
            exp -= i32::from(after_point);
        }
    }
    let (digits, exp) = trimmed(digits, exp);
    (neg, digits, exp)
}

/// `[-]digits 10^exp` laid out as std does: no exponent, no trailing zeros after a point.
fn push_digits(out: &mut String, neg: bool, digits: u64, exp: i32) {
    if neg {
        out.push('-');
    }
    let mut buf = itoa::Buffer::new();
    let text = buf.format(digits);
    let n = text.len() as i64;
    // Digits before the decimal point.
    let point = n + i64::from(exp);
    if digits == 0 {
        out.push('0');
    } else if point <= 0 {
        out.push_str("0.");
        out.extend(std::iter::repeat_n('0', (-point) as usize));
        out.push_str(text);
    } else if point >= n {
        out.push_str(text);
        out.extend(std::iter::repeat_n('0', (point - n) as usize));
    } else {
        let (int, frac) = text.split_at(point as usize);
        out.push_str(int);
        out.push('.');
        out.push_str(frac);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ours(v: f64) -> String {
        let mut s = String::new();
        push_f64(&mut s, v);
        s
    }

    #[test]
    fn special_values_and_edges_match_std() {
        let edges = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            100.0,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e23,
            1e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            -5e-324,
            1e-5,
            1e-6,
            1e-7,
            1.5e-300,
            123456789012345680.0,
            0.000123,
            9007199254740993.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for v in edges {
            assert_eq!(ours(v), format!("{v}"), "bits {:#018x}", v.to_bits());
        }
        for u in [0, 1, 9, 10, 99, 4_294_967_295] {
            let mut s = String::new();
            push_u32(&mut s, u);
            assert_eq!(s, format!("{u}"));
        }
    }

    #[test]
    fn every_power_of_two_and_ten_matches_std() {
        for e in -1074..=1023 {
            let v = 2f64.powi(e);
            assert_eq!(ours(v), format!("{v}"), "2^{e}");
            let p = format!("1e{e}").parse::<f64>().unwrap_or(0.0);
            assert_eq!(ours(p), format!("{p}"), "1e{e}");
        }
    }

    #[test]
    fn integers_match_std() {
        for i in (-100_000i64..100_000).chain((1..64).map(|k| 1i64 << k)) {
            let v = i as f64;
            assert_eq!(ours(v), format!("{v}"));
        }
    }

    /// By hand (`cargo test --release -p landfix-core --lib fmt_f64 -- --ignored`): 10^8 bit
    /// patterns from a fixed xorshift sequence, half of them anywhere, half with few mantissa
    /// bits (where exact halfway decimals live).
    #[test]
    #[ignore = "a long run by hand"]
    fn a_hundred_million_bit_patterns_match_std() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..100_000_000u64 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let bits = if i % 2 == 0 {
                x
            } else {
                x & !((1u64 << (x % 52)) - 1)
            };
            let v = f64::from_bits(bits);
            assert_eq!(ours(v), format!("{v}"), "bits {bits:#018x}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200_000))]
        // Any bit pattern: every exponent (subnormals, the largest), both signs, NaN payloads.
        #[test]
        fn any_bit_pattern_matches_std(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(ours(v), format!("{}", v));
        }

        // The magnitudes the solution columns hold, at full precision.
        #[test]
        fn solution_magnitudes_match_std(m in -1.0e7f64..1.0e7, e in -12i32..8) {
            let v = m * 10f64.powi(e);
            prop_assert_eq!(ours(v), format!("{}", v));
        }

        // Few-digit decimals (the sensors' resolutions) and their neighbours.
        #[test]
        fn short_decimals_match_std(i in -10_000_000i64..10_000_000, e in 0i32..10, ulps in -2i64..3) {
            let v = f64::from_bits(((i as f64) / 10f64.powi(e)).to_bits().wrapping_add(ulps as u64));
            prop_assert_eq!(ours(v), format!("{}", v));
        }
    }
}
