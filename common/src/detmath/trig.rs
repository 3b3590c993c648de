//! sin and cos: x reduced to r = x − q·π/2 with |r| ≤ π/4, carried as a double-double,
//! then Taylor polynomials on r. Below 2²⁰ the reduction subtracts π/2 in four parts
//! (Cody and Waite); above, it multiplies by 1,280 bits of 2/π in integer arithmetic
//! (Payne and Hanek), so even sin(1e300) is right to the last bit.

use super::tables::*;
use super::{INVERSE_FACTORIALS, ROUNDING, ROUNDING_BITS, estrin8, select, two_product, two_sum};

/// Below this |x| sin(x) rounds to x and cos(x) to 1.
const TINY: f64 = 1.0 / (1u64 << 27) as f64;
/// Up to here q < 2²⁰, so q times each 33-bit part of π/2 is exact.
const MEDIUM_LIMIT: f64 = (1u64 << 20) as f64;

/// sin(r + r_lo) for |r| ≤ π/4 + ε and |r_lo| ≤ ulp(r): Taylor to r¹⁷/17! (the next term
/// is below 2⁻⁶³).
#[inline(always)]
fn sin_kernel(r: f64, r_lo: f64) -> f64 {
    let f = &INVERSE_FACTORIALS;
    let z = r * r;
    let s = z * estrin8(z, &[-f[3], f[5], -f[7], f[9], -f[11], f[13], -f[15], f[17]]);
    // sin(r + δ) ≈ sin r + δ·(1 − r²/2).
    r + (r * s + r_lo * (1.0 - 0.5 * z))
}

/// cos(r + r_lo) for |r| ≤ π/4 + ε: 1 − r²/2 with r² exact and the rounding of the
/// subtraction carried, then Taylor to r¹⁸/18!.
#[inline(always)]
fn cos_kernel(r: f64, r_lo: f64) -> f64 {
    let f = &INVERSE_FACTORIALS;
    let (z, z_lo) = two_product(r, r);
    let half = 0.5 * z;
    let w = 1.0 - half;
    let w_lost = (1.0 - w) - half;
    let c = (z * z)
        * estrin8(
            z,
            &[f[4], -f[6], f[8], -f[10], f[12], -f[14], f[16], -f[18]],
        );
    // cos(r + δ) ≈ cos r − δ·r.
    w + (((w_lost - 0.5 * z_lo) + c) - r * r_lo)
}

/// x = q·π/2 + (r + r_lo) for |x| < 2²⁰; branch-free. Returns q mod 4.
#[inline(always)]
fn reduce_medium(x: f64) -> (u64, f64, f64) {
    let shifted = x * TWO_OVER_PI + ROUNDING;
    let q = shifted - ROUNDING;
    let quadrant = shifted.to_bits().wrapping_sub(ROUNDING_BITS) & 3;
    // Both steps are exact: q·PIO2_1 has at most 53 bits and lies within a factor 2 of x.
    let t = x - q * PIO2_1;
    let (hi, lo) = two_sum(t, -(q * PIO2_2));
    let lo = (lo - q * PIO2_3) - q * PIO2_4;
    let (r, r_lo) = two_sum(hi, lo);
    (quadrant, r, r_lo)
}

/// 64 bits of 2/π starting at bit `index` (1-based, after the binary point).
fn two_over_pi_bits(index: usize) -> u64 {
    let (limb, shift) = ((index - 1) / 64, (index - 1) % 64);
    let high = TWO_OVER_PI_BITS[limb] << shift;
    if shift == 0 {
        high
    } else {
        high | (TWO_OVER_PI_BITS[limb + 1] >> (64 - shift))
    }
}

/// 64 bits of a 256-bit little-endian number starting at bit `offset`.
fn bits_at(limbs: &[u64; 4], offset: usize) -> u64 {
    let (limb, shift) = (offset / 64, offset % 64);
    let low = limbs.get(limb).copied().unwrap_or(0) >> shift;
    if shift == 0 {
        low
    } else {
        low | (limbs.get(limb + 1).copied().unwrap_or(0) << (64 - shift))
    }
}

/// x = q·π/2 + (r + r_lo) for finite |x| ≥ 2²⁰ (Payne–Hanek). Returns q mod 4.
fn reduce_large(x: f64) -> (u64, f64, f64) {
    let bits = x.to_bits();
    // |x| = mantissa · 2^exponent, with a 53-bit integer mantissa.
    let mantissa = (bits & ((1 << 52) - 1)) | (1 << 52);
    let exponent = ((bits >> 52) & 0x7ff) as i64 - 1075;
    // Bits i of 2/π with exponent − i ≥ 2 add multiples of 4 to x·2/π: start after them.
    let first = (exponent - 1).max(1) as usize;
    let window = [
        two_over_pi_bits(first + 128),
        two_over_pi_bits(first + 64),
        two_over_pi_bits(first),
    ];
    // The 245-bit product mantissa · window, little-endian.
    let mut product = [0u64; 4];
    let mut carry: u128 = 0;
    for (limb, &w) in product.iter_mut().zip(&window) {
        let t = u128::from(mantissa) * u128::from(w) + carry;
        *limb = t as u64;
        carry = t >> 64;
    }
    product[3] = carry as u64;
    // x·2/π = product · 2^(exponent − first − 191): the binary point sits at bit `point`.
    let point = (first as i64 + 191 - exponent) as usize;
    let mut quadrant = bits_at(&product, point) & 3;
    let fraction = (u128::from(bits_at(&product, point - 64)) << 64)
        | u128::from(bits_at(&product, point - 128));
    // Round to the nearest quadrant: a fraction of one half or more counts from the next.
    let (negative, magnitude) = if fraction >= 1 << 127 {
        quadrant = (quadrant + 1) & 3;
        (true, fraction.wrapping_neg())
    } else {
        (false, fraction)
    };
    // The fraction (at most 2¹²⁷) as a double-double, then times π/2.
    let hi = magnitude as f64;
    let lo = (magnitude as i128 - hi as u128 as i128) as f64;
    let scale = f64::from_bits((1023 - 128) << 52);
    let (hi, lo) = (hi * scale, lo * scale);
    let (p, p_err) = two_product(hi, PIO2_HI);
    let (r, r_lo) = two_sum(p, p_err + (hi * PIO2_LO + lo * PIO2_HI));
    let (r, r_lo) = if negative { (-r, -r_lo) } else { (r, r_lo) };
    if x < 0.0 {
        ((4 - quadrant) & 3, -r, -r_lo)
    } else {
        (quadrant, r, r_lo)
    }
}

#[inline(always)]
fn reduce(x: f64) -> (u64, f64, f64) {
    if x.abs() < std::f64::consts::FRAC_PI_4 {
        // What `reduce_medium` gives here (q = 0, exactly x), without its work.
        (0, x, 0.0)
    } else if x.abs() < MEDIUM_LIMIT {
        reduce_medium(x)
    } else if x.is_finite() {
        reduce_large(x)
    } else {
        (0, f64::NAN, f64::NAN)
    }
}

/// ±v by quadrant: sin(q·π/2 + r) is sin r, cos r, −sin r, −cos r for q = 0, 1, 2, 3.
#[inline(always)]
fn by_quadrant(quadrant: u64, sin_r: f64, cos_r: f64) -> f64 {
    let v = select(quadrant & 1 == 0, sin_r, cos_r);
    select(quadrant & 2 == 0, v, -v)
}

/// sin(quadrant·π/2 + r + r_lo), computing only the kernel the quadrant needs.
#[inline(always)]
fn sin_in_quadrant(quadrant: u64, r: f64, r_lo: f64) -> f64 {
    let v = if quadrant & 1 == 1 {
        cos_kernel(r, r_lo)
    } else {
        sin_kernel(r, r_lo)
    };
    select(quadrant & 2 == 0, v, -v)
}

/// sin x.
#[inline]
pub fn sin(x: f64) -> f64 {
    let (quadrant, r, r_lo) = reduce(x);
    let y = sin_in_quadrant(quadrant, r, r_lo);
    select(x.abs() < TINY, x, select(x.is_finite(), y, f64::NAN))
}

/// cos x = sin(x + π/2).
#[inline]
pub fn cos(x: f64) -> f64 {
    let (quadrant, r, r_lo) = reduce(x);
    let y = sin_in_quadrant((quadrant + 1) & 3, r, r_lo);
    select(x.abs() < TINY, 1.0, select(x.is_finite(), y, f64::NAN))
}

/// Below this |x| the reduction is exact and empty: q = 0, r = x, r_lo = 0.
pub const SMALL_ANGLE_LIMIT: f64 = std::f64::consts::FRAC_PI_4;

/// `sincos(x)` for |x| < [`SMALL_ANGLE_LIMIT`], with no branch, so that loops over lanes
/// vectorise: the same kernels and selects as `sincos` with its reduction's
/// (q, r, r_lo) = (0, x, 0). Outside that range the result is meaningless.
#[inline(always)]
pub fn sincos_small_angle(x: f64) -> (f64, f64) {
    let (s, c) = (sin_kernel(x, 0.0), cos_kernel(x, 0.0));
    let tiny = x.abs() < TINY;
    (select(tiny, x, s), select(tiny, 1.0, c))
}

/// (sin x, cos x) from one reduction: the same bits as `sin` and `cos`.
#[inline]
pub fn sincos(x: f64) -> (f64, f64) {
    let (quadrant, r, r_lo) = reduce(x);
    let (s, c) = (sin_kernel(r, r_lo), cos_kernel(r, r_lo));
    let sin_x = by_quadrant(quadrant, s, c);
    let cos_x = by_quadrant((quadrant + 1) & 3, s, c);
    let finite = x.is_finite();
    let tiny = x.abs() < TINY;
    (
        select(tiny, x, select(finite, sin_x, f64::NAN)),
        select(tiny, 1.0, select(finite, cos_x, f64::NAN)),
    )
}
