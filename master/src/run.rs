//! `eant-master run`: an EANT run on any registered task, on the cluster or in process,
//! with its outputs in `--out`: `config.toml` (the effective settings),
//! `generations.jsonl` (one line per generation), `champion.json` (the best genome,
//! loadable by `eant-master eval`), `checkpoint.json` (what `--resume` continues from),
//! and what the task adds at the run's end (servo: `fitness.svg`; pole: `summary.json`,
//! the evaluation counts, and `solution.json`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use eant_common::config::{RunConfig, Strategy};
use eant_common::driver::{RunSummary, continue_in_process, drive};
use eant_common::explore::Exploration;
use eant_common::registry::Registry;
use eant_common::task::{Task, initial_genome};

use crate::checkpoint::{self, Checkpoint};
use crate::reporter::FileReporter;

/// What the command line says about a run, over the config file's settings.
pub struct RunArgs {
    /// The tasks this build knows.
    pub registry: Registry,
    pub config: Option<PathBuf>,
    /// The task, over the config file's (its preset fills the keys the file leaves out).
    pub task: Option<String>,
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

/// The configuration file (or the task's preset), then the command line's overrides.
pub fn effective_config(args: &RunArgs) -> Result<RunConfig> {
    with_overrides(args, None)
}

/// The configuration file (or `base`, or the task's preset), then the command line's
/// overrides, checked by the task's registration.
fn with_overrides(args: &RunArgs, base: Option<RunConfig>) -> Result<RunConfig> {
    let registry = &args.registry;
    let task = args.task.as_deref();
    let mut config = match (&args.config, base) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            registry
                .config_from_toml(&text, task)
                .with_context(|| format!("{}", path.display()))?
        }
        (None, Some(base)) if task.is_none_or(|t| t == base.task) => base,
        (None, _) => registry.config_from_toml("", task)?,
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
    registry
        .check(&config)
        .context("the command line's settings")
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
    let asked = with_overrides(args, Some(saved.config.clone()))?;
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

/// Runs EANT as the command line says, and writes the run's outputs.
pub fn run(args: &RunArgs) -> Result<()> {
    let start = start(args)?;
    let (config, saved, out) = match start {
        Start::Resume(dir) => {
            let (config, saved) = resumed_config(args, dir)?;
            (config, Some(saved), dir)
        }
        Start::New { .. } => (effective_config(args)?, None, args.out.as_path()),
    };
    check_listen(args)?;
    let task = args.registry.build(&config)?;
    let exploration = exploration(&config, task.as_ref(), saved.as_ref(), out)?;
    let report = args.registry.report(&config)?;
    let (run_id, mut reporter) = match &saved {
        Some(saved) => (
            saved.run_id.clone(),
            FileReporter::resume(out, saved, report)?,
        ),
        None => {
            let run_id = run_id(&config);
            let overwrite = matches!(start, Start::New { overwrite: true });
            let reporter =
                FileReporter::create(out, overwrite, run_id.clone(), task.fingerprint(), report)?;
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
        task = config.task,
        fingerprint = %task.fingerprint(),
        "run started"
    );
    let summary = if args.in_process {
        continue_in_process(task.as_ref(), exploration, args.threads, &mut reporter)?
    } else {
        on_cluster(args, &config, &run_id, task, exploration, &mut reporter)?
    };
    finish(args, &config, out, &run_id, &summary, &reporter)
}

/// Beyond loopback a master needs a token, and should have TLS.
fn check_listen(args: &RunArgs) -> Result<()> {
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
    Ok(())
}

/// A new run's exploration, or the checkpoint's (refused if its task is another).
fn exploration(
    config: &RunConfig,
    task: &dyn Task,
    saved: Option<&Checkpoint>,
    out: &Path,
) -> Result<Exploration> {
    let initial = initial_genome(task, config)?;
    let Some(saved) = saved else {
        return Ok(Exploration::new(config.clone(), initial)?);
    };
    if saved.task_fingerprint != task.fingerprint() {
        bail!(
            "refusing to resume {}: the checkpoint's task has fingerprint {}, this \
             build's {}; it simulates a different task",
            out.display(),
            saved.task_fingerprint,
            task.fingerprint()
        );
    }
    Ok(saved.exploration(initial, &out.join(checkpoint::FILE_NAME))?)
}

/// The generation loop on the cluster: the servers on a runtime, the loop on this thread.
fn on_cluster(
    args: &RunArgs,
    config: &RunConfig,
    run_id: &str,
    task: Arc<dyn Task>,
    exploration: Exploration,
    reporter: &mut FileReporter,
) -> Result<RunSummary> {
    let spec = eant_proto::convert::task_to_wire(&args.registry, config)?;
    let options = crate::cluster::ClusterOptions {
        run_id: run_id.to_string(),
        listen: args.listen,
        embedded_workers: args.workers.unwrap_or(args.threads),
        hub: crate::hub::HubSettings {
            max_attempts: args.max_attempts,
            max_workers: args.max_workers,
            ..crate::hub::HubSettings::for_lease(args.lease_ttl)
        },
        token: args.token.clone(),
        tls: args.tls.clone(),
        registry: args.registry.clone(),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let mut cluster = runtime.block_on(crate::cluster::Cluster::start(
        Arc::clone(&task),
        spec,
        options,
    ))?;
    let summary = drive(
        task.as_ref(),
        exploration,
        &mut cluster.runner(runtime.handle().clone()),
        reporter,
    );
    let interrupted = matches!(
        summary,
        Err(eant_common::driver::DriverError::Runner(
            eant_common::driver::RunnerError::Interrupted { .. }
        ))
    );
    runtime.block_on(cluster.shutdown(interrupted))?;
    Ok(summary?)
}

/// The run's end: the task's files and words, and its Figure 3 where the task draws one.
fn finish(
    args: &RunArgs,
    config: &RunConfig,
    out: &Path,
    run_id: &str,
    summary: &RunSummary,
    reporter: &FileReporter,
) -> Result<()> {
    reporter.clear_progress();
    tracing::info!(
        run_id,
        champion = summary.champion.id,
        error = summary.champion.error,
        generations = summary.generations,
        fevals = summary.fevals,
        "run finished"
    );
    let end = reporter.task_report().run_end(config, summary)?;
    let mut files: Vec<String> = ["config.toml", "generations.jsonl", "champion.json"]
        .into_iter()
        .chain([checkpoint::FILE_NAME])
        .map(String::from)
        .collect();
    for (name, contents) in &end.files {
        let path = out.join(name);
        checkpoint::write_durably(&path, contents.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        files.push(name.clone());
    }
    if let Some(record) = &end.record {
        tracing::info!(run_id, outcome = %record, "run outcome");
    }
    // The run's own Figure 3; a failure to draw it loses no result, so it only warns.
    if let Some(reference_lines) = &end.figure {
        let figure = out.join("fitness.svg");
        let generations = crate::plot::XAxis::Generations;
        let drawn = crate::plot::read_run(&args.registry, out, generations).and_then(|curve| {
            crate::plot::render(&[curve], reference_lines, &figure, false, generations)
        });
        match drawn {
            Ok(()) => files.push("fitness.svg".into()),
            Err(err) => {
                tracing::warn!(run_id, error = %format!("{err:#}"), "fitness.svg not drawn")
            }
        }
    }
    for line in &end.lines {
        println!("{line}");
    }
    println!("results in {}: {}", out.display(), files.join(", "));
    Ok(())
}
