//! Children that start from their parent's search distribution (`cmaes.inherit_search`):
//! what a child job carries, that its runs use it, that it stays deterministic, and the
//! errors for a distribution that does not fit.

use eant_common::config::{CmaesConfig, RunConfig, Strategy};
use eant_common::driver::{MemoryReporter, run_in_process};
use eant_common::exploit::{ExploitError, ExploitJob};
use eant_common::explore::{Exploration, ExploreError};
use eant_common::genome::Genome;
use eant_common::optim::{OptimError, SearchState};
use eant_common::task::QuadraticTask;

const TASK: QuadraticTask = QuadraticTask {
    inputs: 4,
    outputs: 2,
};

fn config(inherit: bool) -> RunConfig {
    RunConfig {
        seed: 9,
        generations: 4,
        max_population: 3,
        strategy: Strategy::Cmaes,
        cmaes: CmaesConfig {
            max_fevals: 400,
            child_sigma0: Some(0.05),
            inherit_search: inherit,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    }
}

fn initial() -> Genome {
    Genome::minimal(4, 2).unwrap()
}

/// Runs the open generation's jobs on one thread and hands their results back.
fn finish(exploration: &mut Exploration) -> Vec<ExploitJob> {
    let jobs = exploration.jobs_for_generation().unwrap();
    for job in &jobs {
        let results = job.run_all(&TASK, 1).unwrap();
        exploration.accept(job.individual, results).unwrap();
    }
    exploration.finish_generation().unwrap();
    jobs
}

#[test]
fn a_child_starts_from_the_distribution_its_parents_run_ended_with() {
    let mut exploration = Exploration::new(config(true), initial()).unwrap();
    let first = finish(&mut exploration);
    assert!(
        first.iter().all(|j| j.start.is_none()),
        "generation 0 starts isotropic"
    );
    let parents = exploration.population().to_vec();
    let children = exploration.jobs_for_generation().unwrap();
    assert!(!children.is_empty());
    for child in &children {
        let parent = parents
            .iter()
            .find(|p| Some(p.id) == child.parent)
            .expect("a child's parent is in the population");
        let inherited = parent
            .search
            .as_ref()
            .expect("the parent kept its distribution");
        let start = child.start.as_ref().expect("the child starts from it");
        let from = child.genome.weights_from(&parent.genome);
        assert_eq!(start.check(child.genome.weight_count()), Ok(()));
        assert_eq!(start.sigma, inherited.sigma);
        for (a, pa) in from.iter().enumerate() {
            for (b, pb) in from.iter().enumerate() {
                let expected = match (pa, pb) {
                    (Some(i), Some(j)) => inherited.get(*i, *j),
                    // A new weight: its step is child_sigma0, and it is uncorrelated.
                    _ if a == b => (0.05 / inherited.sigma) * (0.05 / inherited.sigma),
                    _ => 0.0,
                };
                assert_eq!(
                    start.get(a, b),
                    expected,
                    "C[{a}][{b}] of child {}",
                    child.individual
                );
            }
        }
        assert!(from.iter().any(Option::is_none), "a child has a new weight");
    }
    // The distribution a run returns is the one CMA-ES ended with: a narrowed, no longer
    // isotropic one after 400 evaluations.
    let best = &parents[0];
    let search = best.search.as_ref().unwrap();
    let n = best.genome.weight_count();
    assert!(
        search.sigma < 0.1,
        "σ shrank from σ₀ = 0.1 to {}",
        search.sigma
    );
    assert!((0..n).any(|i| (search.get(i, i) - search.get(0, 0)).abs() > 1e-6));
}

#[test]
fn an_inherited_start_changes_the_childs_runs_and_the_run_stays_deterministic() {
    let run = |inherit: bool, threads: usize| {
        let mut reporter = MemoryReporter::default();
        run_in_process(&TASK, config(inherit), initial(), threads, &mut reporter).unwrap();
        reporter
    };
    let one = run(true, 1);
    let three = run(true, 3);
    assert_eq!(one.champions, three.champions);
    assert_eq!(one.generations, three.generations);
    // Generation 0 has no parent, so it is the run without inheritance.
    assert_eq!(one.generations[0], run(false, 1).generations[0]);

    // One child job, started from its parent's distribution or isotropically.
    let mut exploration = Exploration::new(config(true), initial()).unwrap();
    finish(&mut exploration);
    let child = exploration.jobs_for_generation().unwrap().remove(0);
    let isotropic = ExploitJob {
        start: None,
        ..child.clone()
    };
    assert_ne!(
        child.run_one(&TASK, 0).unwrap(),
        isotropic.run_one(&TASK, 0).unwrap()
    );
}

#[test]
fn an_unusable_start_is_a_named_error_and_a_run_without_its_distribution_is_refused() {
    let mut exploration = Exploration::new(config(true), initial()).unwrap();
    finish(&mut exploration);
    let child = exploration.jobs_for_generation().unwrap().remove(0);
    let n = child.genome.weight_count();

    let short = ExploitJob {
        start: Some(SearchState::isotropic(n - 1, 0.1)),
        ..child.clone()
    };
    let err = short.run_one(&TASK, 0).unwrap_err();
    assert!(
        matches!(
            &err,
            ExploitError::Optimiser {
                source: OptimError::BadSearchState(_),
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("entries"), "{err}");

    // C = [[1, 2], [2, 1]] on the first two weights has eigenvalue −1.
    let mut indefinite = SearchState::isotropic(n, 0.1);
    indefinite.covariance[1] = 2.0;
    let bad = ExploitJob {
        start: Some(indefinite),
        ..child.clone()
    };
    let err = bad.run_one(&TASK, 0).unwrap_err();
    assert!(err.to_string().contains("not positive definite"), "{err}");

    // A worker that did not send the distribution back (an older one) is refused.
    let mut results = child.run_all(&TASK, 1).unwrap();
    results[0].search = None;
    let err = exploration.accept(child.individual, results).unwrap_err();
    assert!(matches!(err, ExploreError::BadResult { .. }), "{err}");
    assert!(err.to_string().contains("inherit_search"), "{err}");
}

#[test]
fn structures_beyond_the_wire_sized_cap_start_isotropic() {
    use eant_common::exploit::ExploitSettings;
    use eant_common::optim::MAX_INHERITED_WEIGHTS;
    let on = ExploitSettings::from_config(&config(true));
    assert!(on.keeps_search(MAX_INHERITED_WEIGHTS));
    assert!(!on.keeps_search(MAX_INHERITED_WEIGHTS + 1));
    assert!(!ExploitSettings::from_config(&config(false)).keeps_search(10));
}

#[test]
fn inheriting_needs_cmaes() {
    let config = RunConfig {
        strategy: Strategy::Es,
        ..config(true)
    };
    let err = config.validate().unwrap_err();
    assert!(err.to_string().contains("cmaes.inherit_search"), "{err}");
}

/// `inherit_step_floor`: a child of a parent whose steps shrank below `child_sigma0`
/// starts with σ raised so that the parent's median step is `child_sigma0`, C kept;
/// without the floor σ is the parent's. The key needs `inherit_search`.
#[test]
fn the_step_floor_raises_a_narrowed_parents_sigma_for_its_children() {
    let floored = |floor: bool| RunConfig {
        cmaes: CmaesConfig {
            inherit_step_floor: floor,
            // Far above where 400 evaluations leave the parent's steps.
            child_sigma0: Some(0.5),
            ..config(true).cmaes
        },
        ..config(true)
    };
    let children = |floor: bool| {
        let mut exploration = Exploration::new(floored(floor), initial()).unwrap();
        finish(&mut exploration);
        let parents = exploration.population().to_vec();
        let jobs = exploration.jobs_for_generation().unwrap();
        (parents, jobs)
    };
    let (parents, plain) = children(false);
    let (same_parents, raised) = children(true);
    assert_eq!(parents, same_parents, "generation 0 does not see the key");
    assert_eq!(plain.len(), raised.len());
    for (plain, raised) in plain.iter().zip(&raised) {
        let parent = parents.iter().find(|p| Some(p.id) == plain.parent).unwrap();
        let inherited = parent.search.as_ref().unwrap();
        let median = inherited.median_step(parent.genome.weight_count());
        assert!(median < 0.5, "the parent's median step {median}");
        let (a, b) = (
            plain.start.as_ref().unwrap(),
            raised.start.as_ref().unwrap(),
        );
        assert_eq!(a.sigma, inherited.sigma);
        let expected = inherited.sigma * (0.5 / median);
        assert!(
            (b.sigma - expected).abs() <= 1e-12 * expected,
            "{} vs {expected}",
            b.sigma
        );
        // Kept weights keep their covariance entries; the new ones still step 0.5.
        let from = raised.genome.weights_from(&parent.genome);
        for (k, p) in from.iter().enumerate() {
            match p {
                Some(i) => assert_eq!(b.get(k, k), inherited.get(*i, *i)),
                None => assert!((b.sigma * b.get(k, k).sqrt() - 0.5).abs() < 1e-12),
            }
        }
        assert_ne!(
            plain.run_one(&TASK, 0).unwrap(),
            raised.run_one(&TASK, 0).unwrap()
        );
    }

    let without = RunConfig {
        cmaes: CmaesConfig {
            inherit_search: false,
            ..floored(true).cmaes
        },
        ..floored(true)
    };
    let err = without.validate().unwrap_err();
    assert!(
        err.to_string().contains("cmaes.inherit_step_floor"),
        "{err}"
    );
}

/// A parent whose run ended with a covariance rounded indefinite (as CMA-ES's condition
/// stop leaves it) or far too ill-conditioned still has children that run: their start
/// is raised to a condition of at most `max_condition` / 10⁴. (A run on such a start
/// used to fail the whole EANT run: "its covariance is not positive definite".)
#[test]
fn a_parent_ended_with_an_indefinite_covariance_still_has_children_that_run() {
    let mut exploration = Exploration::new(config(true), initial()).unwrap();
    for job in exploration.jobs_for_generation().unwrap() {
        let mut results = job.run_all(&TASK, 1).unwrap();
        let n = job.genome.weight_count();
        for result in &mut results {
            // C = I but for C₀₁ = 1 + 10⁻⁹: eigenvalues 2 + 10⁻⁹ and −10⁻⁹.
            let mut full = SearchState::isotropic(n, 0.01).full(n);
            full[n] = 1.0 + 1e-9;
            full[1] = 1.0 + 1e-9;
            result.search = Some(SearchState::from_upper(n, 0.01, &full));
        }
        exploration.accept(job.individual, results).unwrap();
    }
    exploration.finish_generation().unwrap();
    let parents = exploration.population().to_vec();
    let children = exploration.jobs_for_generation().unwrap();
    assert!(!children.is_empty());
    for child in &children {
        let start = child.start.as_ref().expect("the child still inherits");
        assert_eq!(start.sigma, 0.01);
        child
            .run_one(&TASK, 0)
            .expect("the child's run starts and ends");
        // The start as inherited, without the repair, is what a run refuses.
        let parent = parents.iter().find(|p| Some(p.id) == child.parent).unwrap();
        let raw = parent
            .search
            .as_ref()
            .unwrap()
            .for_child(&child.genome.weights_from(&parent.genome), 0.05);
        let unrepaired = ExploitJob {
            start: Some(raw),
            ..child.clone()
        };
        let err = unrepaired.run_one(&TASK, 0).unwrap_err();
        assert!(err.to_string().contains("not positive definite"), "{err}");
    }
}
