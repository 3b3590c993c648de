//! A pole run's outcome as a record (`summary.json`): whether and where it solved its
//! task, the evaluation counts of docs/pole.md, section 9, the success tests, the solving
//! network's size, and every protocol setting a comparison needs (friction, bias input,
//! start angle), so that no count is ever read without its protocol.

use serde::Serialize;

use super::physics::START_ANGLE;
use super::{PoleKind, PoleTask};
use eant_common::config::RunConfig;
use eant_common::driver::RunSummary;
use eant_common::genome::Genome;
use eant_common::task::Task;

/// The size of a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct NetworkSize {
    /// Neurons, outputs included.
    pub neurons: usize,
    /// Hidden neurons: every neuron but the outputs.
    pub hidden: usize,
    /// Optimisable weights.
    pub weights: usize,
    /// Recurrent jumper connections.
    pub recurrent_jumpers: usize,
}

impl NetworkSize {
    /// The size of `genome`.
    pub fn of(genome: &Genome) -> Self {
        NetworkSize {
            neurons: genome.neuron_count(),
            hidden: genome.neuron_count() - genome.outputs(),
            weights: genome.weight_count(),
            recurrent_jumpers: genome
                .genes()
                .iter()
                .filter(|g| matches!(g, eant_common::genome::Gene::Recurrent { .. }))
                .count(),
        }
    }
}

/// One run's record.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Outcome {
    /// The benchmark's name: `sp`, `dpv` or `dpnv`.
    pub task: &'static str,
    /// The run's seed.
    pub seed: u64,
    /// Whether the cart had Coulomb friction.
    pub cart_friction: bool,
    /// Whether the network had the constant 0.5 bias input.
    pub bias_input: bool,
    /// The long pole's angle at the standard start, rad.
    pub start_angle: f64,
    /// `[pole] robust_success`, where set: the nudged starts the success test also ran.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust_success: Option<u32>,
    /// DPNV: when the success test runs: "generation" (the spec's protocol: each
    /// generation's best, after all of its jobs) or "iteration" (the variant that tests
    /// every CMA-ES iteration's best inside the runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success_test: Option<&'static str>,
    /// Independent optimisation runs of each new structure.
    pub runs_per_individual: usize,
    /// Whether the run found a solution.
    pub solved: bool,
    /// The spec's \[R\] count (absent when unsolved).
    pub evaluations: Option<u64>,
    /// NEAT's count: the 1-based position of the winning evaluation (absent when unsolved).
    pub evaluations_neat_style: Option<u64>,
    /// Every evaluation to the end of the winner's lockstep iteration (absent when unsolved).
    pub evaluations_to_iteration_end: Option<u64>,
    /// Every evaluation to the end of the solving generation (the spec's DPNV count; for
    /// DPV, the count it asks for beside the first solver's position).
    pub evaluations_to_generation_end: Option<u64>,
    /// Every evaluation the engine made: to the end of the solving generation, or of the run.
    pub evaluations_total: u64,
    /// The generation whose job found the solution (absent when unsolved).
    pub solved_in_generation: Option<u32>,
    /// Generations the run finished, counting generation 0.
    pub generations: u32,
    /// Long tests run.
    pub long_tests: u64,
    /// Generalisation tests run (each after a passed long test).
    pub generalization_tests: u64,
    /// Control steps the success tests simulated (not evaluations).
    pub test_steps: u64,
    /// The solution's error (DPV: 0; DPNV: 1 / its Gruau fitness), which `eval` of the
    /// solution genome reproduces to the bit.
    pub solution_error: Option<f64>,
    /// DPNV: the solution's success test.
    pub long_test_steps: Option<u64>,
    /// DPNV: the generalisation starts the solution succeeded on, of 625.
    pub generalization: Option<u32>,
    /// The solution's network (the best individual's when unsolved).
    pub network: NetworkSize,
}

impl Outcome {
    /// The outcome of a run of `config` on `task`.
    pub fn of(task: &PoleTask, config: &RunConfig, summary: &RunSummary) -> Self {
        let solution = summary.solution.as_ref();
        let test = solution.and_then(|s| s.test);
        let settings = task.settings();
        Outcome {
            task: task.kind().name(),
            seed: config.seed,
            cart_friction: settings.cart_friction,
            bias_input: settings.bias_input,
            start_angle: START_ANGLE,
            robust_success: (settings.robust_success > 0).then_some(settings.robust_success),
            success_test: (task.kind() == PoleKind::Dpnv || settings.robust_success > 0).then_some(
                if task.tests_each_generation() {
                    "generation"
                } else {
                    "iteration"
                },
            ),
            runs_per_individual: config.runs_per_individual,
            solved: solution.is_some(),
            evaluations: solution.map(|s| s.counts.evaluations),
            evaluations_neat_style: solution.map(|s| s.counts.neat_style),
            evaluations_to_iteration_end: solution.map(|s| s.counts.to_iteration_end),
            evaluations_to_generation_end: solution.map(|s| s.fevals_to_generation_end),
            evaluations_total: summary.fevals,
            solved_in_generation: solution.map(|s| s.generation),
            generations: summary.generations,
            long_tests: summary.tests.long,
            generalization_tests: summary.tests.generalization,
            test_steps: summary.tests.steps,
            solution_error: solution.map(|s| s.error),
            long_test_steps: test.map(|t| t.long_test_steps),
            generalization: test.and_then(|t| t.generalization),
            network: NetworkSize::of(solution.map_or(&summary.champion.genome, |s| &s.genome)),
        }
    }

    /// One line for a person.
    pub fn line(&self) -> String {
        let net = self.network;
        let size = format!(
            "{} neurons ({} hidden), {} weights, {} recurrent",
            net.neurons, net.hidden, net.weights, net.recurrent_jumpers
        );
        match self.evaluations {
            Some(evaluations) => format!(
                "seed {}: solved in generation {} after {evaluations} evaluations \
                 (NEAT-style {}, to the iteration's end {}, to the generation's end {}){}; {size}",
                self.seed,
                self.solved_in_generation.unwrap_or_default(),
                self.evaluations_neat_style.unwrap_or_default(),
                self.evaluations_to_iteration_end.unwrap_or_default(),
                self.evaluations_to_generation_end.unwrap_or_default(),
                match self.generalization {
                    Some(g) => format!(", generalisation {g}/625"),
                    None => String::new(),
                },
            ),
            None => format!(
                "seed {}: not solved in {} generations, {} evaluations; best {size}",
                self.seed, self.generations, self.evaluations_total
            ),
        }
    }
}
