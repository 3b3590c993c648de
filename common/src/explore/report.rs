//! What the exploration hands out: its state between generations, the run's solution,
//! and each generation's report with its traced runs.

use crate::count::SolutionCounts;
use crate::exploit::{TestCounts, TracePoint};
use crate::genome::Genome;
use crate::select::Individual;
use crate::task::SuccessTest;

/// The exploration's whole state between two generations: with the run's configuration
/// and its initial structure, it fixes every later step bit for bit, because every random
/// stream derives from the seed, the generation and the individual ids.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// The next generation to run.
    pub generation: u32,
    /// Best first.
    pub population: Vec<Individual>,
    /// The id the next new individual gets.
    pub next_id: u64,
    /// Evaluations spent by the finished generations.
    pub fevals: u64,
    /// The run's solution, once a candidate solved the task (which ends the run).
    pub solution: Option<Solution>,
    /// Success tests made so far.
    pub tests: TestCounts,
}

/// The first controller that solved the task, and what reaching it cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The generation whose job found it.
    pub generation: u32,
    /// The id of the individual whose job found it.
    pub individual: u64,
    /// The run of that job that found it.
    pub run: u32,
    /// The structure with the solving weights.
    pub genome: Genome,
    /// The error of the solving weights on the task.
    pub error: f64,
    /// The success test it passed (tested tasks only).
    pub test: Option<SuccessTest>,
    /// What reaching it cost in evaluations, counted three ways.
    pub counts: SolutionCounts,
    /// Every evaluation the engine made, to the end of the solving generation.
    pub fevals_to_generation_end: u64,
}

/// What one generation did, for logs and `generations.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GenerationReport {
    /// The generation that finished.
    pub generation: u32,
    /// The error of the new population's best individual.
    pub best_error: f64,
    /// The median error of the new population.
    pub median_error: f64,
    /// The id of the new population's best individual.
    pub best_id: u64,
    /// Neurons in the best individual's structure.
    pub best_neurons: usize,
    /// Weights in the best individual's structure.
    pub best_weights: usize,
    /// Individuals in the new population.
    pub population: usize,
    /// The generation's jobs (one per new structure).
    pub jobs: usize,
    /// Evaluations of this generation's jobs, and of the whole run so far.
    pub generation_fevals: u64,
    /// Evaluations of the whole run so far, this generation's included.
    pub fevals: u64,
    /// Success tests of this generation's runs (tasks with a success test only).
    #[serde(skip_serializing_if = "TestCounts::is_empty")]
    pub tests: TestCounts,
    /// A run of this generation solved the task (tasks with a success rule only).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub solved: bool,
    /// This generation started again from the initial structure (`restart_after`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub restarted: bool,
    /// The traced runs' curves (`trace_runs`), in (job id, run) order; reporters write
    /// them on their own, so they are not part of the report's line.
    #[serde(skip)]
    pub traces: Vec<RunTrace>,
}

/// One traced run: its structure, and its best so far at each checkpoint (the weights of
/// every point fit `genome`).
#[derive(Clone, Debug, PartialEq)]
pub struct RunTrace {
    /// The id of the individual whose job made the run.
    pub individual: u64,
    /// The run's index within its job.
    pub run: u32,
    /// The job's structure, with the weights it started from.
    pub genome: Genome,
    /// The run's best so far at each checkpoint it passed, then at its end.
    pub points: Vec<TracePoint>,
}
