//! Exact-enough references for detmath: each function at 192 bits with astro-float, and
//! the distance of a double from it in units in the last place of the exact result.

// powi sizes an error here; nothing of it feeds a fitness.
#![allow(clippy::disallowed_methods, dead_code)]

use astro_float::{BigFloat, Consts, RoundingMode, Sign};

const PRECISION: usize = 192;
const ROUNDING: RoundingMode = RoundingMode::ToEven;

/// The functions detmath provides, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    Exp,
    Ln,
    Tanh,
    Logistic,
    Sin,
    Cos,
}

impl Function {
    pub const ALL: [Function; 6] = [
        Function::Exp,
        Function::Ln,
        Function::Tanh,
        Function::Logistic,
        Function::Sin,
        Function::Cos,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Function::Exp => "exp",
            Function::Ln => "ln",
            Function::Tanh => "tanh",
            Function::Logistic => "logistic",
            Function::Sin => "sin",
            Function::Cos => "cos",
        }
    }

    pub fn ours(self) -> fn(f64) -> f64 {
        use eant_common::detmath;
        match self {
            Function::Exp => detmath::exp,
            Function::Ln => detmath::ln,
            Function::Tanh => detmath::tanh,
            Function::Logistic => detmath::logistic,
            Function::Sin => detmath::sin,
            Function::Cos => detmath::cos,
        }
    }

    /// The platform's libm (for the logistic, libm's exp in the stable form: 1/(1 + e^(−x))
    /// for x ≥ 0, eˣ/(1 + eˣ) below).
    #[allow(clippy::disallowed_methods)]
    pub fn libm(self) -> fn(f64) -> f64 {
        match self {
            Function::Exp => f64::exp,
            Function::Ln => f64::ln,
            Function::Tanh => f64::tanh,
            Function::Logistic => |x| {
                if x >= 0.0 {
                    1.0 / (1.0 + (-x).exp())
                } else {
                    let e = x.exp();
                    e / (1.0 + e)
                }
            },
            Function::Sin => f64::sin,
            Function::Cos => f64::cos,
        }
    }
}

/// One thread's reference calculator (astro-float caches π and friends in `Consts`).
pub struct Reference {
    consts: Consts,
}

impl Default for Reference {
    fn default() -> Self {
        Reference {
            consts: Consts::new().expect("astro-float constants"),
        }
    }
}

/// x exactly (astro-float 0.9's `from_f64` halves subnormals, so they go through a
/// normal multiple).
fn big(x: f64) -> BigFloat {
    if x != 0.0 && !x.is_normal() && x.is_finite() {
        let scale = 2f64.powi(600);
        BigFloat::from_f64(x * scale, PRECISION).div(
            &BigFloat::from_f64(scale, PRECISION),
            PRECISION,
            ROUNDING,
        )
    } else {
        BigFloat::from_f64(x, PRECISION)
    }
}

/// A BigFloat's value as the nearest-ish double (its top 64 bits, rounded once): enough
/// to size an error, and exact for values that are doubles.
fn approximate(v: &BigFloat) -> f64 {
    let Some((words, _, sign, exponent, _)) = v.as_raw_parts() else {
        return f64::NAN;
    };
    let top = words.last().copied().unwrap_or(0);
    let magnitude = top as f64 * 2f64.powi(exponent - 64);
    if sign == Sign::Neg {
        -magnitude
    } else {
        magnitude
    }
}

impl Reference {
    pub fn value(&mut self, f: Function, x: f64) -> BigFloat {
        let (p, rm) = (PRECISION, ROUNDING);
        let big = big(x);
        let cc = &mut self.consts;
        match f {
            Function::Exp => big.exp(p, rm, cc),
            Function::Ln => big.ln(p, rm, cc),
            Function::Tanh => big.tanh(p, rm, cc),
            Function::Logistic => {
                let e = big.neg().exp(p, rm, cc);
                let one = BigFloat::from_f64(1.0, p);
                one.div(&one.add(&e, p, rm), p, rm)
            }
            Function::Sin => big.sin(p, rm, cc),
            Function::Cos => big.cos(p, rm, cc),
        }
    }

    /// |y − f(x)| in units in the last place of f(x) (the spacing of doubles in the
    /// binade of the exact value; 2⁻¹⁰⁷⁴ for subnormal ones). Infinite if y is not finite
    /// while f(x) is, and 0 for a NaN y where f(x) is NaN.
    pub fn ulp_error(&mut self, f: Function, x: f64, y: f64) -> f64 {
        let exact = self.value(f, x);
        if exact.is_nan() {
            return if y.is_nan() { 0.0 } else { f64::INFINITY };
        }
        if exact.is_inf_pos() || exact.is_inf_neg() {
            let same = y.is_infinite() && (y > 0.0) == exact.is_inf_pos();
            return if same { 0.0 } else { f64::INFINITY };
        }
        if !y.is_finite() {
            return f64::INFINITY;
        }
        if exact.is_zero() {
            return if y == 0.0 { 0.0 } else { f64::INFINITY };
        }
        let diff = big(y).sub(&exact, PRECISION, ROUNDING);
        if diff.is_zero() {
            return 0.0;
        }
        let exponent = exact.exponent().expect("a finite value");
        // |exact| ∈ [2^(e−1), 2^e): its ulp is 2^(e−53), never below the subnormal one.
        let ulp_exponent = (exponent - 53).max(-1074);
        let diff_exponent = diff.exponent().expect("a finite value");
        let top = diff
            .mantissa_digits()
            .and_then(|w| w.last().copied())
            .unwrap_or(0) as f64;
        (top * 2f64.powi(diff_exponent - 64 - ulp_exponent)).abs()
    }

    /// f(x) rounded to a double, approximately (see `approximate`).
    pub fn approx(&mut self, f: Function, x: f64) -> f64 {
        approximate(&self.value(f, x))
    }
}

/// How the points of one function are spread: (share of the points, region).
#[derive(Clone, Copy, Debug)]
pub enum Region {
    /// Evenly over [lo, hi].
    Linear(f64, f64),
    /// Log-evenly over [lo, hi] (both > 0), with both signs when `signed`.
    Log(f64, f64, bool),
}

/// The regions a function is measured over: its whole domain, where it matters most, and
/// the tiny arguments near 0.
pub fn regions(f: Function) -> Vec<(f64, Region)> {
    use Region::*;
    match f {
        Function::Exp => vec![
            (0.4, Linear(-745.13, 709.78)),
            (0.3, Linear(-1.0, 1.0)),
            (0.3, Log(1e-300, 1.0, true)),
        ],
        Function::Ln => vec![
            (0.5, Log(f64::from_bits(1), f64::MAX, false)),
            (0.3, Linear(0.5, 2.0)),
            (0.2, Linear(0.999, 1.001)),
        ],
        Function::Tanh => vec![
            (0.4, Linear(-25.0, 25.0)),
            (0.3, Linear(-1.0, 1.0)),
            (0.3, Log(1e-300, 1.0, true)),
        ],
        Function::Logistic => vec![
            (0.4, Linear(-745.0, 40.0)),
            (0.3, Linear(-5.0, 5.0)),
            (0.3, Log(1e-300, 1.0, true)),
        ],
        Function::Sin | Function::Cos => vec![
            (0.4, Linear(-10.0, 10.0)),
            (0.2, Linear(-1.1e6, 1.1e6)),
            (0.2, Log(1e6, f64::MAX, true)),
            (0.2, Log(1e-300, 1.0, true)),
        ],
    }
}

/// The arguments where functions go wrong: signed zeros, subnormals, the largest
/// doubles, thresholds of the implementation, multiples of π/2 and their neighbours.
pub fn edge_cases(f: Function) -> Vec<f64> {
    let mut xs = vec![
        0.0,
        -0.0,
        f64::from_bits(1),
        -f64::from_bits(1),
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 3.0,
        1e-300,
        1.0 / (1u64 << 27) as f64,
        1.0,
        -1.0,
        0.125,
        0.124_999_999_999_999_99,
        0.5,
        2.0,
        22.0,
        40.0,
        -40.0,
        700.0,
        -700.0,
        709.78,
        -708.4,
        -745.0,
        1_048_576.0,
        1_048_575.999_999_999_9,
        1e22,
        1e300,
        f64::MAX,
        -f64::MAX,
    ];
    for k in 1..200 {
        let m = k as f64 * std::f64::consts::FRAC_PI_2;
        xs.extend([
            m,
            f64::from_bits(m.to_bits() + 1),
            f64::from_bits(m.to_bits() - 1),
        ]);
    }
    xs.retain(|&x| match f {
        Function::Ln => x >= 0.0,
        Function::Exp => x <= 709.78,
        _ => true,
    });
    xs
}

/// `count` points over `regions`, point `i` of a region at a fixed grid position plus an
/// integer-hash jitter (deterministic, no generator state).
pub fn points(f: Function, count: usize) -> Vec<f64> {
    let mut xs = Vec::with_capacity(count);
    for (share, region) in regions(f) {
        let n = ((count as f64) * share) as usize;
        for i in 0..n {
            let jitter = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 11;
            let t = (i as f64 + jitter as f64 / (1u64 << 53) as f64) / n as f64;
            xs.push(match region {
                Region::Linear(lo, hi) => lo + (hi - lo) * t,
                Region::Log(lo, hi, signed) => {
                    let (a, b) = (lo.log2(), hi.log2());
                    let v = (a + (b - a) * t).exp2();
                    if signed && i % 2 == 1 { -v } else { v }
                }
            });
        }
    }
    xs
}
