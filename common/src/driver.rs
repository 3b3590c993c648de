//! The in-process driver: the whole EANT loop on a pool of threads, with no networking.
//! Tests use it, and so does the master until the cluster exists. The (job, run) pairs of
//! a generation are spread over the threads; results are put back in their slots and
//! accepted in id order, so the run is the same whatever the number of threads.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use crate::config::RunConfig;
use crate::exploit::TestCounts;
use crate::exploit::{ExploitError, RunResult};
use crate::explore::{Exploration, ExploreError, GenerationReport, Snapshot, Solution};
use crate::genome::Genome;
use crate::select::Individual;
use crate::task::{SuccessTest, Task, TaskError};

/// A reporter could not record the run's progress (e.g. its output file failed).
#[derive(Debug, thiserror::Error)]
#[error("reporting the run: {0}")]
pub struct ReportError(pub String);

/// Receives a run's progress: the files of `--out`, a terminal, or a test's memory.
pub trait Reporter {
    /// Once, before generation 0, with the effective configuration.
    fn start(&mut self, config: &RunConfig) -> Result<(), ReportError>;
    /// When one of the generation's jobs has all its results.
    fn job_done(&mut self, _generation: u32, _done: usize, _total: usize) {}
    /// After each generation: its report, seconds since the run started, and the best
    /// individual so far.
    fn generation(
        &mut self,
        report: &GenerationReport,
        wall_seconds: f64,
        champion: &Individual,
    ) -> Result<(), ReportError>;
    /// After each `generation`: the state a resumed run would start from.
    fn checkpoint(&mut self, _snapshot: &Snapshot) -> Result<(), ReportError> {
        Ok(())
    }
}

/// A reporter that keeps everything in memory, for tests.
#[derive(Debug, Default)]
pub struct MemoryReporter {
    pub config: Option<RunConfig>,
    pub generations: Vec<GenerationReport>,
    pub champions: Vec<Individual>,
    pub jobs_done: usize,
}

impl Reporter for MemoryReporter {
    fn start(&mut self, config: &RunConfig) -> Result<(), ReportError> {
        self.config = Some(config.clone());
        Ok(())
    }

    fn job_done(&mut self, _generation: u32, _done: usize, _total: usize) {
        self.jobs_done += 1;
    }

    fn generation(
        &mut self,
        report: &GenerationReport,
        _wall_seconds: f64,
        champion: &Individual,
    ) -> Result<(), ReportError> {
        self.generations.push(report.clone());
        self.champions.push(champion.clone());
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error(transparent)]
    Explore(#[from] ExploreError),
    #[error(transparent)]
    Exploit(#[from] ExploitError),
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// The task's success test of `genome` with its own weights: what ends a generation of a
/// run that [`RunConfig::tests_each_generation`].
pub fn test_genome(task: &dyn Task, genome: &Genome) -> Result<Option<SuccessTest>, TaskError> {
    task.evaluator(genome)?.success_test(&genome.weights())
}

/// How a finished run ended.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub champion: Individual,
    pub generations: u32,
    pub fevals: u64,
    /// The solution, for a task with a success rule that a run solved.
    pub solution: Option<Solution>,
    pub tests: TestCounts,
}

impl RunSummary {
    /// The summary of a finished run.
    pub fn of(exploration: &Exploration) -> Self {
        RunSummary {
            champion: exploration
                .champion()
                .expect("a finished run has a population")
                .clone(),
            generations: exploration.generation(),
            fevals: exploration.fevals(),
            solution: exploration.solution().cloned(),
            tests: exploration.tests(),
        }
    }
}

/// Runs EANT from `initial` on `task` until the configuration's stop, on `threads`
/// threads (at least one).
pub fn run_in_process(
    task: &dyn Task,
    config: RunConfig,
    initial: Genome,
    threads: usize,
    reporter: &mut dyn Reporter,
) -> Result<RunSummary, DriverError> {
    let exploration = Exploration::new(config, initial)?;
    continue_in_process(task, exploration, threads, reporter)
}

/// Runs `exploration` (new, or resumed from a snapshot) until the configuration's stop.
pub fn continue_in_process(
    task: &dyn Task,
    mut exploration: Exploration,
    threads: usize,
    reporter: &mut dyn Reporter,
) -> Result<RunSummary, DriverError> {
    let started = Instant::now();
    reporter.start(exploration.config())?;
    let runs = exploration.config().runs_per_individual;
    while !exploration.is_finished() {
        let generation = exploration.generation();
        let jobs = exploration.jobs_for_generation()?;
        let work = jobs.len() * runs;
        let mut slots: Vec<Option<Result<RunResult, ExploitError>>> =
            (0..work).map(|_| None).collect();
        let next = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            let (sender, receiver) = mpsc::channel();
            for _ in 0..threads.clamp(1, work.max(1)) {
                let sender = sender.clone();
                let (jobs, next) = (&jobs, &next);
                scope.spawn(move || {
                    loop {
                        let item = next.fetch_add(1, Ordering::Relaxed);
                        if item >= work {
                            break;
                        }
                        let result = jobs[item / runs].run_one(task, (item % runs) as u32);
                        if sender.send((item, result)).is_err() {
                            break;
                        }
                    }
                });
            }
            drop(sender);
            let mut remaining: Vec<usize> = vec![runs; jobs.len()];
            let mut done = 0;
            for (item, result) in receiver {
                slots[item] = Some(result);
                let job = item / runs;
                remaining[job] -= 1;
                if remaining[job] == 0 {
                    done += 1;
                    reporter.job_done(generation, done, jobs.len());
                }
            }
        });
        let mut slots = slots.into_iter();
        for job in &jobs {
            let results = slots
                .by_ref()
                .take(runs)
                .map(|slot| slot.expect("every work item was run"))
                .collect::<Result<Vec<_>, _>>()?;
            exploration.accept(job.individual, results)?;
        }
        let report = exploration.finish_generation_with(&mut |genome| test_genome(task, genome))?;
        let champion = exploration
            .champion()
            .expect("a finished generation has a population");
        reporter.generation(&report, started.elapsed().as_secs_f64(), champion)?;
        reporter.checkpoint(&exploration.snapshot()?)?;
    }
    Ok(RunSummary::of(&exploration))
}
