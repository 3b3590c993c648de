//! detmath within 1 ulp of a 192-bit reference (astro-float), on a sample of each
//! function's domain and on its edge cases. The 10⁷-point measurement is the
//! `detmath_accuracy` example (BENCHMARKS.md).

mod support;

use support::reference::{Function, Reference, edge_cases, points};

#[test]
fn every_function_is_within_one_ulp_of_the_reference() {
    std::thread::scope(|scope| {
        let handles: Vec<_> = Function::ALL
            .into_iter()
            .map(|f| {
                scope.spawn(move || {
                    let mut reference = Reference::default();
                    let ours = f.ours();
                    let mut xs = points(f, 3000);
                    xs.extend(edge_cases(f));
                    let (worst, at) = xs
                        .iter()
                        .map(|&x| (reference.ulp_error(f, x, ours(x)), x))
                        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
                    (f, worst, at, xs.len())
                })
            })
            .collect();
        for h in handles {
            let (f, worst, at, n) = h.join().expect("no panic");
            assert!(worst < 1.0, "{} is {worst:.3} ulp off at {at:e}", f.name());
            assert!(n > 3000, "{}: {n} points", f.name());
        }
    });
}

#[test]
fn the_reference_itself_is_right_where_the_answer_is_known() {
    let mut reference = Reference::default();
    // Exact results and classical values.
    assert_eq!(reference.ulp_error(Function::Exp, 0.0, 1.0), 0.0);
    assert_eq!(reference.ulp_error(Function::Ln, 1.0, 0.0), 0.0);
    assert_eq!(reference.ulp_error(Function::Logistic, 0.0, 0.5), 0.0);
    assert!(reference.ulp_error(Function::Ln, 2.0, std::f64::consts::LN_2) <= 0.5);
    assert!(reference.ulp_error(Function::Sin, std::f64::consts::FRAC_PI_2, 1.0) <= 0.5);
    // sin(1e22) = −0.8522008497671888 (a classical test of argument reduction).
    assert!(reference.ulp_error(Function::Sin, 1e22, -0.852_200_849_767_188_8) <= 0.5);
    // One ulp away is one ulp.
    let e = std::f64::consts::E;
    let next = f64::from_bits(e.to_bits() + 1);
    let off = reference.ulp_error(Function::Exp, 1.0, next);
    assert!((0.5..=1.5).contains(&off), "{off}");
}

#[test]
fn subnormal_arguments_and_results_are_measured_exactly() {
    let mut reference = Reference::default();
    // exp(−708.4) is subnormal; tanh keeps a subnormal argument.
    let tiny = f64::from_bits(0x000f_f15b_469e_df89);
    assert!(reference.ulp_error(Function::Exp, -708.4, tiny) <= 0.5);
    let sub = f64::from_bits(12345);
    assert_eq!(reference.ulp_error(Function::Tanh, sub, sub), 0.0);
    assert_eq!(
        reference.ulp_error(Function::Tanh, sub, f64::from_bits(12346)),
        1.0
    );
}
