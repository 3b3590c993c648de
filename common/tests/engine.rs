//! The whole EANT loop in process: determinism across thread counts and seeds, and a short
//! servo run that beats both baselines.

use eant_common::config::{CmaesConfig, RunConfig, Strategy};
use eant_common::driver::{MemoryReporter, run_in_process};
use eant_common::genome::Genome;
use eant_common::servo::{PoseSet, ServoTask};
use eant_common::task::{QuadraticTask, Task};

fn run(task: &dyn Task, config: &RunConfig, threads: usize) -> MemoryReporter {
    let initial = Genome::minimal(task.inputs(), task.outputs()).unwrap();
    let mut reporter = MemoryReporter::default();
    run_in_process(task, config.clone(), initial, threads, &mut reporter).unwrap();
    reporter
}

fn small(seed: u64, strategy: Strategy) -> RunConfig {
    RunConfig {
        seed,
        generations: 4,
        max_population: 5,
        strategy,
        cmaes: CmaesConfig {
            max_fevals: 400,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    }
}

#[test]
fn same_seed_same_run_whatever_the_threads_and_different_seeds_differ() {
    let task = QuadraticTask {
        inputs: 4,
        outputs: 2,
    };
    for strategy in [Strategy::Cmaes, Strategy::Es] {
        let one = run(&task, &small(5, strategy), 1);
        let four = run(&task, &small(5, strategy), 4);
        assert_eq!(one.generations, four.generations);
        assert_eq!(one.champions, four.champions);
        assert_eq!(one.generations.len(), 4);
        let other = run(&task, &small(6, strategy), 4);
        assert_ne!(one.champions, other.champions);
        // Every finished job was reported, once.
        let jobs: usize = one.generations.iter().map(|g| g.jobs).sum();
        assert_eq!(one.jobs_done, jobs);
    }
}

#[test]
fn a_short_servo_run_beats_no_move_and_the_image_jacobian() {
    let task = ServoTask::new(PoseSet::Test);
    let config = RunConfig {
        seed: 1,
        generations: 2,
        max_population: 2,
        cmaes: CmaesConfig {
            max_fevals: 1500,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    };
    let reporter = run(&task, &config, 2);
    let best: Vec<f64> = reporter.generations.iter().map(|g| g.best_error).collect();
    // The Image Jacobian's error on these poses is 1391.01, no move 2721.77.
    assert!(best[0] < 1391.0, "generation 0 reached only {best:?}");
    assert!(
        best.windows(2).all(|w| w[1] <= w[0]),
        "the best never gets worse: {best:?}"
    );
    let champion = reporter.champions.last().unwrap();
    // The normative simulator agrees with the fast path to 1e-9 relative.
    let error = task.evaluate_genome(&champion.genome).unwrap().error;
    assert!(
        (error - champion.error).abs() <= 1e-9 * error,
        "{error} vs {}",
        champion.error
    );
}
