//! The one generation loop ([`drive`]): it owns the exploration, the reporting, the
//! checkpoints and the end of a run, and hands each generation's jobs to a
//! [`JobRunner`]: the [`ThreadPool`] here, or the master's cluster. In-process and
//! cluster runs agree by construction: both are this loop, and results are accepted by
//! individual id, whatever order they came back in.

use std::time::Instant;

use crate::config::RunConfig;
use crate::exploit::{ExploitError, ExploitJob, RunResult, TestCounts};
use crate::explore::{
    Exploration, ExploreError, GenerationReport, Snapshot, Solution, SuccessTester,
};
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
    /// Whenever more of generation `generation`'s work has ended.
    fn progress(&mut self, _generation: u32, _progress: &Progress) {}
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
    /// Before generation `generation` runs: for each of its jobs, in order, the results
    /// an earlier process of this run had for it (see `job_done`), if any. Those jobs
    /// are not run again: a job's results depend only on the job, so they are the bits a
    /// rerun would give.
    fn journaled(
        &mut self,
        _generation: u32,
        jobs: &[ExploitJob],
    ) -> Result<Vec<Option<Vec<RunResult>>>, ReportError> {
        Ok(vec![None; jobs.len()])
    }
    /// A job of generation `generation` has its final results, before the generation
    /// ends: a run stopped or killed mid-generation keeps them for its resume.
    fn job_done(
        &mut self,
        _generation: u32,
        _job: &ExploitJob,
        _results: &[RunResult],
    ) -> Result<(), ReportError> {
        Ok(())
    }
}

/// What a [`JobRunner`] tells as a generation's jobs end.
pub trait GenerationEvents {
    /// More of the generation's work has ended.
    fn progress(&mut self, progress: Progress);
    /// A job has its final results (each job once, before the runner returns).
    fn job_done(&mut self, job: &ExploitJob, results: &[RunResult]);
}

/// A closure hears the progress alone.
impl<F: FnMut(Progress)> GenerationEvents for F {
    fn progress(&mut self, progress: Progress) {
        self(progress)
    }

    fn job_done(&mut self, _job: &ExploitJob, _results: &[RunResult]) {}
}

/// A reporter that keeps everything in memory, for tests.
#[derive(Debug, Default)]
pub struct MemoryReporter {
    /// The configuration `start` was given; none before the run starts.
    pub config: Option<RunConfig>,
    /// Each finished generation's report, in order.
    pub generations: Vec<GenerationReport>,
    /// The best individual so far after each generation, in order.
    pub champions: Vec<Individual>,
    /// Every progress report, over every generation, in order.
    pub progress: Vec<Progress>,
}

/// How far a generation's work has come, as a runner counts it: in jobs (a cluster) or
/// in optimisation runs (the in-process pool, whose runs end one by one).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Units ended (done, or given up).
    pub ended: usize,
    /// Units in the generation.
    pub total: usize,
    /// What a unit is: "jobs" or "runs".
    pub unit: &'static str,
    /// Evaluations spent by the ended units.
    pub fevals: u64,
}

impl Reporter for MemoryReporter {
    fn start(&mut self, config: &RunConfig) -> Result<(), ReportError> {
        self.config = Some(config.clone());
        Ok(())
    }

    fn progress(&mut self, _generation: u32, progress: &Progress) {
        self.progress.push(*progress);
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

/// Why a run could not go on to its configured stop.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The exploration failed: making jobs, accepting results or finishing a generation.
    #[error(transparent)]
    Explore(#[from] ExploreError),
    /// An optimisation run failed, in the task or the optimiser.
    #[error(transparent)]
    Exploit(#[from] ExploitError),
    /// The reporter could not record the run's progress.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// The job runner could not bring a generation's jobs to their end.
    #[error(transparent)]
    Runner(#[from] RunnerError),
}

/// Why a runner could not bring a generation's jobs to their end.
#[derive(Debug, thiserror::Error)]
pub enum RunnerError {
    /// A stop was asked for; the run ends after its last finished generation.
    #[error("interrupted in generation {generation}")]
    Interrupted {
        /// The generation whose jobs were running when the stop came.
        generation: u32,
    },
    /// One of the jobs' optimisation runs failed.
    #[error(transparent)]
    Exploit(#[from] ExploitError),
    /// The runner itself failed, for a reason of its own (given as text).
    #[error("the job runner: {0}")]
    Failed(String),
}

/// A generation's outcome: each individual's runs' results, or none for a job given up.
pub type Outcomes = Vec<(u64, Option<Vec<RunResult>>)>;

/// Each job of a generation, run to its results: where, how and in what order is the
/// runner's business.
pub trait JobRunner {
    /// Runs `jobs` (of `generation`) and returns, for each individual, its runs' results,
    /// or none when its job was given up (the individual then gets the worst fitness).
    /// `events` hears how far the generation has come (once at its start, then whenever
    /// that grows), and each job's results as soon as they are final.
    fn run_generation(
        &mut self,
        generation: u32,
        jobs: Vec<ExploitJob>,
        events: &mut dyn GenerationEvents,
    ) -> Result<Outcomes, RunnerError>;

    /// Told each generation's report once it is selected (the cluster's status reply).
    fn generation_finished(&mut self, _report: &GenerationReport) {}
}

/// The task's success test of `genome` with its own weights: what ends a generation of a
/// task that [`Task::tests_each_generation`].
pub fn test_genome(task: &dyn Task, genome: &Genome) -> Result<Option<SuccessTest>, TaskError> {
    task.evaluator(genome)?.success_test(&genome.weights())
}

/// Ends the open generation, with the success test of its best when the task asks for it.
pub fn finish_generation(
    exploration: &mut Exploration,
    task: &dyn Task,
) -> Result<GenerationReport, ExploreError> {
    let mut test = |genome: &Genome| test_genome(task, genome);
    let tester: Option<SuccessTester<'_>> = if task.tests_each_generation() {
        Some(&mut test)
    } else {
        None
    };
    exploration.finish_generation_with(tester)
}

/// How a finished run ended.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// The best individual of the run.
    pub champion: Individual,
    /// Generations finished, counting generation 0.
    pub generations: u32,
    /// Evaluations spent by every finished generation's jobs.
    pub fevals: u64,
    /// The solution, for a task with a success rule that a run solved.
    pub solution: Option<Solution>,
    /// Success tests made by the finished generations.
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

/// Runs `exploration` (new, or resumed from a snapshot) on a [`ThreadPool`] until the
/// configuration's stop.
pub fn continue_in_process(
    task: &dyn Task,
    exploration: Exploration,
    threads: usize,
    reporter: &mut dyn Reporter,
) -> Result<RunSummary, DriverError> {
    drive(
        task,
        exploration,
        &mut ThreadPool::new(task, threads),
        reporter,
    )
}

/// The generation loop: each generation's jobs through `runner`, their results accepted,
/// the generation finished (its best tested when the task asks), reported and
/// checkpointed, until the configuration's stop.
pub fn drive(
    task: &dyn Task,
    mut exploration: Exploration,
    runner: &mut dyn JobRunner,
    reporter: &mut dyn Reporter,
) -> Result<RunSummary, DriverError> {
    let started = Instant::now();
    reporter.start(exploration.config())?;
    while !exploration.is_finished() {
        let generation = exploration.generation();
        let jobs = exploration.jobs_for_generation()?;
        let journaled = reporter.journaled(generation, &jobs)?;
        if journaled.len() != jobs.len() {
            return Err(ReportError(format!(
                "the journal answered for {} of generation {generation}'s {} jobs",
                journaled.len(),
                jobs.len()
            ))
            .into());
        }
        let mut outcomes = Vec::with_capacity(jobs.len());
        let mut to_run = Vec::with_capacity(jobs.len());
        for (job, results) in jobs.into_iter().zip(journaled) {
            match results {
                Some(results) => outcomes.push((job.individual, Some(results))),
                None => to_run.push(job),
            }
        }
        let mut events = DriveEvents {
            generation,
            reporter: &mut *reporter,
            failed: None,
        };
        let ran = runner.run_generation(generation, to_run, &mut events);
        if let Some(err) = events.failed {
            return Err(err.into());
        }
        outcomes.extend(ran?);
        for (individual, results) in outcomes {
            match results {
                Some(results) => exploration.accept(individual, results)?,
                None => exploration.fail(individual)?,
            }
        }
        let report = finish_generation(&mut exploration, task)?;
        runner.generation_finished(&report);
        let champion = exploration
            .champion()
            .expect("a finished generation has a population");
        reporter.generation(&report, started.elapsed().as_secs_f64(), champion)?;
        reporter.checkpoint(&exploration.snapshot()?)?;
    }
    Ok(RunSummary::of(&exploration))
}

/// The reporter behind a runner's events; the first failure to record a job ends the run
/// once the runner returns.
struct DriveEvents<'r> {
    generation: u32,
    reporter: &'r mut dyn Reporter,
    failed: Option<ReportError>,
}

impl GenerationEvents for DriveEvents<'_> {
    fn progress(&mut self, progress: Progress) {
        self.reporter.progress(self.generation, &progress);
    }

    fn job_done(&mut self, job: &ExploitJob, results: &[RunResult]) {
        if self.failed.is_none()
            && let Err(err) = self.reporter.job_done(self.generation, job, results)
        {
            self.failed = Some(err);
        }
    }
}

/// Runs a generation's (job, run) pairs on threads of this process. Results are put back
/// in their slots, so the run is the same whatever the number of threads.
pub struct ThreadPool<'t> {
    task: &'t dyn Task,
    threads: usize,
    stop: Option<&'t std::sync::atomic::AtomicBool>,
}

impl<'t> ThreadPool<'t> {
    /// A pool of `threads` threads (at least one) on `task`.
    pub fn new(task: &'t dyn Task, threads: usize) -> Self {
        ThreadPool {
            task,
            threads: threads.max(1),
            stop: None,
        }
    }

    /// The pool, interrupted once `stop` is set: the runs in progress finish, no other
    /// starts, and the generation ends as [`RunnerError::Interrupted`].
    pub fn stopped_by(self, stop: &'t std::sync::atomic::AtomicBool) -> Self {
        ThreadPool {
            stop: Some(stop),
            ..self
        }
    }
}

impl JobRunner for ThreadPool<'_> {
    fn run_generation(
        &mut self,
        generation: u32,
        jobs: Vec<ExploitJob>,
        events: &mut dyn GenerationEvents,
    ) -> Result<Outcomes, RunnerError> {
        let task = self.task;
        let never = std::sync::atomic::AtomicBool::new(false);
        let stop = self.stop.unwrap_or(&never);
        // Every (job, run) pair, in order: the slots results are put back in.
        let work: Vec<(usize, u32)> = jobs
            .iter()
            .enumerate()
            .flat_map(|(j, job)| (0..job.settings.runs as u32).map(move |run| (j, run)))
            .collect();
        let (mut ended, mut fevals) = (0, 0);
        events.progress(Progress {
            ended,
            total: work.len(),
            unit: "runs",
            fevals,
        });
        // Each job's runs as they end, until the last one makes the job's results final.
        let mut finished: Vec<Vec<Option<RunResult>>> = jobs
            .iter()
            .map(|job| vec![None; job.settings.runs])
            .collect();
        // Threads the runs leave idle evaluate candidates within a run.
        let per_run = (self.threads / work.len().max(1)).max(1);
        let never_cancel = std::sync::atomic::AtomicBool::new(false);
        let results = crate::pool::run_indexed_until(
            work.len(),
            self.threads,
            stop,
            |item| {
                let (job, run) = work[item];
                jobs[job].run_one_on(task, run, per_run, &never_cancel)
            },
            |item, result| {
                ended += 1;
                fevals += result.as_ref().map_or(0, |r| r.fevals);
                events.progress(Progress {
                    ended,
                    total: work.len(),
                    unit: "runs",
                    fevals,
                });
                let (job, run) = work[item];
                if let Ok(result) = result {
                    finished[job][run as usize] = Some(result.clone());
                    if finished[job].iter().all(Option::is_some) {
                        let results: Vec<RunResult> =
                            finished[job].iter_mut().filter_map(Option::take).collect();
                        events.job_done(&jobs[job], &results);
                    }
                }
            },
        )
        .ok_or(RunnerError::Interrupted { generation })?;
        let mut results = results.into_iter();
        let mut outcomes = Vec::with_capacity(jobs.len());
        for job in &jobs {
            let runs = results
                .by_ref()
                .take(job.settings.runs)
                .collect::<Result<Vec<_>, _>>()?;
            outcomes.push((job.individual, Some(runs)));
        }
        Ok(outcomes)
    }
}
