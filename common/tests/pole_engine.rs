//! The pole tasks through the engine: runs stop at their solution, the solution is what
//! the reference interpreter says it is, the compiled evaluator agrees with it on
//! recurrent networks, and a run's solution and counts do not depend on its threads.

use eant_common::config::{RunConfig, TaskName};
use eant_common::driver::{MemoryReporter, run_in_process};
use eant_common::exploit::{ExploitJob, ExploitSettings, RunResult, Solved};
use eant_common::genome::{Activation, Gene, Genome};
use eant_common::optim::Termination;
use eant_common::optim::cmaes::default_lambda;
use eant_common::pole::{PoleKind, PoleSettings, PoleTask};
use eant_common::task::{QuadraticTask, SuccessRule, SuccessTest, Task};

fn job(config: &RunConfig, genome: Genome, seed: u64) -> ExploitJob {
    ExploitJob {
        generation: 0,
        individual: 0,
        parent: None,
        genome,
        settings: ExploitSettings::from_config(config),
        run_seed: seed,
    }
}

fn runs(task: &dyn Task, job: &ExploitJob) -> Vec<RunResult> {
    (0..3).map(|run| job.run_one(task, run).unwrap()).collect()
}

/// y_t = tanh(w · inputs + v · y_{t−1}): the smallest network with memory.
fn self_loop(inputs: usize) -> Genome {
    let mut genes = vec![Gene::Neuron {
        id: 0,
        inputs: inputs as u32 + 1,
        activation: Activation::Tanh,
        weight: 0.0,
    }];
    genes.push(Gene::Recurrent {
        source: 0,
        weight: 0.0,
    });
    genes.extend((0..inputs as u32).map(|index| Gene::Input { index, weight: 0.0 }));
    Genome::new(inputs, 1, genes).unwrap()
}

#[test]
fn a_dpv_run_stops_at_its_first_balancing_candidate() {
    let config = RunConfig::preset(TaskName::Dpv);
    let task = PoleTask::new(PoleKind::Dpv, PoleSettings::default());
    let minimal = Genome::minimal_with(6, 1, Activation::Tanh).unwrap();
    let results = runs(&task, &job(&config, minimal.clone(), 5));
    let solved: Vec<&RunResult> = results.iter().filter(|r| r.solved.is_some()).collect();
    assert!(!solved.is_empty(), "{results:?}");
    for r in &results {
        assert_eq!(r.lambda, default_lambda(6) as u64);
        assert!(r.tests.is_empty(), "DPV has no success test");
        let Some(at) = r.solved else {
            assert_ne!(r.termination, Termination::Solved);
            continue;
        };
        assert_eq!((r.termination, r.error), (Termination::Solved, 0.0));
        assert!(at.iteration >= 1 && at.index < r.lambda && at.test.is_none());
        // The start, the full iterations before, and the candidates up to the solver.
        assert_eq!(r.fevals, 1 + (at.iteration - 1) * r.lambda + at.index + 1);
        let genome = minimal.with_weights(&r.weights).unwrap();
        let a = task.assess_genome(&genome).unwrap();
        assert!(a.solved && a.steps == 100_000 && a.error == 0.0, "{a:?}");
    }
    // What a run records is what the master's accounting check expects, and only that.
    let job = job(&config, minimal, 5);
    for r in &results {
        r.check_accounting(&job, SuccessRule::ZeroError).unwrap();
        assert!(r.check_accounting(&job, SuccessRule::None).is_ok() != r.solved.is_some());
    }
    let solved = solved[0];
    let with_test = RunResult {
        solved: solved.solved.map(|s| Solved {
            test: Some(SuccessTest {
                long_test_steps: 100_000,
                generalization: Some(625),
                passed: true,
            }),
            ..s
        }),
        ..solved.clone()
    };
    let said = with_test
        .check_accounting(&job, SuccessRule::ZeroError)
        .unwrap_err();
    assert!(said.contains("rule"), "{said}");
}

#[test]
fn a_dpnv_run_stops_after_the_iteration_whose_best_passes_the_success_test() {
    let config = RunConfig {
        cmaes: eant_common::config::CmaesConfig {
            max_fevals: 2_000,
            ..RunConfig::preset(TaskName::Dpnv).cmaes
        },
        ..RunConfig::preset(TaskName::Dpnv)
    };
    let task = PoleTask::new(PoleKind::Dpnv, PoleSettings::default());
    let structure = self_loop(3);
    let results = runs(&task, &job(&config, structure.clone(), 8));
    assert!(results.iter().any(|r| r.solved.is_some()), "{results:?}");
    for r in &results {
        // One test for the start, then one per finished iteration.
        let tested_iterations = r.solved.map_or(r.iterations, |s| s.iteration);
        assert_eq!(r.tests.long, tested_iterations + 1, "{r:?}");
        assert!(r.tests.generalization <= r.tests.long);
        let Some(at) = r.solved else { continue };
        let test = at.test.expect("a tested task's solution carries its test");
        assert!(test.passed && test.long_test_steps == 100_000);
        assert!(test.generalization.is_some_and(|g| g >= 200));
        // Every candidate of the solving iteration was evaluated, none after.
        assert_eq!(r.fevals, 1 + at.iteration * r.lambda);
        let dpnv_job = job(&config, structure.clone(), 8);
        r.check_accounting(&dpnv_job, SuccessRule::Tested).unwrap();
        let untested = RunResult {
            solved: Some(Solved { test: None, ..at }),
            ..r.clone()
        };
        assert!(
            untested
                .check_accounting(&dpnv_job, SuccessRule::Tested)
                .is_err()
        );
        let genome = structure.with_weights(&r.weights).unwrap();
        let a = task.assess_genome(&genome).unwrap();
        assert!(a.solved);
        assert_eq!(a.long_test_steps, Some(test.long_test_steps));
        assert_eq!(a.generalization, test.generalization);
        assert_eq!(
            a.error, r.error,
            "the interpreter's error is the compiled one's"
        );
    }
}

#[test]
fn a_task_without_a_success_rule_never_solves() {
    let task = QuadraticTask {
        inputs: 2,
        outputs: 1,
    };
    let config = RunConfig::default();
    for r in runs(&task, &job(&config, Genome::minimal(2, 1).unwrap(), 1)) {
        assert!(r.solved.is_none() && r.termination != Termination::Solved);
        assert!(r.tests.is_empty());
    }
}

#[test]
fn the_compiled_evaluator_agrees_with_the_interpreter_on_recurrent_networks() {
    // A hidden self-recurrent neuron under a self-recurrent output, odd weights.
    let genes = vec![
        Gene::Neuron {
            id: 0,
            inputs: 3,
            activation: Activation::Tanh,
            weight: 0.0,
        },
        Gene::Recurrent {
            source: 0,
            weight: -1.1,
        },
        Gene::Input {
            index: 1,
            weight: -3.3,
        },
        Gene::Neuron {
            id: 1,
            inputs: 3,
            activation: Activation::Tanh,
            weight: 1.9,
        },
        Gene::Input {
            index: 2,
            weight: 4.1,
        },
        Gene::Recurrent {
            source: 1,
            weight: 0.4,
        },
        Gene::Input {
            index: 0,
            weight: -0.6,
        },
    ];
    let genome = Genome::new(3, 1, genes).unwrap();
    let task = PoleTask::new(PoleKind::Dpnv, PoleSettings::default());
    let a = task.assess_genome(&genome).unwrap();
    assert!(a.steps > 22, "the network does something: {a:?}");
    let mut evaluator = task.evaluator(&genome).unwrap();
    let weights = genome.weights();
    assert_eq!(
        evaluator.error(&weights).unwrap().to_bits(),
        a.error.to_bits()
    );
    let test = evaluator.success_test(&weights).unwrap().unwrap();
    assert_eq!(test.long_test_steps, a.long_test_steps.unwrap());
    assert_eq!(test.generalization, a.generalization);
}

#[test]
fn a_pole_run_finds_the_same_solution_at_the_same_count_on_one_thread_or_two() {
    let task = PoleTask::new(PoleKind::Dpv, PoleSettings::default());
    let config = RunConfig {
        seed: 11,
        ..RunConfig::preset(TaskName::Dpv)
    };
    let initial = Genome::minimal_with(6, 1, config.output_activation).unwrap();
    let run = |threads| {
        let mut reporter = MemoryReporter::default();
        run_in_process(
            &task,
            config.clone(),
            initial.clone(),
            threads,
            &mut reporter,
        )
        .unwrap()
    };
    let (one, two) = (run(1), run(2));
    let (a, b) = (one.solution.unwrap(), two.solution.unwrap());
    assert_eq!(a, b);
    assert!(a.counts.neat_style <= a.counts.to_iteration_end);
    assert!(a.counts.to_iteration_end <= a.fevals_to_generation_end);
    assert_eq!(
        a.counts.evaluations, a.counts.neat_style,
        "DPV counts to the solver"
    );
    assert_eq!(a.fevals_to_generation_end, one.fevals);
    assert_eq!(
        one.generations,
        a.generation + 1,
        "the run ends with its solution"
    );
    assert!(task.assess_genome(&a.genome).unwrap().solved);
}
