// The comparisons with libm are the point of these tests.
#![allow(clippy::disallowed_methods)]

use super::*;
use crate::simd::Kernel;

/// Points spread over [lo, hi]: a fixed grid plus integer-hash jitter.
fn points(lo: f64, hi: f64, count: u64) -> impl Iterator<Item = f64> {
    (0..count).map(move |i| {
        let jitter = (i.wrapping_mul(2_654_435_761) % 1000) as f64 / 1000.0;
        lo + (hi - lo) * (i as f64 + jitter) / count as f64
    })
}

/// The worst distance from libm over `xs`, with the point where it happened.
fn worst_against(
    ours: fn(f64) -> f64,
    libm: fn(f64) -> f64,
    xs: impl Iterator<Item = f64>,
) -> (u64, f64) {
    xs.map(|x| (ulp_distance(ours(x), libm(x)), x))
        .max_by_key(|&(u, _)| u)
        .unwrap_or((0, 0.0))
}

fn assert_near_libm(name: &str, ours: fn(f64) -> f64, libm: fn(f64) -> f64, xs: Vec<f64>) {
    let (worst, at) = worst_against(ours, libm, xs.into_iter());
    assert!(worst <= 2, "{name} is {worst} ulp from libm at {at:e}");
}

/// Signed values, small and large, with their negatives.
fn symmetric(values: impl Iterator<Item = f64>) -> Vec<f64> {
    values.flat_map(|x| [x, -x]).collect()
}

#[test]
fn exp_is_within_two_ulp_of_libm_and_handles_the_edges() {
    let xs = points(-745.0, 709.7, 200_000)
        .chain(points(-1.0, 1.0, 50_000))
        .chain(points(-1e-10, 1e-10, 1000))
        .collect();
    assert_near_libm("exp", exp, f64::exp, xs);
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(-0.0), 1.0);
    assert_eq!(exp(f64::NEG_INFINITY), 0.0);
    assert_eq!(exp(f64::INFINITY), f64::INFINITY);
    assert!(ulp_distance(exp(709.782_712_893_384), 709.782_712_893_384f64.exp()) <= 1);
    assert_eq!(exp(709.79), f64::INFINITY);
    assert_eq!(exp(-745.2), 0.0);
    assert_eq!(exp(-745.13), f64::from_bits(1));
    assert!(exp(f64::NAN).is_nan());
}

#[test]
fn ln_is_within_two_ulp_of_libm_and_handles_the_edges() {
    let xs = points(1e-300, 1e-290, 20_000)
        .chain(points(0.5, 2.0, 100_000))
        .chain(points(1.0, 1e300, 100_000))
        .chain([f64::MIN_POSITIVE / 3.0, f64::from_bits(1), f64::MAX])
        .collect();
    assert_near_libm("ln", ln, f64::ln, xs);
    assert_eq!(ln(1.0), 0.0);
    assert_eq!(ln(0.0), f64::NEG_INFINITY);
    assert_eq!(ln(-0.0), f64::NEG_INFINITY);
    assert!(ln(-1.0).is_nan());
    assert!(ln(f64::NAN).is_nan());
    assert_eq!(ln(f64::INFINITY), f64::INFINITY);
}

#[test]
fn tanh_and_logistic_are_within_two_ulp_of_libm_and_handle_the_edges() {
    let xs = symmetric(
        points(0.0, 1.0, 100_000)
            .chain(points(1.0, 25.0, 100_000))
            .chain(points(0.0, 1e-6, 1000))
            .chain([
                1e-300,
                f64::from_bits(1),
                0.125,
                0.124_999_999_999_999_99,
                22.0,
            ]),
    );
    assert_near_libm("tanh", tanh, f64::tanh, xs.clone());
    let libm_logistic: fn(f64) -> f64 = |x| 1.0 / (1.0 + (-x).exp());
    // 1/(1 + e^(−x)) itself rounds twice, so it is held to 2 ulp only where e^(−x) is
    // small and its rounding cannot matter much: x > −1.
    assert_near_libm(
        "logistic",
        logistic,
        libm_logistic,
        xs.iter().copied().filter(|&x| x > -1.0).collect(),
    );
    for x in [0.0, -0.0, 1e-300, -1e-300, f64::from_bits(1)] {
        assert_eq!(
            tanh(x).to_bits(),
            x.to_bits(),
            "tanh({x:e}) keeps x and its sign"
        );
    }
    assert_eq!(tanh(f64::INFINITY), 1.0);
    assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
    assert_eq!(tanh(1e300), 1.0);
    assert!(tanh(f64::NAN).is_nan());
    assert_eq!(logistic(0.0), 0.5);
    assert_eq!(logistic(f64::INFINITY), 1.0);
    assert_eq!(logistic(f64::NEG_INFINITY), 0.0);
    assert_eq!(logistic(800.0), 1.0);
    assert_eq!(logistic(-800.0), 0.0);
    // Deep in the tail σ(x) = eˣ, subnormals included.
    for x in [-50.0, -300.0, -709.5, -740.0] {
        assert_eq!(logistic(x), exp(x), "logistic({x})");
    }
    assert!(logistic(f64::NAN).is_nan());
}

#[test]
fn sin_and_cos_are_within_two_ulp_of_libm_over_small_medium_and_huge_arguments() {
    let xs = symmetric(
        points(0.0, 7.0, 200_000)
            .chain(points(7.0, 1e5, 50_000))
            .chain(points(1e5, 1e6, 10_000))
            .chain(points(1e6, 1e22, 10_000))
            .chain(
                (0..2000)
                    .map(|i| f64::from_bits(0x4340_0000_0000_0000 + i * 0x0010_0000_0000_0000 / 4)),
            )
            .chain([
                1e300,
                f64::MAX,
                1_048_576.0,
                1_048_575.999_999_999_9,
                1e-8,
                1e-300,
            ]),
    );
    assert_near_libm("sin", sin, f64::sin, xs.clone());
    assert_near_libm("cos", cos, f64::cos, xs.clone());
    // Near multiples of π/2, where the reduction cancels most digits.
    let near_multiples: Vec<f64> = (1..20_000)
        .flat_map(|k| {
            let m = k as f64 * std::f64::consts::FRAC_PI_2;
            [
                m,
                f64::from_bits(m.to_bits() + 1),
                f64::from_bits(m.to_bits() - 1),
            ]
        })
        .collect();
    assert_near_libm("sin", sin, f64::sin, near_multiples.clone());
    assert_near_libm("cos", cos, f64::cos, near_multiples);
    for x in [
        0.0,
        -0.0,
        1e-300,
        -1e-300,
        f64::from_bits(1),
        -f64::from_bits(1),
    ] {
        assert_eq!(
            sin(x).to_bits(),
            x.to_bits(),
            "sin({x:e}) keeps x and its sign"
        );
        assert_eq!(cos(x), 1.0);
    }
    for x in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
        assert!(sin(x).is_nan() && cos(x).is_nan() && sincos(x).0.is_nan());
    }
    for &x in &xs {
        assert_eq!(sincos(x), (sin(x), cos(x)), "sincos({x:e})");
    }
}

#[test]
fn powi_multiplies_in_binary_order() {
    assert_eq!(powi(3.0, 0), 1.0);
    assert_eq!(powi(3.0, 5), 243.0);
    assert_eq!(powi(0.5, 1074), f64::from_bits(1));
    assert_eq!(powi(-1.5, 9), -38.443_359_375);
    // The bits of binary powering, which compiler-rt's `__powidf2` gives at run time too;
    // they are literals because LLVM folds `f64::powi` of constants in its own way (a
    // release build gives ...373 here), which is why `powi` exists.
    assert_eq!(powi(0.999, 1000), 0.367_695_424_770_966_95);
    assert_eq!(powi(1.000_1, 77), 1.007_729_333_285_522_6);
}

/// Every function on every kernel this CPU runs gives the scalar bits, special values
/// included, over slices long enough to hit the vector loops and their remainders.
#[test]
fn every_kernel_gives_the_scalar_bits() {
    let mut xs: Vec<f64> = symmetric(points(0.0, 30.0, 4001).chain(points(0.0, 0.2, 1001)).chain(
        [
            0.0,
            1e-300,
            f64::from_bits(1),
            1e300,
            f64::INFINITY,
            1e7,
            745.5,
        ],
    ));
    xs.push(f64::NAN);
    type Case = (&'static str, fn(f64) -> f64, fn(Kernel, &mut [f64]));
    let scalars: [Case; 6] = [
        ("tanh", tanh, lanes::tanh),
        ("logistic", logistic, lanes::logistic),
        ("exp", exp, lanes::exp),
        ("ln", ln, lanes::ln),
        ("sin", sin, lanes::sin),
        ("cos", cos, lanes::cos),
    ];
    let kernels = Kernel::supported();
    assert!(kernels.contains(&Kernel::Portable));
    for (name, scalar, lane_form) in scalars {
        let expected: Vec<u64> = xs.iter().map(|&x| scalar(x).to_bits()).collect();
        for &kernel in &kernels {
            let mut values = xs.clone();
            lane_form(kernel, &mut values);
            let got: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
            assert!(
                got == expected,
                "{name} on {kernel} differs from the scalar form"
            );
        }
    }
    for &kernel in &kernels {
        let (mut s, mut c) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        lanes::sincos(kernel, &xs, &mut s, &mut c);
        for (i, &x) in xs.iter().enumerate() {
            assert_eq!(s[i].to_bits(), sin(x).to_bits(), "sincos on {kernel}");
            assert_eq!(c[i].to_bits(), cos(x).to_bits(), "sincos on {kernel}");
        }
    }
}

/// The branch-free small-angle form is `sincos` itself wherever it applies: both signs of
/// zero, subnormals, both sides of the tiny threshold and up to the last double below π/4.
#[test]
fn the_small_angle_sincos_gives_the_general_bits_below_a_quarter_pi() {
    let below_limit = f64::from_bits(SMALL_ANGLE_LIMIT.to_bits() - 1);
    let tiny = 1.0 / (1u64 << 27) as f64;
    let mut xs = symmetric(points(0.0, below_limit, 20_001).chain([
        0.0,
        f64::from_bits(1),
        1e-300,
        f64::MIN_POSITIVE,
        f64::from_bits(tiny.to_bits() - 1),
        tiny,
        f64::from_bits(tiny.to_bits() + 1),
        below_limit,
    ]));
    xs.extend(points(0.0, 0.63, 5_001));
    for x in xs {
        let (s, c) = sincos_small_angle(x);
        let (s_ref, c_ref) = sincos(x);
        assert_eq!(
            (s.to_bits(), c.to_bits()),
            (s_ref.to_bits(), c_ref.to_bits()),
            "at {x:e}"
        );
    }
}

/// tanh's shorter e^(−b) is `exp_negative_dd` to the bit over the range tanh gives it.
#[test]
fn the_exp_of_tanh_gives_the_general_bits_where_tanh_uses_it() {
    for b in points(0.25, 44.0, 200_001).chain([0.25, 44.0]) {
        let (hi, lo) = exp_negative_dd_for_tanh(b);
        let (hi_ref, lo_ref) = exp_negative_dd(b);
        assert_eq!(
            (hi.to_bits(), lo.to_bits()),
            (hi_ref.to_bits(), lo_ref.to_bits()),
            "at {b:e}"
        );
    }
}

/// One FMA for the quotients' residual gives the bits of Dekker's separate products over
/// both functions' whole ranges: tanh's quotient for |x| up to its clamp at 22 and beyond,
/// the logistic's down to where e^(−|x|) is subnormal and then 0.
#[test]
fn the_fused_residual_gives_the_separate_products_bits() {
    let tanh_points = symmetric(points(0.0, 25.0, 200_001).chain([0.125, 22.0, 1e-300, 1e300]));
    for x in tanh_points {
        assert_eq!(
            tanh_branch_free_with::<FusedProduct>(x).to_bits(),
            tanh_branch_free_with::<SeparateProducts>(x).to_bits(),
            "tanh at {x:e}"
        );
    }
    let logistic_points = symmetric(
        points(0.0, 40.0, 100_001)
            .chain(points(690.0, 760.0, 100_001))
            .chain([708.4, 745.1, 745.2, 1e300, f64::INFINITY]),
    );
    for x in logistic_points {
        assert_eq!(
            logistic_with::<FusedProduct>(x).to_bits(),
            logistic_with::<SeparateProducts>(x).to_bits(),
            "logistic at {x:e}"
        );
    }
    // And over random bit patterns of every exponent.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..200_000 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let x = f64::from_bits(state);
        for (fused, separate) in [
            (
                tanh_branch_free_with::<FusedProduct>(x),
                tanh_branch_free_with::<SeparateProducts>(x),
            ),
            (
                logistic_with::<FusedProduct>(x),
                logistic_with::<SeparateProducts>(x),
            ),
        ] {
            assert!(
                fused.to_bits() == separate.to_bits() || (fused.is_nan() && separate.is_nan()),
                "at {x:e}"
            );
        }
    }
}
