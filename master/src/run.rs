//! `eant-master run`: an EANT run on the servo task or a pole benchmark, on the cluster or
//! in process, with its outputs in `--out`: `config.toml` (the effective settings),
//! `generations.jsonl` (one line per generation), `champion.json` (the best genome,
//! loadable by `eant-master eval`), `checkpoint.json` (what `--resume` continues from)
//! and, for a pole task, `summary.json` (the evaluation counts) and `solution.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use eant_common::config::{RunConfig, Strategy, TaskName};
use eant_common::driver::continue_in_process;
use eant_common::explore::Exploration;

use crate::checkpoint::{self, Checkpoint};
use crate::reporter::{FileReporter, Scoring};
use crate::task::RunTask;

/// What the command line says about a run, over the config file's settings.
pub struct RunArgs {
    pub config: Option<PathBuf>,
    /// The task, over the config file's (its preset fills the keys the file leaves out).
    pub task: Option<TaskName>,
    pub seed: Option<u64>,
    pub generations: Option<u32>,
    pub strategy: Option<Strategy>,
    pub out: PathBuf,
    pub overwrite: bool,
    /// Continue the run whose checkpoint is in this directory (its outputs stay there).
    pub resume: Option<PathBuf>,
    /// Resume `out` if it holds a checkpoint, start a run there otherwise.
    pub continue_run: bool,
    pub threads: usize,
    /// Where the master listens (loopback by default).
    pub listen: std::net::SocketAddr,
    /// In-process workers; `None`: one per thread; 0: wait for external workers.
    pub workers: Option<usize>,
    /// Run the engine in this process without the cluster (the reference for tests).
    pub in_process: bool,
    pub lease_ttl: std::time::Duration,
    pub max_attempts: u32,
    pub max_workers: usize,
    pub token: Option<String>,
    pub tls: Option<eant_proto::tls::ServerTls>,
}

/// The configuration file (or the defaults), then the command line's overrides.
pub fn effective_config(args: &RunArgs) -> Result<RunConfig> {
    with_overrides(args, RunConfig::default())
}

/// The configuration file (or `base`), then the command line's overrides.
fn with_overrides(args: &RunArgs, base: RunConfig) -> Result<RunConfig> {
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            RunConfig::from_toml_for(&text, args.task)
                .with_context(|| format!("{}", path.display()))?
        }
        None => match args.task {
            Some(task) if task != base.task => RunConfig::preset(task),
            _ => base,
        },
    };
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if let Some(generations) = args.generations {
        config.generations = generations;
    }
    if let Some(strategy) = args.strategy {
        config.strategy = strategy;
    }
    config.validate().context("the command line's settings")?;
    Ok(config)
}

/// A run id from the seed and the start time: distinct between runs, for the logs only
/// (no random stream depends on it).
fn run_id(config: &RunConfig) -> String {
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format!("run-{started}-s{}", config.seed)
}

/// The checkpoint a resumed run continues, and its configuration: any `--config` or
/// override must agree with the checkpoint's, key for key, or the resume is refused.
fn resumed_config(args: &RunArgs, dir: &Path) -> Result<(RunConfig, Checkpoint)> {
    let path = dir.join(checkpoint::FILE_NAME);
    if !path.exists() && dir.join("config.toml").exists() {
        bail!(
            "{} holds no checkpoint: its run stopped before generation 0 finished; \
             start it again with --out {} --overwrite",
            dir.display(),
            dir.display()
        );
    }
    let saved = Checkpoint::load(&path)?;
    let asked = with_overrides(args, saved.config.clone())?;
    let differences = saved.config.differences(&asked);
    if !differences.is_empty() {
        let keys: Vec<String> = differences
            .iter()
            .map(|(key, saved, asked)| format!("{key} (checkpoint {saved}, asked {asked})"))
            .collect();
        bail!(
            "refusing to resume {}: the settings differ from the checkpoint's in {}; \
             a resumed run must use the checkpoint's settings to stay bit-identical",
            dir.display(),
            keys.join(", ")
        );
    }
    Ok((asked, saved))
}

/// What `run` does with its directory: continue a checkpoint, or start anew (replacing
/// what is there only if that is safe or asked for).
enum Start<'a> {
    Resume(&'a Path),
    New { overwrite: bool },
}

/// `--continue` resumes a checkpoint; without one it starts anew, over the directory of a
/// run that stopped before its first generation finished (no result is lost), but never
/// over generations it cannot continue.
fn start<'a>(args: &'a RunArgs) -> Result<Start<'a>> {
    if let Some(dir) = &args.resume {
        return Ok(Start::Resume(dir));
    }
    if !args.continue_run {
        return Ok(Start::New {
            overwrite: args.overwrite,
        });
    }
    if args.out.join(checkpoint::FILE_NAME).exists() {
        return Ok(Start::Resume(&args.out));
    }
    let log = args.out.join("generations.jsonl");
    match std::fs::read_to_string(&log) {
        Ok(lines) if !lines.trim().is_empty() => bail!(
            "{} holds generations but no {}: --continue cannot resume it and will not \
             replace it; choose another --out, or pass --overwrite without --continue",
            args.out.display(),
            checkpoint::FILE_NAME
        ),
        Ok(_) => {
            tracing::warn!(out = %args.out.display(),
                "no generation had finished before the last stop: starting the run anew");
            Ok(Start::New { overwrite: true })
        }
        Err(_) => Ok(Start::New { overwrite: false }),
    }
}

pub fn run(args: &RunArgs) -> Result<()> {
    let start = start(args)?;
    let (config, saved) = match start {
        Start::Resume(dir) => {
            let (config, saved) = resumed_config(args, dir)?;
            (config, Some(saved))
        }
        Start::New { .. } => (effective_config(args)?, None),
    };
    let out = match start {
        Start::Resume(dir) => dir,
        Start::New { .. } => &args.out,
    };
    let run_task = RunTask::for_config(&config)?;
    let task = run_task.task();
    let initial = run_task.initial_genome(&config)?;
    let exploration = match &saved {
        Some(saved) => {
            if saved.task_fingerprint != task.fingerprint() {
                bail!(
                    "refusing to resume {}: the checkpoint's task has fingerprint {}, this \
                     build's {}; it simulates a different task",
                    out.display(),
                    saved.task_fingerprint,
                    task.fingerprint()
                );
            }
            saved.exploration(initial, &out.join(checkpoint::FILE_NAME))?
        }
        None => Exploration::new(config.clone(), initial)?,
    };
    if !args.listen.ip().is_loopback() && args.token.is_none() {
        bail!(
            "refusing to listen on {} without a token: bind a loopback address (the default)",
            args.listen
        );
    }
    if !args.listen.ip().is_loopback() && args.tls.is_none() {
        tracing::warn!(listen = %args.listen,
            "no TLS: the token and the jobs cross the network in plaintext (see --tls-cert)");
    }
    let (run_id, mut reporter) = match &saved {
        Some(saved) => (
            saved.run_id.clone(),
            FileReporter::resume(out, saved, Scoring::for_config(&config))?,
        ),
        None => {
            let run_id = run_id(&config);
            let overwrite = matches!(start, Start::New { overwrite: true });
            let reporter = FileReporter::create(
                out,
                overwrite,
                run_id.clone(),
                task.fingerprint(),
                Scoring::for_config(&config),
            )?;
            (run_id, reporter)
        }
    };
    tracing::info!(
        run_id,
        out = %out.display(),
        resumed_at = saved.as_ref().map(|s| s.snapshot.generation),
        seed = config.seed,
        strategy = config.strategy.name(),
        generations = config.generations,
        threads = args.threads,
        task = task.name(),
        fingerprint = %task.fingerprint(),
        "run started"
    );
    let summary = if args.in_process {
        continue_in_process(task, exploration, args.threads, &mut reporter)?
    } else {
        let spec = RunTask::spec(&config);
        let task = run_task.into_shared();
        let options = crate::cluster::ClusterOptions {
            run_id: run_id.clone(),
            listen: args.listen,
            embedded_workers: args.workers.unwrap_or(args.threads),
            hub: crate::hub::HubSettings {
                max_attempts: args.max_attempts,
                max_workers: args.max_workers,
                ..crate::hub::HubSettings::for_lease(args.lease_ttl)
            },
            token: args.token.clone(),
            tls: args.tls.clone(),
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .context("starting the runtime")?;
        runtime.block_on(crate::cluster::run(
            task,
            spec,
            exploration,
            options,
            &mut reporter,
        ))?
    };
    reporter.clear_progress();
    tracing::info!(
        run_id,
        champion = summary.champion.id,
        error = summary.champion.error,
        heldout_error = reporter.last.map(|(_, heldout)| heldout),
        generations = summary.generations,
        fevals = summary.fevals,
        "run finished"
    );
    if config.task.pole().is_some() {
        let outcome = crate::outcome::Outcome::of(&config, &summary);
        let path = out.join("summary.json");
        let text = serde_json::to_string_pretty(&outcome).expect("an outcome serialises") + "\n";
        checkpoint::write_durably(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        if let Some(solution) = &summary.solution {
            let path = out.join("solution.json");
            checkpoint::write_durably(&path, solution.genome.to_json().as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        tracing::info!(
            run_id,
            solved = outcome.solved,
            evaluations = outcome.evaluations,
            evaluations_neat_style = outcome.evaluations_neat_style,
            evaluations_total = outcome.evaluations_total,
            generalization = outcome.generalization,
            "pole run outcome"
        );
        println!("{}", outcome.line());
        println!(
            "results in {}: config.toml, generations.jsonl, champion.json, checkpoint.json, \
             summary.json{}",
            out.display(),
            if summary.solution.is_some() {
                ", solution.json"
            } else {
                ""
            }
        );
        return Ok(());
    }
    // The run's own Figure 3; a failure to draw it loses no result, so it only warns.
    let figure = out.join("fitness.svg");
    let generations = crate::plot::XAxis::Generations;
    let drawn = crate::plot::read_run(out, generations).and_then(|curve| {
        crate::plot::render(
            &[curve],
            &crate::plot::reference_lines(),
            &figure,
            false,
            generations,
        )
    });
    if let Err(err) = &drawn {
        tracing::warn!(run_id, error = %format!("{err:#}"), "fitness.svg not drawn");
    }
    println!("{}", reporter.summary(drawn.is_ok()));
    Ok(())
}
