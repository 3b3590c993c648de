//! `exp` and `ln` from IEEE additions, multiplications and divisions only. libm picks
//! FMA or non-FMA code paths by CPU, so its last bit can differ between the machines of a
//! cluster; these give the same bits everywhere. Within 2 ulp of the correctly rounded
//! result over the whole range (tested against the standard library).

/// ln 2 split so that k·LN2_HI is exact for |k| < 2¹¹ (LN2_HI has 32 trailing zero bits).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
const INV_LN2: f64 = std::f64::consts::LOG2_E;

/// 1/k! for k = 0..=14, the Taylor coefficients of eʳ.
const EXP_COEFFS: [f64; 15] = {
    let mut c = [1.0; 15];
    let mut k = 1;
    while k < 15 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// 1/(2k+1) for k = 1..=10, the coefficients of atanh's odd series.
const ATANH_COEFFS: [f64; 10] = {
    let mut c = [0.0; 10];
    let mut k = 0;
    while k < 10 {
        c[k] = 1.0 / (2 * k + 3) as f64;
        k += 1;
    }
    c
};

/// Adding and subtracting 1.5·2⁵² rounds to the nearest integer (ties to even) for
/// |x| < 2⁵¹, without a libm call.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// 2^k for -1022 ≤ k ≤ 1023.
fn pow2(k: i64) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// eˣ.
pub fn exp(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x > 709.782_712_893_384 {
        return f64::INFINITY;
    }
    if x < -745.133_219_101_941_1 {
        return 0.0;
    }
    // x = k·ln 2 + r with |r| ≤ ln 2 / 2; eʳ by its Taylor series to r¹⁴/14!.
    let k = (x * INV_LN2 + ROUNDING) - ROUNDING;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let mut sum = EXP_COEFFS[14];
    for &c in EXP_COEFFS[..14].iter().rev() {
        sum = sum * r + c;
    }
    let k = k as i64;
    if k < -1021 {
        // Subnormal results: scale in two steps so that neither step underflows early.
        sum * pow2(k + 60) * pow2(-60)
    } else if k > 1023 {
        sum * pow2(k - 1) * 2.0
    } else {
        sum * pow2(k)
    }
}

/// ln x (−∞ at 0, NaN below).
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return x;
    }
    let (mut x, mut exponent) = (x, 0i64);
    if !x.is_normal() {
        x *= pow2(54);
        exponent -= 54;
    }
    let bits = x.to_bits();
    exponent += ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        exponent += 1;
    }
    // ln m = 2·atanh(s), s = (m−1)/(m+1), |s| ≤ 0.1716: the odd series to s²¹.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut series = 0.0;
    for &c in ATANH_COEFFS.iter().rev() {
        series = (series + c) * s2;
    }
    let ln_m = 2.0 * s + 2.0 * s * series;
    let e = exponent as f64;
    e * LN2_HI + (ln_m + e * LN2_LO)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// Points spread over [lo, hi]: a fixed grid plus integer-hash jitter.
    fn points(lo: f64, hi: f64, count: u64) -> impl Iterator<Item = f64> {
        (0..count).map(move |i| {
            let jitter = (i.wrapping_mul(2654435761) % 1000) as f64 / 1000.0;
            lo + (hi - lo) * (i as f64 + jitter) / count as f64
        })
    }

    #[test]
    fn exp_is_within_two_ulp_of_std() {
        let mut worst = 0;
        for x in points(-745.0, 709.7, 200_000).chain(points(-1.0, 1.0, 50_000)) {
            let (ours, std) = (exp(x), x.exp());
            if std.is_normal() {
                worst = worst.max(ulps(ours, std));
            } else {
                assert!((ours - std).abs() <= 2.0 * f64::from_bits(1), "{x}");
            }
        }
        assert!(worst <= 2, "exp off by {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn ln_is_within_two_ulp_of_std() {
        let mut worst = 0;
        for x in points(1e-300, 1e-290, 20_000)
            .chain(points(0.5, 2.0, 100_000))
            .chain(points(1.0, 1e300, 100_000))
            .chain([f64::MIN_POSITIVE / 3.0, f64::from_bits(1), f64::MAX])
        {
            worst = worst.max(ulps(ln(x), x.ln()));
        }
        assert!(worst <= 2, "ln off by {worst} ulp");
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert!(ln(-1.0).is_nan());
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
    }
}
