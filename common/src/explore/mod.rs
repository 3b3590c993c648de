//! Exploration (docs/engine.md, sections 1–4) as a state machine that a driver — in process, or the
//! cluster's master — steps: `jobs_for_generation` hands out one exploitation job per new
//! structure, `accept` takes each job's results in any order, and `finish_generation`
//! selects the next population and reports. Results are keyed by individual id and
//! merged in id order, so arrival order cannot change a run.

use std::collections::BTreeMap;

use crate::config::{ConfigError, RunConfig};
use crate::count::{SolutionCounts, first_solution, generation_solution};
use crate::exploit::{ExploitJob, ExploitSettings, RunResult, TestCounts, TracePoint};
use crate::genome::{Genome, GenomeError, MutationError};
use crate::optim::SearchState;
use crate::seed::{Purpose, stream};
use crate::select::{Individual, Limits, Offspring, select};
use crate::task::{SuccessTest, TaskError};

mod check;
use check::check_snapshot;

/// Why the exploration could not take a step.
#[derive(Debug, thiserror::Error)]
pub enum ExploreError {
    /// The run's configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A generation's jobs are still open, so no new jobs or snapshot can be made.
    #[error("generation {generation} is still open: finish it before asking for more jobs")]
    GenerationOpen {
        /// The open generation.
        generation: u32,
    },
    /// Results, a failure or a finish arrived while no generation's jobs were open.
    #[error("no generation is open")]
    NoGenerationOpen,
    /// The run has met a stopping rule, so it hands out no more jobs.
    #[error("the run has finished")]
    Finished,
    /// Results or a failure for an individual that has no job in the open generation.
    #[error("generation {generation} has no job for individual {individual}")]
    UnknownJob {
        /// The open generation.
        generation: u32,
        /// The individual named.
        individual: u64,
    },
    /// The job already has its results (or was given up).
    #[error("individual {individual} already has its results")]
    DuplicateResults {
        /// The job's individual.
        individual: u64,
    },
    /// A job's results are not what its runs could return (wrong runs, weights or error).
    #[error("individual {individual}: {reason}")]
    BadResult {
        /// The job's individual.
        individual: u64,
        /// What is wrong with the results.
        reason: String,
    },
    /// The generation was finished before every job had its results.
    #[error("generation {generation}: {missing} of its jobs have no results yet")]
    Incomplete {
        /// The open generation.
        generation: u32,
        /// How many of its jobs have no results.
        missing: usize,
    },
    /// Selection kept no individual, because every job of the generation failed.
    #[error("generation {generation} ended with no individual: every job failed")]
    NoSurvivors {
        /// The generation that ended empty.
        generation: u32,
    },
    /// Mutating an individual into a child failed.
    #[error("making a child of individual {parent}: {source}")]
    Mutation {
        /// The individual being mutated.
        parent: u64,
        /// The mutation's error.
        #[source]
        source: MutationError,
    },
    /// A result's weights could not be put into its job's structure.
    #[error("individual {individual}: {source}")]
    Genome {
        /// The job's individual.
        individual: u64,
        /// The genome's error.
        #[source]
        source: GenomeError,
    },
    /// The snapshot is not one this configuration and initial structure could produce;
    /// the message says why.
    #[error("the saved state cannot be resumed: {0}")]
    BadSnapshot(String),
    /// The success test of the generation's best failed to run.
    #[error("generation {generation}: the success test of its best: {source}")]
    Test {
        /// The generation being finished.
        generation: u32,
        /// The task's error.
        #[source]
        source: TaskError,
    },
    /// A success test was asked for, but the task has none.
    #[error("generation {generation}: the task has no success test to end it with")]
    NoSuccessTest {
        /// The generation being finished.
        generation: u32,
    },
}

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

#[derive(Clone, Debug)]
struct OpenJob {
    parent: Option<u64>,
    genome: Genome,
    start: Option<SearchState>,
    results: Option<Vec<RunResult>>,
}

/// The exploration loop's state between steps.
#[derive(Clone, Debug)]
pub struct Exploration {
    config: RunConfig,
    initial: Genome,
    generation: u32,
    population: Vec<Individual>,
    next_id: u64,
    open: Option<BTreeMap<u64, OpenJob>>,
    fevals: u64,
    finished: bool,
    solution: Option<Solution>,
    tests: TestCounts,
}

/// The task's success test of a genome with its own weights (none: the task has none).
pub type SuccessTester<'a> = &'a mut dyn FnMut(&Genome) -> Result<Option<SuccessTest>, TaskError>;

impl Exploration {
    /// A run that starts from `initial` (the minimal structure, for the paper's runs).
    pub fn new(config: RunConfig, initial: Genome) -> Result<Self, ExploreError> {
        config.validate()?;
        Ok(Exploration {
            config,
            initial,
            generation: 0,
            population: Vec::new(),
            next_id: 0,
            open: None,
            fevals: 0,
            finished: false,
            solution: None,
            tests: TestCounts::default(),
        })
    }

    /// Continues a run from a snapshot taken between generations, after checking that
    /// the snapshot is one this configuration and initial structure could have produced
    /// (ranked population within its limits, ids below the next id, finite errors, shapes).
    pub fn resume(
        config: RunConfig,
        initial: Genome,
        snapshot: Snapshot,
    ) -> Result<Self, ExploreError> {
        config.validate()?;
        check_snapshot(&config, &initial, &snapshot).map_err(ExploreError::BadSnapshot)?;
        let finished = snapshot.generation >= config.generations
            || snapshot.solution.is_some()
            || config
                .max_total_fevals
                .is_some_and(|max| snapshot.fevals >= max)
            || snapshot
                .population
                .first()
                .is_some_and(|best| config.target_error.is_some_and(|t| best.error <= t));
        Ok(Exploration {
            config,
            initial,
            generation: snapshot.generation,
            population: snapshot.population,
            next_id: snapshot.next_id,
            open: None,
            fevals: snapshot.fevals,
            finished,
            solution: snapshot.solution,
            tests: snapshot.tests,
        })
    }

    /// The state to resume from; none while a generation is open (its jobs' results
    /// would be lost: a resumed run redoes the generation instead).
    pub fn snapshot(&self) -> Result<Snapshot, ExploreError> {
        if self.open.is_some() {
            return Err(ExploreError::GenerationOpen {
                generation: self.generation,
            });
        }
        Ok(Snapshot {
            generation: self.generation,
            population: self.population.clone(),
            next_id: self.next_id,
            fevals: self.fevals,
            solution: self.solution.clone(),
            tests: self.tests,
        })
    }

    /// The run's configuration.
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The generation whose jobs are open, or the next one.
    pub fn generation(&self) -> u32 {
        self.generation
    }

    /// Evaluations spent by every finished generation's jobs.
    pub fn fevals(&self) -> u64 {
        self.fevals
    }

    /// Whether a stopping rule has ended the run, so no more jobs are handed out.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// The run's solution, once one was found.
    pub fn solution(&self) -> Option<&Solution> {
        self.solution.as_ref()
    }

    /// Success tests made by the finished generations.
    pub fn tests(&self) -> TestCounts {
        self.tests
    }

    /// The population, best first.
    pub fn population(&self) -> &[Individual] {
        &self.population
    }

    /// The best individual so far (none before generation 0 has finished).
    pub fn champion(&self) -> Option<&Individual> {
        self.population.first()
    }

    fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// Whether the open (or next) generation restarts from the initial structure: the
    /// best individual is `restart_after` generations old (0: never).
    fn restarts(&self) -> bool {
        match (self.config.restart_after, self.population.first()) {
            (after, Some(best)) if after > 0 && self.generation > 0 => {
                (self.generation - 1).saturating_sub(best.generation) >= after
            }
            _ => false,
        }
    }

    /// Whether a structure of `weights` weights keeps its search distribution for its
    /// children, and starts from its parent's.
    fn keeps_search(&self, weights: usize) -> bool {
        ExploitSettings::from_config(&self.config).keeps_search(weights)
    }

    /// This generation's jobs: the initial structure in generation 0 (and in a restart),
    /// then one child of every individual, mutated with the generation's exploration
    /// stream.
    pub fn jobs_for_generation(&mut self) -> Result<Vec<ExploitJob>, ExploreError> {
        if self.finished {
            return Err(ExploreError::Finished);
        }
        if self.open.is_some() {
            return Err(ExploreError::GenerationOpen {
                generation: self.generation,
            });
        }
        let mut open = BTreeMap::new();
        if self.generation == 0 || self.restarts() {
            let id = self.take_id();
            open.insert(
                id,
                OpenJob {
                    parent: None,
                    genome: self.initial.clone(),
                    start: None,
                    results: None,
                },
            );
        } else {
            let mut rng = stream(
                self.config.seed,
                Purpose::Explore {
                    generation: self.generation,
                },
            );
            let settings = self.config.mutation_settings();
            let rate = self.config.structural_mutation_rate;
            let parents: Vec<(u64, Genome, Option<SearchState>)> = self
                .population
                .iter()
                .map(|p| (p.id, p.genome.clone(), p.search.clone()))
                .collect();
            let new_step = self.config.cmaes.sigma0_for(true);
            let step_floor = self.config.cmaes.inherit_step_floor;
            // Four decades below the condition that stops a run, so that a child of a
            // parent stopped there can still move (and a covariance rounded indefinite
            // there becomes usable).
            let condition_limit = (self.config.cmaes.max_condition / 1e4).max(1.0);
            let keep_structure = self.config.mutation.keep_structure;
            for (parent, genome, search) in parents {
                let child = if keep_structure {
                    genome.clone()
                } else {
                    genome
                        .mutate(rate, &settings, &mut rng)
                        .map_err(|source| ExploreError::Mutation { parent, source })?
                        .0
                };
                let start = search
                    .filter(|_| self.keeps_search(child.weight_count()))
                    .and_then(|state| {
                        let state = if step_floor {
                            state.with_median_step_at_least(genome.weight_count(), new_step)
                        } else {
                            state
                        };
                        state
                            .for_child(&child.weights_from(&genome), new_step)
                            .with_condition_at_most(child.weight_count(), condition_limit)
                    });
                let id = self.take_id();
                open.insert(
                    id,
                    OpenJob {
                        parent: Some(parent),
                        genome: child,
                        start,
                        results: None,
                    },
                );
            }
        }
        let settings = ExploitSettings::from_config(&self.config);
        let jobs = open
            .iter()
            .map(|(&individual, job)| ExploitJob {
                generation: self.generation,
                individual,
                parent: job.parent,
                genome: job.genome.clone(),
                settings: settings.clone(),
                run_seed: self.config.seed,
                start: job.start.clone(),
            })
            .collect();
        self.open = Some(open);
        Ok(jobs)
    }

    /// The results of `individual`'s job, one per run, in any order of arrival.
    pub fn accept(
        &mut self,
        individual: u64,
        mut results: Vec<RunResult>,
    ) -> Result<(), ExploreError> {
        let runs = self.config.runs_per_individual;
        let settings = ExploitSettings::from_config(&self.config);
        let job = self.waiting_job(individual)?;
        let inherits = settings.keeps_search(job.genome.weight_count());
        let bad = |reason: String| ExploreError::BadResult { individual, reason };
        results.sort_by_key(|r| r.run);
        if results.len() != runs || results.iter().enumerate().any(|(i, r)| r.run as usize != i) {
            let got: Vec<u32> = results.iter().map(|r| r.run).collect();
            return Err(bad(format!("expected runs 0..{runs}, got runs {got:?}")));
        }
        let weights = job.genome.weight_count();
        for r in &results {
            if r.weights.len() != weights {
                return Err(bad(format!(
                    "run {} has {} weights; the structure has {weights}",
                    r.run,
                    r.weights.len()
                )));
            }
            if let Some(i) = r.weights.iter().position(|w| !w.is_finite()) {
                return Err(bad(format!("run {}: weight {i} is not finite", r.run)));
            }
            if !(r.error.is_finite() && r.error >= 0.0) {
                return Err(bad(format!(
                    "run {}: error {} is not a finite e ≥ 0",
                    r.run, r.error
                )));
            }
            r.check_trace(weights)
                .map_err(|reason| bad(format!("run {}: {reason}", r.run)))?;
            if let Some(search) = &r.search {
                search.check(weights).map_err(|reason| {
                    bad(format!("run {}: its search distribution: {reason}", r.run))
                })?;
            } else if inherits {
                return Err(bad(format!(
                    "run {} returned no search distribution, which cmaes.inherit_search needs",
                    r.run
                )));
            }
        }
        if !inherits {
            // Not asked for: nothing downstream reads it.
            results.iter_mut().for_each(|r| r.search = None);
        }
        job.results = Some(results);
        Ok(())
    }

    /// Gives up on `individual`'s job (its attempts ran out): it contributes no result,
    /// the worst fitness there is, and the generation goes on without it.
    pub fn fail(&mut self, individual: u64) -> Result<(), ExploreError> {
        self.waiting_job(individual)?.results = Some(Vec::new());
        Ok(())
    }

    /// The open job of `individual` that has no results yet.
    fn waiting_job(&mut self, individual: u64) -> Result<&mut OpenJob, ExploreError> {
        let generation = self.generation;
        let open = self.open.as_mut().ok_or(ExploreError::NoGenerationOpen)?;
        let job = open.get_mut(&individual).ok_or(ExploreError::UnknownJob {
            generation,
            individual,
        })?;
        if job.results.is_some() {
            return Err(ExploreError::DuplicateResults { individual });
        }
        Ok(job)
    }

    /// Ids of this generation's jobs still waiting for results.
    pub fn pending(&self) -> Vec<u64> {
        self.open
            .iter()
            .flat_map(|open| {
                open.iter()
                    .filter(|(_, j)| j.results.is_none())
                    .map(|(&id, _)| id)
            })
            .collect()
    }

    /// Selects the next population from the current one and every accepted result, for a
    /// run whose generations need no success test (see [`Self::finish_generation_with`]).
    pub fn finish_generation(&mut self) -> Result<GenerationReport, ExploreError> {
        self.finish_generation_with(None)
    }

    /// [`Self::finish_generation`]; with `success_test`, which the task's
    /// [`Task::tests_each_generation`](crate::task::Task::tests_each_generation) asks
    /// for, the generation's best (by the task's error, first of equals in (job id, run)
    /// order) takes it, and a pass solves the task. The test is CPU work: drivers call
    /// this off any async runtime.
    pub fn finish_generation_with(
        &mut self,
        mut success_test: Option<SuccessTester<'_>>,
    ) -> Result<GenerationReport, ExploreError> {
        let generation = self.generation;
        let open = self.open.as_ref().ok_or(ExploreError::NoGenerationOpen)?;
        let missing = open.values().filter(|j| j.results.is_none()).count();
        if missing > 0 {
            return Err(ExploreError::Incomplete {
                generation,
                missing,
            });
        }
        let mut offspring = Vec::new();
        let mut traces = Vec::new();
        let mut generation_fevals = 0;
        let mut tests = TestCounts::default();
        // Every run in (job id, run) order, the engine's order for counting.
        let runs: Vec<(u64, &RunResult)> = open
            .iter()
            .flat_map(|(&id, job)| {
                let results = job.results.as_deref().unwrap_or_default();
                results.iter().map(move |r| (id, r))
            })
            .collect();
        let results: Vec<&RunResult> = runs.iter().map(|&(_, r)| r).collect();
        let first = first_solution(&results, self.fevals);
        let mut generation_test = None;
        if let Some(success_test) = success_test.as_mut()
            && let Some(best) =
                (0..results.len()).min_by(|&a, &b| results[a].error.total_cmp(&results[b].error))
        {
            let (individual, result) = runs[best];
            let genome = open[&individual]
                .genome
                .with_weights(&result.weights)
                .map_err(|source| ExploreError::Genome { individual, source })?;
            let test = success_test(&genome)
                .map_err(|source| ExploreError::Test { generation, source })?
                .ok_or(ExploreError::NoSuccessTest { generation })?;
            tests.record(&test);
            generation_test = Some((best, genome, test));
        }
        for (&child, job) in open {
            for r in job.results.as_ref().expect("checked above") {
                generation_fevals += r.fevals;
                tests.add(&r.tests);
                if !r.trace.is_empty() {
                    traces.push(RunTrace {
                        individual: child,
                        run: r.run,
                        genome: job.genome.clone(),
                        points: r.trace.clone(),
                    });
                }
                let genome =
                    job.genome
                        .with_weights(&r.weights)
                        .map_err(|source| ExploreError::Genome {
                            individual: child,
                            source,
                        })?;
                offspring.push(Offspring {
                    child,
                    run: r.run,
                    generation,
                    parent: job.parent,
                    error: r.error,
                    genome,
                    search: r.search.clone(),
                });
            }
        }
        let jobs = open.len();
        // The solver, its weights, its test and its counts: a run's own claim first, then
        // the generation's tested best.
        let solver =
            match first {
                Some((winner, solved, counts)) => {
                    let (individual, result) = runs[winner];
                    let genome = open[&individual]
                        .genome
                        .with_weights(&result.weights)
                        .map_err(|source| ExploreError::Genome { individual, source })?;
                    Some((winner, genome, solved.test, counts))
                }
                None => generation_test.filter(|(_, _, test)| test.passed).map(
                    |(best, genome, test)| {
                        let counts = generation_solution(&results, best, self.fevals);
                        (best, genome, Some(test), counts)
                    },
                ),
            };
        let solution = solver.map(|(winner, genome, test, counts)| {
            let (individual, result) = runs[winner];
            Solution {
                generation,
                individual,
                run: result.run,
                genome,
                error: result.error,
                test,
                counts,
                fevals_to_generation_end: self.fevals + generation_fevals,
            }
        });
        let limits = Limits {
            max_population: self.config.max_population,
            max_results_per_individual: self.config.max_results_per_individual,
        };
        let mut next_id = self.next_id;
        // A restart drops the stalled population.
        let restarted = self.restarts();
        let kept: &[Individual] = if restarted { &[] } else { &self.population };
        self.population = select(kept, &offspring, limits, &mut next_id);
        self.next_id = next_id;
        self.open = None;
        self.fevals += generation_fevals;
        self.tests.add(&tests);
        self.generation += 1;
        let solved = solution.is_some();
        if solved {
            self.solution = solution;
        }

        let Some(best) = self.population.first() else {
            return Err(ExploreError::NoSurvivors { generation });
        };
        let mut errors: Vec<f64> = self.population.iter().map(|i| i.error).collect();
        errors.sort_by(f64::total_cmp);
        let mid = errors.len() / 2;
        let median_error = if errors.len() % 2 == 1 {
            errors[mid]
        } else {
            (errors[mid - 1] + errors[mid]) / 2.0
        };
        self.finished = self.generation >= self.config.generations
            || solved
            || self
                .config
                .max_total_fevals
                .is_some_and(|max| self.fevals >= max)
            || self.config.target_error.is_some_and(|t| best.error <= t);
        Ok(GenerationReport {
            generation,
            best_error: best.error,
            median_error,
            best_id: best.id,
            best_neurons: best.genome.neuron_count(),
            best_weights: best.genome.weight_count(),
            population: self.population.len(),
            jobs,
            generation_fevals,
            fevals: self.fevals,
            tests,
            solved,
            restarted,
            traces,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CmaesConfig;
    use crate::task::{QuadraticTask, Task};

    fn config() -> RunConfig {
        RunConfig {
            seed: 3,
            generations: 4,
            max_population: 6,
            cmaes: CmaesConfig {
                max_fevals: 300,
                ..CmaesConfig::default()
            },
            ..RunConfig::default()
        }
    }

    fn start(config: RunConfig) -> (QuadraticTask, Exploration) {
        let task = QuadraticTask {
            inputs: 3,
            outputs: 2,
        };
        let initial = Genome::minimal(task.inputs(), task.outputs()).unwrap();
        (task, Exploration::new(config, initial).unwrap())
    }

    fn structure(genome: &Genome) -> Genome {
        genome
            .with_weights(&vec![0.0; genome.weight_count()])
            .unwrap()
    }

    #[test]
    fn children_are_valid_and_never_an_unchanged_structure() {
        let (task, mut exploration) = start(config());
        while !exploration.is_finished() {
            let parents: BTreeMap<u64, Genome> = exploration
                .population()
                .iter()
                .map(|p| (p.id, p.genome.clone()))
                .collect();
            let jobs = exploration.jobs_for_generation().unwrap();
            assert_eq!(jobs.len(), parents.len().max(1));
            for job in &jobs {
                let genes = job.genome.genes().to_vec();
                Genome::new(job.genome.inputs(), job.genome.outputs(), genes).expect("valid child");
                if let Some(parent) = job.parent {
                    assert_ne!(structure(&job.genome), structure(&parents[&parent]));
                }
                exploration
                    .accept(job.individual, job.run_all(&task, 2).unwrap())
                    .unwrap();
            }
            let report = exploration.finish_generation().unwrap();
            assert!(report.population <= 6 && report.population >= 1);
        }
        assert_eq!(exploration.generation(), 4);
    }

    /// A search whose best has not improved for `restart_after` generations starts again
    /// from the initial structure and drops the stalled population.
    #[test]
    fn a_stalled_search_restarts_from_the_initial_structure() {
        let (task, mut exploration) = start(RunConfig {
            restart_after: 1,
            generations: 6,
            ..config()
        });
        let initial = structure(&Genome::minimal(3, 2).unwrap());
        let mut restarts = Vec::new();
        while !exploration.is_finished() {
            let generation = exploration.generation();
            let jobs = exploration.jobs_for_generation().unwrap();
            for job in &jobs {
                // Every result scores alike, so no child ever beats its parent.
                let results = job
                    .run_all(&task, 1)
                    .unwrap()
                    .into_iter()
                    .map(|r| RunResult { error: 5.0, ..r })
                    .collect();
                exploration.accept(job.individual, results).unwrap();
            }
            let report = exploration.finish_generation().unwrap();
            if report.restarted {
                restarts.push(generation);
                assert_eq!(jobs.len(), 1);
                assert_eq!(jobs[0].parent, None);
                assert_eq!(structure(&jobs[0].genome), initial);
                // Only the restart's own individuals survive it.
                assert!(
                    exploration
                        .population()
                        .iter()
                        .all(|i| i.generation == generation)
                );
            } else if generation > 0 {
                assert!(jobs.iter().all(|j| j.parent.is_some()));
            }
        }
        // Generation 0's best is one generation old after generation 1: 2 restarts, then 4.
        assert_eq!(restarts, vec![2, 4]);
        // 0 never restarts: the same run, without a restart, stalls in one population.
        let (task, mut never) = start(RunConfig {
            restart_after: 0,
            generations: 6,
            ..config()
        });
        while !never.is_finished() {
            for job in never.jobs_for_generation().unwrap() {
                let results = job.run_all(&task, 1).unwrap();
                let results = results
                    .into_iter()
                    .map(|r| RunResult { error: 5.0, ..r })
                    .collect();
                never.accept(job.individual, results).unwrap();
            }
            assert!(!never.finish_generation().unwrap().restarted);
        }
        assert_eq!(never.champion().unwrap().generation, 0);
    }

    #[test]
    fn arrival_order_does_not_matter() {
        let run = |reverse: bool| {
            let (task, mut exploration) = start(config());
            let mut reports = Vec::new();
            while !exploration.is_finished() {
                let mut jobs = exploration.jobs_for_generation().unwrap();
                if reverse {
                    jobs.reverse();
                }
                for job in &jobs {
                    let mut results = job.run_all(&task, 1).unwrap();
                    if reverse {
                        results.reverse();
                    }
                    exploration.accept(job.individual, results).unwrap();
                }
                reports.push(exploration.finish_generation().unwrap());
            }
            (reports, exploration.champion().unwrap().clone())
        };
        assert_eq!(run(false), run(true));
    }

    #[test]
    fn misuse_and_bad_results_are_refused() {
        let (task, mut exploration) = start(config());
        assert!(matches!(
            exploration.finish_generation(),
            Err(ExploreError::NoGenerationOpen)
        ));
        let jobs = exploration.jobs_for_generation().unwrap();
        assert!(matches!(
            exploration.jobs_for_generation(),
            Err(ExploreError::GenerationOpen { generation: 0 })
        ));
        assert!(matches!(
            exploration.finish_generation(),
            Err(ExploreError::Incomplete { missing: 1, .. })
        ));
        let job = &jobs[0];
        let good = job.run_all(&task, 1).unwrap();
        assert!(matches!(
            exploration.accept(99, good.clone()),
            Err(ExploreError::UnknownJob { individual: 99, .. })
        ));
        let refused = |exploration: &mut Exploration, results: Vec<RunResult>, says: &str| {
            let err = exploration
                .accept(job.individual, results)
                .unwrap_err()
                .to_string();
            assert!(err.contains(says), "{err}");
        };
        refused(&mut exploration, good[..2].to_vec(), "expected runs 0..3");
        let mut short = good.clone();
        short[1].weights.pop();
        refused(
            &mut exploration,
            short,
            "has 5 weights; the structure has 6",
        );
        let mut nan = good.clone();
        nan[2].weights[0] = f64::NAN;
        refused(&mut exploration, nan, "weight 0 is not finite");
        let mut bad_error = good.clone();
        bad_error[0].error = f64::INFINITY;
        refused(&mut exploration, bad_error, "is not a finite e");
        exploration.accept(job.individual, good.clone()).unwrap();
        assert!(matches!(
            exploration.accept(job.individual, good),
            Err(ExploreError::DuplicateResults { .. })
        ));
        assert!(exploration.pending().is_empty());
        let report = exploration.finish_generation().unwrap();
        assert_eq!((report.generation, report.jobs), (0, 1));
        assert_eq!(report.fevals, report.generation_fevals);
    }

    #[test]
    fn a_failed_job_contributes_nothing() {
        let (task, mut exploration) = start(config());
        let jobs = exploration.jobs_for_generation().unwrap();
        exploration.fail(jobs[0].individual).unwrap();
        assert!(matches!(
            exploration.finish_generation(),
            Err(ExploreError::NoSurvivors { generation: 0 })
        ));
        let (_, mut exploration) = start(config());
        let jobs = exploration.jobs_for_generation().unwrap();
        exploration
            .accept(0, jobs[0].run_all(&task, 1).unwrap())
            .unwrap();
        exploration.finish_generation().unwrap();
        let before: Vec<u64> = exploration.population().iter().map(|p| p.id).collect();
        let jobs = exploration.jobs_for_generation().unwrap();
        assert_eq!(jobs.len(), 2);
        exploration.fail(jobs[0].individual).unwrap();
        assert!(matches!(
            exploration.fail(jobs[0].individual),
            Err(ExploreError::DuplicateResults { .. })
        ));
        exploration
            .accept(jobs[1].individual, jobs[1].run_all(&task, 1).unwrap())
            .unwrap();
        exploration.finish_generation().unwrap();
        let after: Vec<u64> = exploration.population().iter().map(|p| p.id).collect();
        assert!(!after.contains(&jobs[0].individual), "{after:?}");
        assert!(
            before.iter().all(|id| after.contains(id)),
            "{before:?} → {after:?}"
        );
    }

    /// Runs `exploration` to its end; the reports and the champion.
    fn run_to_end(
        task: &QuadraticTask,
        mut exploration: Exploration,
    ) -> (Vec<GenerationReport>, Individual) {
        let mut reports = Vec::new();
        while !exploration.is_finished() {
            for job in exploration.jobs_for_generation().unwrap() {
                exploration
                    .accept(job.individual, job.run_all(task, 1).unwrap())
                    .unwrap();
            }
            reports.push(exploration.finish_generation().unwrap());
        }
        (reports, exploration.champion().unwrap().clone())
    }

    #[test]
    fn a_resumed_run_is_the_uninterrupted_one() {
        let (task, exploration) = start(config());
        let (reports, champion) = run_to_end(&task, exploration);
        for stop_after in 0..4 {
            let (task, mut exploration) = start(config());
            let mut before = Vec::new();
            for _ in 0..stop_after {
                for job in exploration.jobs_for_generation().unwrap() {
                    exploration
                        .accept(job.individual, job.run_all(&task, 1).unwrap())
                        .unwrap();
                }
                before.push(exploration.finish_generation().unwrap());
            }
            let snapshot = exploration.snapshot().unwrap();
            let resumed =
                Exploration::resume(config(), exploration.initial.clone(), snapshot).unwrap();
            let (after, resumed_champion) = run_to_end(&task, resumed);
            before.extend(after);
            assert_eq!(before, reports, "stopped after {stop_after} generations");
            assert_eq!(resumed_champion, champion);
        }
        // A generation in flight has no snapshot.
        let (_, mut exploration) = start(config());
        exploration.jobs_for_generation().unwrap();
        assert!(matches!(
            exploration.snapshot(),
            Err(ExploreError::GenerationOpen { generation: 0 })
        ));
    }

    #[test]
    fn a_snapshot_the_run_could_not_be_in_is_refused() {
        let (task, mut exploration) = start(config());
        for _ in 0..2 {
            for job in exploration.jobs_for_generation().unwrap() {
                exploration
                    .accept(job.individual, job.run_all(&task, 1).unwrap())
                    .unwrap();
            }
            exploration.finish_generation().unwrap();
        }
        let good = exploration.snapshot().unwrap();
        assert!(good.population.len() >= 2, "{}", good.population.len());
        let initial = exploration.initial.clone();
        let refused = |edit: &dyn Fn(&mut Snapshot), says: &str| {
            let mut bad = good.clone();
            edit(&mut bad);
            let err = Exploration::resume(config(), initial.clone(), bad)
                .expect_err("refused")
                .to_string();
            assert!(err.contains(says), "{err}");
        };
        refused(&|s| s.population[0].error = f64::NAN, "is not a finite e");
        refused(&|s| s.next_id = 1, "not below next_id");
        refused(
            &|s| s.population[1].id = s.population[0].id,
            "appears twice",
        );
        refused(&|s| s.population.swap(0, 1), "ranked after a worse");
        refused(&|s| s.population.clear(), "only generation 0 starts");
        refused(
            &|s| s.population[0].generation = 7,
            "not before generation 2",
        );
        refused(
            &|s| s.population[0].genome = Genome::minimal(2, 2).unwrap(),
            "2 inputs and 2 outputs",
        );
        refused(
            &|s| {
                let extra = s.population[0].clone();
                s.population.extend(std::iter::repeat_n(extra, 6));
            },
            "more than max_population = 6",
        );
        // A saved solution must be one this run could have found; a run with one is over.
        let solution = Solution {
            generation: 1,
            individual: good.population[0].id,
            run: 0,
            genome: good.population[0].genome.clone(),
            error: good.population[0].error,
            test: None,
            counts: SolutionCounts {
                evaluations: 40,
                neat_style: 40,
                to_iteration_end: 45,
            },
            fevals_to_generation_end: good.fevals,
        };
        let with = |solution: &Solution| {
            let solution = solution.clone();
            move |s: &mut Snapshot| s.solution = Some(solution.clone())
        };
        let solved = {
            let mut s = good.clone();
            with(&solution)(&mut s);
            Exploration::resume(config(), initial.clone(), s).unwrap()
        };
        assert!(solved.is_finished());
        assert_eq!(solved.solution(), Some(&solution));
        refused(
            &with(&Solution {
                genome: Genome::minimal(2, 2).unwrap(),
                ..solution.clone()
            }),
            "the solution has 2 inputs",
        );
        refused(
            &with(&Solution {
                generation: 2,
                ..solution.clone()
            }),
            "not from a finished generation",
        );
        refused(
            &with(&Solution {
                counts: SolutionCounts {
                    evaluations: 41,
                    ..solution.counts
                },
                ..solution.clone()
            }),
            "inconsistent",
        );
        refused(
            &with(&Solution {
                fevals_to_generation_end: good.fevals + 1,
                ..solution.clone()
            }),
            "inconsistent",
        );
        // A finished run resumes as finished.
        let done = Exploration::resume(
            RunConfig {
                generations: 2,
                ..config()
            },
            initial,
            good,
        )
        .unwrap();
        assert!(done.is_finished());
    }

    #[test]
    fn a_reached_target_stops_the_run() {
        let (task, mut exploration) = start(RunConfig {
            target_error: Some(1.0),
            ..config()
        });
        let jobs = exploration.jobs_for_generation().unwrap();
        exploration
            .accept(jobs[0].individual, jobs[0].run_all(&task, 1).unwrap())
            .unwrap();
        let report = exploration.finish_generation().unwrap();
        assert!(report.best_error <= 1.0, "{report:?}");
        assert!(exploration.is_finished());
        assert!(matches!(
            exploration.jobs_for_generation(),
            Err(ExploreError::Finished)
        ));
    }

    #[test]
    fn a_spent_evaluation_budget_stops_the_run_after_its_generation() {
        let (task, mut exploration) = start(RunConfig {
            generations: 50,
            max_total_fevals: Some(1),
            ..config()
        });
        let jobs = exploration.jobs_for_generation().unwrap();
        exploration
            .accept(jobs[0].individual, jobs[0].run_all(&task, 1).unwrap())
            .unwrap();
        let report = exploration.finish_generation().unwrap();
        assert!(report.fevals > 1);
        assert!(exploration.is_finished());
        // A resumed run knows it too, and one with budget left goes on.
        let snapshot = exploration.snapshot().unwrap();
        let initial = exploration.initial.clone();
        let resumed = Exploration::resume(
            exploration.config.clone(),
            initial.clone(),
            snapshot.clone(),
        );
        assert!(resumed.unwrap().is_finished());
        let more = RunConfig {
            max_total_fevals: Some(snapshot.fevals + 1),
            ..exploration.config.clone()
        };
        assert!(
            !Exploration::resume(more, initial, snapshot)
                .unwrap()
                .is_finished()
        );
    }
}
