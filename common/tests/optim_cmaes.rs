//! CMA-ES against the reference implementation's evaluation counts, its determinism, each
//! stop criterion, and an exact resume from a snapshot.

use eant_common::optim::testfn::{Function, evaluate};
use eant_common::optim::{
    Cmaes, CmaesSettings, CmaesSnapshot, OptimError, Optimizer, Outcome, Termination, minimise,
};
use eant_common::simd::Kernel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::convert::Infallible;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn run(opt: &mut Cmaes, f: impl Fn(&[f64]) -> f64) -> Outcome {
    minimise(opt, |x| Ok::<_, Infallible>(f(x))).expect("finite objective")
}

fn reference_settings(n: usize) -> CmaesSettings {
    CmaesSettings {
        max_fevals: Some(20_000 * n as u64),
        target_f: Some(1e-8),
        ..CmaesSettings::default()
    }
}

/// The reference protocol at n = 10: x₀ = 3·1, σ₀ = 1, default λ, seeds 1..=7.
fn median_fevals(function: Function) -> (f64, usize) {
    let n = 10;
    let mut fevals = Vec::new();
    for seed in 1..=7 {
        let mut opt = Cmaes::new(&[3.0; 10], 1.0, &reference_settings(n), rng(seed)).unwrap();
        let out = run(&mut opt, |x| evaluate(function, x));
        if out.f < 1e-8 {
            fevals.push(out.fevals as f64);
        }
    }
    let successes = fevals.len();
    fevals.sort_by(f64::total_cmp);
    (fevals[successes / 2], successes)
}

#[test]
fn evaluation_counts_match_pycma_at_n_10() {
    // pycma 4.x medians over 7 seeds with the same protocol, measured on this machine kind.
    for (function, pycma) in [(Function::Sphere, 1520.0), (Function::Ellipsoid, 4110.0)] {
        let (median, successes) = median_fevals(function);
        assert_eq!(successes, 7, "{function:?}: every run must reach 1e-8");
        let ratio = median / pycma;
        assert!(
            (0.93..=1.07).contains(&ratio),
            "{function:?}: median {median} fevals is {ratio:.3} × pycma's {pycma}"
        );
    }
}

#[test]
fn same_seed_same_run_bit_for_bit_and_kernels_agree() {
    let settings = reference_settings(12);
    let f = |x: &[f64]| evaluate(Function::Rosenbrock, x);
    let a = run(
        &mut Cmaes::new(&[0.5; 12], 0.3, &settings, rng(9)).unwrap(),
        f,
    );
    let b = run(
        &mut Cmaes::new(&[0.5; 12], 0.3, &settings, rng(9)).unwrap(),
        f,
    );
    let forced: Vec<Outcome> = Kernel::supported()
        .into_iter()
        .map(|kernel| {
            run(
                &mut Cmaes::new(&[0.5; 12], 0.3, &settings, rng(9))
                    .unwrap()
                    .with_kernel(kernel),
                f,
            )
        })
        .collect();
    let other = run(
        &mut Cmaes::new(&[0.5; 12], 0.3, &settings, rng(10)).unwrap(),
        f,
    );
    let bits = |o: &Outcome| o.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
    for outcome in &forced {
        assert_eq!(bits(&a), bits(outcome), "every kernel's loops round alike");
        assert_eq!(a.fevals, outcome.fevals);
    }
    assert_ne!(bits(&a), bits(&other));
}

/// Every criterion off, so that a test switches on just the one it wants to see fire.
fn only(change: impl FnOnce(&mut CmaesSettings)) -> CmaesSettings {
    let mut s = CmaesSettings {
        tol_fun: None,
        tol_x: None,
        sigma_collapse: None,
        max_condition: None,
        no_effect: false,
        max_fevals: Some(2_000_000),
        ..CmaesSettings::default()
    };
    change(&mut s);
    s
}

fn stop(settings: CmaesSettings, x0: &[f64], f: impl Fn(&[f64]) -> f64) -> Outcome {
    run(&mut Cmaes::new(x0, 1.0, &settings, rng(4)).unwrap(), f)
}

fn sphere(x: &[f64]) -> f64 {
    evaluate(Function::Sphere, x)
}

#[test]
fn each_stop_criterion_fires_when_its_condition_holds() {
    let x0 = [1.0; 6];
    let lambda = eant_common::optim::cmaes::default_lambda(6) as u64;

    let out = stop(only(|s| s.max_fevals = Some(95)), &x0, sphere);
    assert_eq!(out.termination, Termination::MaxFevals);
    assert!(
        out.fevals <= 95 && out.fevals + lambda > 95,
        "{}",
        out.fevals
    );

    let out = stop(only(|s| s.max_iterations = Some(7)), &x0, sphere);
    assert_eq!(
        (out.termination, out.iterations),
        (Termination::MaxIterations, 7)
    );

    let out = stop(only(|s| s.target_f = Some(1e-3)), &x0, sphere);
    assert_eq!(out.termination, Termination::TargetF);
    assert!(out.f <= 1e-3);

    // A flat function: nothing improves, so only the fitness window can tell.
    let out = stop(only(|s| s.tol_fun = Some(1e-11)), &x0, |_| 1.0);
    let window = 10 + (30.0 * 6.0 / lambda as f64).ceil() as u64;
    assert_eq!(
        (out.termination, out.iterations),
        (Termination::TolFun, window)
    );

    let out = stop(only(|s| s.tol_x = Some(1e-4)), &x0, sphere);
    assert_eq!(out.termination, Termination::TolX);
    assert!(
        out.f < 1e-6,
        "the steps shrink only near the optimum: f = {}",
        out.f
    );

    let out = stop(only(|s| s.sigma_collapse = Some(1e-3)), &x0, sphere);
    assert_eq!(out.termination, Termination::SigmaCollapse);

    // Condition 1e8 in the function; C must learn more than 1e4 of it.
    let steep = |x: &[f64]| {
        x.iter()
            .enumerate()
            // A test function, not a fitness: libm is fine here.
            .map(|(i, v)| {
                #[allow(clippy::disallowed_methods)]
                let scale = 10f64.powf(8.0 * i as f64 / 5.0);
                scale * v * v
            })
            .sum()
    };
    let out = stop(only(|s| s.max_condition = Some(1e4)), &x0, steep);
    assert_eq!(out.termination, Termination::ConditionCov);

    // Far from the origin, steps of σ = 1 vanish in rounding.
    let out = stop(only(|s| s.no_effect = true), &[1e20; 2], |_| 0.0);
    assert_eq!(out.termination, Termination::NoEffectAxis);
    let out = stop(only(|s| s.no_effect = true), &[1e20, 0.0], |_| 0.0);
    assert_eq!(out.termination, Termination::NoEffectCoord);
}

#[test]
fn snapshot_resumes_exactly() {
    let settings = reference_settings(8);
    let f = |x: &[f64]| evaluate(Function::Ellipsoid, x);
    let uninterrupted = run(
        &mut Cmaes::new(&[2.0; 8], 0.7, &settings, rng(21)).unwrap(),
        f,
    );

    let mut first = Cmaes::new(&[2.0; 8], 0.7, &settings, rng(21)).unwrap();
    for _ in 0..37 {
        let fitness: Vec<f64> = first.ask().unwrap().iter().map(f).collect();
        first.tell(&fitness).unwrap();
    }
    first.ask().unwrap();
    assert_eq!(first.snapshot().unwrap_err(), OptimError::PendingAsk);
    let fitness: Vec<f64> = first.ask().unwrap().iter().map(f).collect();
    first.tell(&fitness).unwrap();

    let json = serde_json::to_string(&first.snapshot().unwrap()).unwrap();
    drop(first);
    let snapshot: CmaesSnapshot = serde_json::from_str(&json).unwrap();
    let resumed = run(&mut Cmaes::from_snapshot(&snapshot).unwrap(), f);
    assert_eq!(resumed, uninterrupted);
    assert_eq!(resumed.x, uninterrupted.x);
}

#[test]
fn corrupt_snapshots_are_refused_with_the_reason() {
    let mut opt = Cmaes::new(&[1.0; 4], 0.5, &CmaesSettings::default(), rng(1)).unwrap();
    let fitness: Vec<f64> = opt.ask().unwrap().iter().map(sphere).collect();
    opt.tell(&fitness).unwrap();
    let good = opt.snapshot().unwrap();

    let mut short = good.clone();
    short.cov.pop();
    let err = Cmaes::from_snapshot(&short).unwrap_err().to_string();
    assert!(err.contains("cov has 15 values, expected 16"), "{err}");

    let mut foreign = good.clone();
    foreign.format = "something-else/2".into();
    let err = Cmaes::from_snapshot(&foreign).unwrap_err().to_string();
    assert!(err.contains("format"), "{err}");

    let mut bad_sigma = good.clone();
    bad_sigma.sigma = -1.0;
    assert!(Cmaes::from_snapshot(&bad_sigma).is_err());

    let json = serde_json::to_string(&good).unwrap();
    let truncated = &json[..json.len() / 2];
    assert!(serde_json::from_str::<CmaesSnapshot>(truncated).is_err());
}

#[test]
fn misuse_is_a_typed_error() {
    let mut opt = Cmaes::new(&[1.0; 3], 0.5, &CmaesSettings::default(), rng(2)).unwrap();
    assert_eq!(opt.tell(&[1.0; 7]), Err(OptimError::TellWithoutAsk));
    let lambda = opt.ask().unwrap().len();
    assert_eq!(
        opt.tell(&[1.0; 2]),
        Err(OptimError::FitnessCount {
            expected: lambda,
            found: 2
        })
    );
    let mut fitness = vec![1.0; lambda];
    fitness[3] = f64::NAN;
    assert!(matches!(
        opt.tell(&fitness),
        Err(OptimError::NonFiniteFitness { index: 3, .. })
    ));
    // The refused tell changed nothing: the same candidates are still awaiting fitness.
    assert_eq!(opt.iterations(), 0);
    let settings = CmaesSettings {
        max_iterations: Some(1),
        ..CmaesSettings::default()
    };
    let mut done = Cmaes::new(&[1.0; 3], 0.5, &settings, rng(2)).unwrap();
    run(&mut done, sphere);
    assert_eq!(
        done.ask().unwrap_err(),
        OptimError::Stopped(Termination::MaxIterations)
    );
}
