//! The original EANT evolution strategy under the paper's settings, and IPOP restarts.

use std::convert::Infallible;

use eant_common::optim::testfn::{Function, evaluate};
use eant_common::optim::{
    CmaesSettings, EsSettings, Ipop, IpopSettings, Optimizer, SelfAdaptiveEs, Termination, minimise,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn sphere(x: &[f64]) -> f64 {
    evaluate(Function::Sphere, x)
}

/// The best fitness of each generation's offspring.
fn generation_bests(es: &mut SelfAdaptiveEs) -> Vec<f64> {
    let mut bests = Vec::new();
    while es.stopped().is_none() {
        let fitness: Vec<f64> = es.ask().unwrap().iter().map(sphere).collect();
        bests.push(fitness.iter().copied().fold(f64::INFINITY, f64::min));
        es.tell(&fitness).unwrap();
    }
    bests
}

#[test]
fn es_improves_sphere_steadily_under_the_papers_settings() {
    let n = 10;
    let start = sphere(&[3.0; 10]);
    for (population_factor, generations) in [(7, 15), (14, 30)] {
        let settings = EsSettings {
            population_factor,
            generations,
            ..EsSettings::default()
        };
        for seed in 1..=5 {
            let rng = ChaCha8Rng::seed_from_u64(seed);
            let mut es = SelfAdaptiveEs::new(&[3.0; 10], 1.0, &settings, rng).unwrap();
            assert_eq!(es.population(), population_factor * n);
            assert_eq!(es.parents(), es.population() / 7);
            let bests = generation_bests(&mut es);
            assert_eq!(bests.len() as u64, generations);
            assert_eq!(es.stopped(), Some(Termination::MaxIterations));
            assert_eq!(es.fevals(), generations * (population_factor * n) as u64);
            // Steadily: every third of the run is better than the one before it.
            let third = bests.len() / 3;
            let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
            let (a, b, c) = (
                mean(&bests[..third]),
                mean(&bests[third..2 * third]),
                mean(&bests[2 * third..]),
            );
            assert!(
                start > a && a > b && b > c,
                "seed {seed}: {start} > {a} > {b} > {c}"
            );
            let best = es.best().unwrap().f;
            assert!(best < start / 10.0, "seed {seed}: best {best}");
        }
    }
}

#[test]
fn es_is_deterministic_and_respects_its_floor() {
    let settings = EsSettings {
        sigma_floor: 0.05,
        generations: 40,
        ..EsSettings::default()
    };
    let run = |seed| {
        let rng = ChaCha8Rng::seed_from_u64(seed);
        let mut es = SelfAdaptiveEs::new(&[1.0; 5], 0.5, &settings, rng).unwrap();
        let out = minimise(&mut es, |x| Ok::<_, Infallible>(sphere(x))).unwrap();
        assert!(es.best_parent_sigmas().iter().all(|s| *s >= 0.05));
        out
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3).x, run(4).x);
}

#[test]
fn es_settings_out_of_range_are_named() {
    let rng = ChaCha8Rng::seed_from_u64(1);
    let bad = EsSettings {
        parents: Some(100),
        ..EsSettings::default()
    };
    let err = SelfAdaptiveEs::new(&[0.0; 2], 1.0, &bad, rng).unwrap_err();
    assert!(err.to_string().contains("parents"), "{err}");
}

#[test]
fn ipop_doubles_the_population_until_rastrigin_is_solved() {
    let n = 4;
    let settings = CmaesSettings {
        max_fevals: Some(20_000 * n as u64),
        target_f: Some(1e-8),
        ..CmaesSettings::default()
    };
    let rng = ChaCha8Rng::seed_from_u64(5);
    let mut ipop = Ipop::new(&[3.0; 4], 2.0, &settings, &IpopSettings::default(), rng).unwrap();
    let out = minimise(&mut ipop, |x| {
        Ok::<_, Infallible>(evaluate(Function::Rastrigin, x))
    })
    .unwrap();
    assert_eq!(out.termination, Termination::TargetF);
    assert!(out.f < 1e-8);
    let restarts = ipop.restarts();
    assert!(restarts.len() >= 2, "a single run solved it: {restarts:?}");
    for (k, r) in restarts.iter().enumerate() {
        assert_eq!(r.population, 8 << k, "{restarts:?}");
    }
    let total: u64 = restarts.iter().map(|r| r.fevals).sum();
    assert_eq!(total, out.fevals);
}
