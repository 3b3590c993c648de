//! `eant-master run`: an EANT run on the servo task, on the cluster or in process, with
//! its outputs in `--out`: `config.toml` (the effective settings), `generations.jsonl`
//! (one line per generation), `champion.json` (the best genome, loadable by `eant-master
//! eval`) and `checkpoint.json` (what `--resume` continues from).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use eant_common::config::{RunConfig, Strategy};
use eant_common::driver::{ReportError, Reporter, continue_in_process};
use eant_common::explore::{Exploration, GenerationReport, Snapshot};
use eant_common::genome::Genome;
use eant_common::select::Individual;
use eant_common::servo::ServoTask;
use eant_common::task::Task;

use crate::checkpoint::{self, Checkpoint};

/// What the command line says about a run, over the config file's settings.
pub struct RunArgs {
    pub config: Option<PathBuf>,
    pub seed: Option<u64>,
    pub generations: Option<u32>,
    pub strategy: Option<Strategy>,
    pub out: PathBuf,
    pub overwrite: bool,
    /// Continue the run whose checkpoint is in this directory (its outputs stay there).
    pub resume: Option<PathBuf>,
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
            RunConfig::from_toml(&text).with_context(|| format!("{}", path.display()))?
        }
        None => base,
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

pub fn run(args: &RunArgs) -> Result<()> {
    let (config, saved) = match &args.resume {
        Some(dir) => {
            let (config, saved) = resumed_config(args, dir)?;
            (config, Some(saved))
        }
        None => (effective_config(args)?, None),
    };
    let out = args.resume.as_ref().unwrap_or(&args.out);
    let task = ServoTask::with_margin(config.fitness_set, config.fitness_margin)?;
    let initial = Genome::minimal(task.inputs(), task.outputs())?;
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
            FileReporter::resume(out, saved, &task)?,
        ),
        None => {
            let run_id = run_id(&config);
            let reporter = FileReporter::create(out, args.overwrite, run_id.clone(), &task)?;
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
        continue_in_process(&task, exploration, args.threads, &mut reporter)?
    } else {
        let task: std::sync::Arc<dyn Task> = std::sync::Arc::new(task);
        let spec = eant_proto::v1::TaskSpec {
            name: "servo".into(),
            pose_set: config.fitness_set.name().into(),
            margin: config.fitness_margin,
        };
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
    // The run's own Figure 3; a failure to draw it loses no result, so it only warns.
    let figure = out.join("fitness.svg");
    let drawn = crate::plot::read_run(out).and_then(|curve| {
        crate::plot::render(&[curve], &crate::plot::reference_lines(), &figure, false)
    });
    if let Err(err) = &drawn {
        tracing::warn!(run_id, error = %format!("{err:#}"), "fitness.svg not drawn");
    }
    println!("{}", reporter.summary(drawn.is_ok()));
    Ok(())
}

/// Writes a run's outputs to a directory, and its progress to the terminal and the log.
pub struct FileReporter {
    dir: PathBuf,
    generations: std::fs::File,
    progress: bool,
    run_id: String,
    task_fingerprint: String,
    /// The fitness poses scored as the paper does (no margin): each champion's e.
    fitted: ServoTask,
    /// The pose set the run is not fitted to: each champion's generalisation.
    heldout: ServoTask,
    /// The last champion's e on the fitness and the held-out poses.
    last: Option<(f64, f64)>,
    /// The effective configuration, once the run has started.
    config: Option<RunConfig>,
    /// Every line of `generations.jsonl`, for the checkpoint.
    history: Vec<serde_json::Value>,
    /// Seconds the run had spent before this process took it over (0 unless resumed).
    wall_offset: f64,
    wall_seconds: f64,
}

impl FileReporter {
    /// Refuses a directory that holds another run's results unless `overwrite`.
    pub fn create(dir: &Path, overwrite: bool, run_id: String, task: &ServoTask) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
        let log = dir.join("generations.jsonl");
        if log.exists() && !overwrite {
            bail!(
                "{} already holds a run's results; choose another --out, pass --overwrite, \
                 or continue it with --resume {}",
                dir.display(),
                dir.display()
            );
        }
        // An overwritten run's checkpoint must not be resumed as this run's.
        let old_checkpoint = dir.join(checkpoint::FILE_NAME);
        if old_checkpoint.exists() {
            std::fs::remove_file(&old_checkpoint)
                .with_context(|| format!("cannot remove {}", old_checkpoint.display()))?;
        }
        let generations = std::fs::File::create(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        Ok(FileReporter::new(dir, generations, run_id, task))
    }

    /// Takes over a checkpointed run's directory: `generations.jsonl` and `champion.json`
    /// are put back as they were at the checkpoint (a crash may have left a generation's
    /// line past it), then the run appends to them.
    pub fn resume(dir: &Path, saved: &Checkpoint, task: &ServoTask) -> Result<Self> {
        let log = dir.join("generations.jsonl");
        let lines: String = saved
            .history
            .iter()
            .map(|line| format!("{line}\n"))
            .collect();
        checkpoint::write_durably(&log, lines.as_bytes())
            .with_context(|| format!("cannot rewrite {}", log.display()))?;
        if let Some(champion) = saved.snapshot.population.first() {
            let path = dir.join("champion.json");
            write_atomically(&path, &champion.genome.to_json())
                .with_context(|| format!("cannot rewrite {}", path.display()))?;
        }
        let generations = std::fs::OpenOptions::new()
            .append(true)
            .open(&log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        let mut reporter = FileReporter::new(dir, generations, saved.run_id.clone(), task);
        reporter.history = saved.history.clone();
        reporter.wall_offset = saved.wall_seconds;
        reporter.wall_seconds = saved.wall_seconds;
        reporter.last = saved.history.last().and_then(|line| {
            Some((
                line.get("champion_error")?.as_f64()?,
                line.get("champion_heldout_error")?.as_f64()?,
            ))
        });
        Ok(reporter)
    }

    fn new(dir: &Path, generations: std::fs::File, run_id: String, task: &ServoTask) -> Self {
        let fitness_set = task.set();
        FileReporter {
            dir: dir.to_path_buf(),
            generations,
            progress: std::io::stderr().is_terminal(),
            run_id,
            task_fingerprint: task.fingerprint(),
            fitted: ServoTask::new(fitness_set),
            heldout: ServoTask::new(fitness_set.held_out()),
            last: None,
            config: None,
            history: Vec::new(),
            wall_offset: 0.0,
            wall_seconds: 0.0,
        }
    }

    /// Where a run's outputs are, and how its champion generalises, for the person who
    /// started it.
    fn summary(&self, figure: bool) -> String {
        let mut text = format!(
            "results in {}: config.toml, generations.jsonl, champion.json, checkpoint.json{}",
            self.dir.display(),
            if figure { ", fitness.svg" } else { "" }
        );
        if let Some((error, heldout)) = self.last {
            let test_poses = self.fitted.starts().len() as f64;
            let heldout_poses = self.heldout.starts().len() as f64;
            text = format!(
                "champion: e = {error:.2} on the {test_poses} fitness poses ({:.3} a pose), \
                 {heldout:.2} on the {heldout_poses} held-out poses ({:.3} a pose)\n{text}",
                error / test_poses,
                heldout / heldout_poses,
            );
        }
        text
    }

    fn clear_progress(&self) {
        if self.progress {
            eprint!("\r\x1b[2K");
        }
    }
}

/// Writes `contents` to `path` through a temporary file and a rename, so that a reader
/// (or a crash) never sees half a file.
fn write_atomically(path: &Path, contents: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}

fn report_error(what: &Path, err: impl std::fmt::Display) -> ReportError {
    ReportError(format!("{}: {err}", what.display()))
}

impl Reporter for FileReporter {
    fn start(&mut self, config: &RunConfig) -> Result<(), ReportError> {
        self.config = Some(config.clone());
        let path = self.dir.join("config.toml");
        write_atomically(&path, &config.to_toml()).map_err(|e| report_error(&path, e))
    }

    fn job_done(&mut self, generation: u32, done: usize, total: usize) {
        if self.progress {
            const WIDTH: usize = 30;
            let filled = WIDTH * done / total.max(1);
            eprint!(
                "\r\x1b[2Kgeneration {generation} [{}{}] {done}/{total} jobs",
                "#".repeat(filled),
                " ".repeat(WIDTH - filled)
            );
        }
    }

    fn generation(
        &mut self,
        report: &GenerationReport,
        wall_seconds: f64,
        champion: &Individual,
    ) -> Result<(), ReportError> {
        self.clear_progress();
        let wall_seconds = self.wall_offset + wall_seconds;
        self.wall_seconds = wall_seconds;
        let score = |task: &ServoTask, poses: &str| {
            task.evaluate_genome(&champion.genome)
                .map(|eval| eval.error)
                .map_err(|e| ReportError(format!("the champion on the {poses} poses: {e}")))
        };
        // With a margin, best_error is the stricter objective; champion_error is e.
        let error = score(&self.fitted, "fitness")?;
        let heldout = score(&self.heldout, "held-out")?;
        self.last = Some((error, heldout));
        let mut line = serde_json::to_value(report).map_err(|e| ReportError(e.to_string()))?;
        line["champion_error"] = serde_json::json!(error);
        line["champion_heldout_error"] = serde_json::json!(heldout);
        line["wall_seconds"] = serde_json::json!((wall_seconds * 1000.0).round() / 1000.0);
        let path = self.dir.join("generations.jsonl");
        writeln!(self.generations, "{line}")
            .and_then(|()| self.generations.flush())
            .map_err(|e| report_error(&path, e))?;
        self.history.push(line);
        let champion_path = self.dir.join("champion.json");
        write_atomically(&champion_path, &champion.genome.to_json())
            .map_err(|e| report_error(&champion_path, e))?;
        tracing::info!(
            run_id = self.run_id,
            generation = report.generation,
            best_error = report.best_error,
            median_error = report.median_error,
            best_id = report.best_id,
            best_neurons = report.best_neurons,
            best_weights = report.best_weights,
            population = report.population,
            jobs = report.jobs,
            generation_fevals = report.generation_fevals,
            fevals = report.fevals,
            champion_error = error,
            champion_heldout_error = heldout,
            wall_seconds,
            "generation finished"
        );
        Ok(())
    }

    fn checkpoint(&mut self, snapshot: &Snapshot) -> Result<(), ReportError> {
        let config = self
            .config
            .clone()
            .ok_or_else(|| ReportError("a checkpoint before the run started".into()))?;
        let saved = Checkpoint {
            run_id: self.run_id.clone(),
            task_fingerprint: self.task_fingerprint.clone(),
            config,
            snapshot: snapshot.clone(),
            wall_seconds: self.wall_seconds,
            history: self.history.clone(),
        };
        saved
            .save(&self.dir.join(checkpoint::FILE_NAME))
            .map_err(|e| ReportError(e.to_string()))?;
        tracing::debug!(
            run_id = self.run_id,
            generation = snapshot.generation,
            "checkpoint written"
        );
        Ok(())
    }
}
