//! `eant-master seeds`: one configuration for many seeds, in process, and the summary
//! its task gives of them (`TaskTools::seeds`; the pole benchmarks': success rate,
//! median, mean and range of the evaluation counts, generalisation scores, network sizes).

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use eant_common::config::RunConfig;
use eant_common::driver::{ReportError, Reporter, continue_in_process};
use eant_common::explore::{Exploration, GenerationReport};
use eant_common::registry::Registry;
use eant_common::select::Individual;
use eant_common::task::initial_genome;

/// `eant-master seeds`: the configuration, the seeds and the outputs.
#[derive(Clone, Debug, clap::Args)]
pub struct SeedsArgs {
    /// A TOML file of run settings; without one, the task's preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The fitness task, over the config file's.
    #[arg(long)]
    pub task: Option<String>,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    pub first: u64,
    /// How many seeds: first, first + 1, ...
    #[arg(long = "seeds", default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    pub count: u64,
    /// Threads for each run's optimisations (default: every core).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// Also write every run's record, one JSON object per line, to this file.
    #[arg(long)]
    pub jsonl: Option<PathBuf>,
    /// Also write every solved run's solution genome to `DIR/<seed>.json` (created).
    #[arg(long, value_name = "DIR")]
    pub solutions: Option<PathBuf>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Records nothing: a seed's outcome is its summary.
struct Quiet;

impl Reporter for Quiet {
    fn start(&mut self, _config: &RunConfig) -> Result<(), ReportError> {
        Ok(())
    }

    fn generation(
        &mut self,
        _report: &GenerationReport,
        _wall_seconds: f64,
        _champion: &Individual,
    ) -> Result<(), ReportError> {
        Ok(())
    }
}

/// The configuration of every seed: the file (or the task's preset), the task override.
fn base_config(registry: &Registry, args: &SeedsArgs) -> Result<RunConfig> {
    Ok(match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            registry
                .config_from_toml(&text, args.task.as_deref())
                .with_context(|| format!("{}", path.display()))?
        }
        None => registry.config_from_toml("", args.task.as_deref())?,
    })
}

/// Runs every seed and prints each one's line, then the summary; returns the summary
/// as JSON.
pub fn seeds(registry: &Registry, args: &SeedsArgs) -> Result<String> {
    let base = base_config(registry, args)?;
    let threads = crate::modes::run::threads_or_every_core(args.threads);
    let Some(mut tally) = registry.tools(&base.task)?.seeds(&base) else {
        bail!(
            "seeds summarises a task's evaluations to a solution; task {} has no such summary \
             (tasks with one: {}; use run)",
            base.task,
            crate::tools::tasks_offering(registry, |tools, preset| tools.seeds(preset).is_some())
        );
    };
    let mut jsonl = match &args.jsonl {
        Some(path) => Some(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        ),
        None => None,
    };
    if let Some(dir) = &args.solutions {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    for seed in args.first..args.first + args.count {
        let config = RunConfig {
            seed,
            ..base.clone()
        };
        let task = registry.build(&config)?;
        let initial = initial_genome(task.as_ref(), &config)?;
        let started = std::time::Instant::now();
        let exploration = Exploration::new(config.clone(), initial)?;
        let summary = continue_in_process(task.as_ref(), exploration, threads, &mut Quiet)
            .with_context(|| format!("seed {seed}"))?;
        let outcome = tally.add(&config, &summary);
        if let (Some(dir), Some(solution)) = (&args.solutions, &summary.solution) {
            let path = dir.join(format!("{seed}.json"));
            std::fs::write(&path, solution.genome.to_json())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        tracing::info!(
            seed,
            solved = outcome.solved,
            evaluations = outcome.evaluations,
            seconds = started.elapsed().as_secs_f64(),
            record = %outcome.record,
            "seed finished"
        );
        if !args.json {
            eant_worker::logs::say(&outcome.line);
        }
        if let (Some(file), Some(path)) = (jsonl.as_mut(), &args.jsonl) {
            writeln!(file, "{}", outcome.record)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    let (text, json) = tally.summary();
    if args.json {
        eant_worker::logs::say(&json);
    } else {
        eant_worker::logs::say(&text);
    }
    Ok(json)
}
