//! `eant-master run`: an EANT run on any registered task, on the cluster or in process,
//! with its outputs in `--out`: `config.toml` (the effective settings),
//! `generations.jsonl` (one line per generation), `champion.json` (the best genome,
//! loadable by `eant-master eval`), `checkpoint.json` (what `--resume` continues from),
//! `log.jsonl` (every log event of the run, as `--log-format json` writes them), and what the task adds at the run's end (servo: `fitness.svg`; pole: `summary.json`,
//! the evaluation counts, and `solution.json`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use eant_common::config::{RunConfig, Strategy};
use eant_common::driver::{DriverError, RunSummary, RunnerError};
use eant_common::explore::Exploration;
use eant_common::registry::{Prepared, Registry, Source};

use eant_worker::logs::say;

use crate::dashboard::Phase;
use crate::modes::serving::{Listen, Serving};
use crate::modes::stop::{StopRequest, StopSignal};
use crate::outputs::checkpoint::{self, Checkpoint};
use crate::outputs::reporter::FileReporter;
use crate::outputs::rundir::RunFolder;

/// The exploitation strategy, as the command line names it.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum StrategyArg {
    /// CMA-ES, the paper's exploitation.
    Cmaes,
    /// The original EANT's self-adaptive evolution strategy.
    Es,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Self {
        match s {
            StrategyArg::Cmaes => Strategy::Cmaes,
            StrategyArg::Es => Strategy::Es,
        }
    }
}

/// `eant-master run`: what the command line says about a run, over the config file's
/// settings.
#[derive(Clone, Debug, clap::Args)]
pub struct RunArgs {
    /// A TOML file of run settings (see `config.toml` in any run's output).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The fitness task, over the config file's; its preset fills the keys the file
    /// leaves out.
    #[arg(long)]
    pub task: Option<String>,
    /// The seed, over the config file's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Generations to run, counting generation 0.
    #[arg(long)]
    pub generations: Option<u32>,
    /// The exploitation strategy, over the config file's.
    #[arg(long, value_enum)]
    pub strategy: Option<StrategyArg>,
    /// Where config.toml, generations.jsonl and champion.json go.
    #[arg(long, default_value = "eant-run")]
    pub out: PathBuf,
    /// Replace the results of an earlier run in --out.
    #[arg(long)]
    pub overwrite: bool,
    /// Continue the run in this directory from its checkpoint.json, bit-identically;
    /// its outputs stay there. Settings given with it must match the checkpoint's.
    #[arg(long, conflicts_with_all = ["overwrite", "out"])]
    pub resume: Option<PathBuf>,
    /// Resume the run in --out if it holds a checkpoint, or start it there if not: one
    /// command a service manager can restart at any point (settings must match, as
    /// for --resume).
    #[arg(long = "continue", conflicts_with_all = ["overwrite", "resume"])]
    pub continue_run: bool,
    /// Threads for the optimisations (default: every core).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// In-process workers on loopback (default: one per thread); 0 waits for
    /// external workers.
    #[arg(long)]
    pub workers: Option<usize>,
    /// The address the master listens on: IP:PORT or HOST:PORT (e.g. localhost:50051).
    #[arg(long, default_value = "127.0.0.1:50051", value_parser = listen_address)]
    pub listen: std::net::SocketAddr,
    /// Run the engine on this process's threads, without the cluster (no gRPC, no
    /// workers); the champion is the same.
    #[arg(long)]
    pub in_process: bool,
    /// Seconds between `progress` log events (jobs or runs ended of the generation,
    /// evaluations per second, ETA), written when standard error is not a terminal or
    /// logs are JSON; on a terminal a progress bar shows the same. 0: at every change.
    #[arg(long, default_value_t = 10.0, value_parser = non_negative_seconds)]
    pub progress_every: f64,
    /// How long a worker's lease on a job lasts without renewal, in milliseconds;
    /// workers heartbeat six times per lease.
    #[arg(long, default_value_t = 30_000)]
    pub lease_ttl_ms: u64,
    /// Runs of a job (lease expiries and rejected results count) before it is given
    /// up and its individual gets the worst fitness.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_attempts: u32,
    /// Workers registered at once; further ones are refused.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_workers: u64,
    /// A shared token every worker must present; required to listen beyond loopback.
    #[arg(long, env = "EANT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// A file holding the shared token.
    #[arg(long)]
    pub token_file: Option<PathBuf>,
    /// The master's TLS certificate chain (PEM); workers then connect with https://.
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// The private key (PEM) of --tls-cert.
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// A plaintext gRPC health port beside a TLS --listen, for probes that cannot speak
    /// TLS (Kubernetes' grpc probe); it serves health alone.
    #[arg(long, value_parser = listen_address)]
    pub health_listen: Option<std::net::SocketAddr>,
    /// Serve the dashboard on this address: a live page of the run, /metrics
    /// (Prometheus) and /healthz; e.g. 127.0.0.1:8080. Beyond loopback only with a
    /// token, which the page then takes as ?token=TOKEN.
    #[arg(long, value_parser = listen_address)]
    pub http: Option<std::net::SocketAddr>,
    /// After the run finishes, keep serving status, health and the dashboard until
    /// SIGTERM or Ctrl-C (then exit 0), so that a service manager does not start a
    /// finished run again.
    #[arg(long)]
    pub linger: bool,
}

fn non_negative_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(seconds) if seconds.is_finite() && seconds >= 0.0 => Ok(seconds),
        _ => Err(format!("{text:?} is not a number of seconds (0 or more)")),
    }
}

/// `--listen`: an IP address and port, or a host name (resolved now) and port; the error
/// says which part is wrong.
pub fn listen_address(text: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(address) = text.parse() {
        return Ok(address);
    }
    let Some((host, port)) = text.rsplit_once(':') else {
        return Err(format!(
            "{text:?} has no port: write HOST:PORT, e.g. 127.0.0.1:50051"
        ));
    };
    let port: u16 = port
        .parse()
        .map_err(|_| format!("port {port:?} is not a number from 0 to 65535"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    (host, port)
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve host {host:?}: {e}"))?
        .next()
        .ok_or_else(|| format!("host {host:?} has no address"))
}

/// `--threads`, or every core this process may use.
pub fn threads_or_every_core(threads: Option<u64>) -> usize {
    threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    )
}

/// The command line's overrides of single keys.
fn overrides(args: &RunArgs) -> impl FnOnce(&mut RunConfig) + '_ {
    |config| {
        if let Some(seed) = args.seed {
            config.seed = seed;
        }
        if let Some(generations) = args.generations {
            config.generations = generations;
        }
        if let Some(strategy) = args.strategy {
            config.strategy = strategy.into();
        }
    }
}

/// The run's settings and what its task makes of them: the config file (or the
/// checkpoint's settings, or the task's preset), then the command line's overrides.
fn prepare(registry: &Registry, args: &RunArgs, saved: Option<&Checkpoint>) -> Result<Prepared> {
    let text;
    let source = match (&args.config, saved) {
        (Some(path), _) => {
            text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            Source::Toml(&text)
        }
        (None, Some(saved)) => Source::Config(Box::new(saved.config.clone())),
        (None, None) => Source::Toml(""),
    };
    let prepared = registry.prepare(source, args.task.as_deref(), overrides(args));
    match &args.config {
        Some(path) => prepared.with_context(|| format!("{}", path.display())),
        None => prepared.context("the command line's settings"),
    }
}

/// A run id from the seed and the start time: distinct between runs, for the logs only
/// (no random stream depends on it).
fn run_id(config: &RunConfig) -> String {
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    format!("run-{started}-s{}", config.seed)
}

/// The checkpoint a resumed run continues.
fn load_checkpoint(dir: &Path) -> Result<Checkpoint> {
    let folder = RunFolder::inspect(dir)?;
    match folder {
        RunFolder::Resumable { .. } => {}
        RunFolder::Unfinished => bail!(
            "{}: nothing to resume; start it anew with --out {}",
            folder.describe(dir),
            dir.display()
        ),
        _ => bail!("{}: nothing to resume", folder.describe(dir)),
    }
    Ok(Checkpoint::load(&dir.join(checkpoint::FILE_NAME))?)
}

/// Any `--config` or override of a resumed run must agree with the checkpoint's
/// settings, key for key, and its task must be the checkpoint's, or the resume is
/// refused.
fn check_resume(saved: &Checkpoint, prepared: &Prepared, dir: &Path) -> Result<()> {
    // More generations than the checkpoint's run asked for continue it bit-identically
    // (the count only says when to stop); fewer than it has finished cannot.
    let finished = saved.snapshot.generation;
    let asked = prepared.config.generations;
    if asked != saved.config.generations && asked <= finished {
        bail!(
            "refusing to resume {}: it has finished {finished} generations already; ask for \
             more with --generations N (N > {finished})",
            dir.display()
        );
    }
    let differences: Vec<_> = saved
        .config
        .differences(&prepared.config)
        .into_iter()
        .filter(|(key, _, _)| key != "generations")
        .collect();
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
    let fingerprint = prepared.task.fingerprint();
    if saved.task_fingerprint != fingerprint {
        bail!(
            "refusing to resume {}: the checkpoint's task has fingerprint {}, this \
             build's {fingerprint}; it simulates a different task",
            dir.display(),
            saved.task_fingerprint,
        );
    }
    Ok(())
}

/// What `run` does with its directory: continue a checkpoint, or start anew (replacing
/// what is there only if that is safe or asked for).
enum Start<'a> {
    Resume(&'a Path),
    New { overwrite: bool },
}

/// `--continue` resumes a checkpoint; without one it starts anew, over the folder of a
/// run that stopped before its first generation finished (no result is lost), but never
/// over generations it cannot continue. A plain run starts anew where nothing would be
/// lost, and elsewhere only with `--overwrite`.
fn start<'a>(args: &'a RunArgs) -> Result<Start<'a>> {
    if let Some(dir) = &args.resume {
        return Ok(Start::Resume(dir));
    }
    let folder = RunFolder::inspect(&args.out)?;
    if args.continue_run {
        return match folder {
            RunFolder::Resumable { .. } => Ok(Start::Resume(&args.out)),
            RunFolder::Unfinished => {
                tracing::warn!(out = %args.out.display(),
                    "no generation had finished before the last stop: starting the run anew");
                Ok(Start::New { overwrite: true })
            }
            RunFolder::Free => Ok(Start::New { overwrite: false }),
            _ => bail!(
                "{}: --continue cannot resume it and will not replace it; choose another \
                 --out, or pass --overwrite without --continue",
                folder.describe(&args.out)
            ),
        };
    }
    if folder.may_start_anew() || args.overwrite {
        return Ok(Start::New { overwrite: true });
    }
    let resume = match folder {
        RunFolder::Resumable { .. } => {
            format!(", continue it with --resume {}", args.out.display())
        }
        _ => String::new(),
    };
    bail!(
        "{}: choose another --out{resume}, or pass --overwrite to replace what it holds",
        folder.describe(&args.out)
    )
}

/// How a run that did not fail ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunEnd {
    /// It ran to its configured stop.
    Finished,
    /// A stop was asked for; it ended after its last finished generation.
    Stopped(StopSignal),
}

/// Runs EANT as the command line says, on a task of `registry`, and writes the run's
/// outputs.
pub fn run(registry: &Registry, args: &RunArgs) -> Result<RunEnd> {
    // The run folder's log.jsonl gets every event, those before the folder exists too.
    let run_log = eant_worker::logs::keep_events();
    let stop = StopRequest::listen().context("listening for Ctrl-C and SIGTERM")?;
    let start = start(args)?;
    let (saved, out) = match start {
        Start::Resume(dir) => (Some(load_checkpoint(dir)?), dir),
        Start::New { .. } => (None, args.out.as_path()),
    };
    let listen = Listen::of(args)?;
    let Prepared {
        config,
        task,
        report,
        initial,
        wire,
    } = {
        let prepared = prepare(registry, args, saved.as_ref())?;
        if let Some(saved) = &saved {
            check_resume(saved, &prepared, out)?;
        }
        prepared
    };
    let exploration = match &saved {
        None => Exploration::new(config.clone(), initial)?,
        Some(saved) => Exploration::resume(config.clone(), initial, saved.snapshot.clone())
            .with_context(|| format!("{}", out.join(checkpoint::FILE_NAME).display()))?,
    };
    let run_id = match &saved {
        Some(saved) => saved.run_id.clone(),
        None => run_id(&config),
    };
    let threads = threads_or_every_core(args.threads);
    let dashboard_token = listen.token.clone();
    // The master listens before the run folder is touched: a run that cannot start (its
    // port in use, say) leaves nothing behind to refuse or resume.
    let mut serving = Serving::runtime(!args.in_process || args.http.is_some())?;
    if !args.in_process {
        let options = crate::modes::cluster::ClusterOptions {
            run_id: run_id.clone(),
            listen: args.listen,
            embedded_workers: args.workers.unwrap_or(threads),
            hub: crate::coordinator::hub::HubSettings {
                max_attempts: args.max_attempts,
                max_workers: args.max_workers as usize,
                ..crate::coordinator::hub::HubSettings::for_lease(std::time::Duration::from_millis(
                    args.lease_ttl_ms.max(100),
                ))
            },
            token: listen.token,
            tls: listen.tls,
            registry: registry.clone(),
            stop: stop.clone(),
            health_listen: args.health_listen,
        };
        let spec = eant_proto::convert::task_spec(&wire);
        let cluster = serving.start_cluster(Arc::clone(&task), spec, options)?;
        if let Some(last) = saved.as_ref().and_then(|s| s.history.last()) {
            cluster.resumed_from(last);
        }
    }
    let mut reporter = match &saved {
        Some(saved) => FileReporter::resume(out, saved, report)?,
        None => {
            let overwrite = matches!(start, Start::New { overwrite: true });
            FileReporter::create(out, overwrite, run_id.clone(), task.fingerprint(), report)?
        }
    };
    reporter.report_progress_every(std::time::Duration::from_secs_f64(args.progress_every));
    let log_path = out.join(eant_worker::logs::RUN_LOG_FILE);
    // A resumed run's log goes on where it stopped; so does that of a `--continue` that
    // starts anew, whose earlier attempt may tell why it stopped.
    run_log
        .write_to(&log_path, saved.is_some() || args.continue_run)
        .with_context(|| format!("cannot open {}", log_path.display()))?;
    if let Some(address) = args.http {
        let description = serde_json::json!({
            "run_id": run_id,
            "task": config.task,
            "seed": config.seed,
            "strategy": config.strategy.name(),
            "generations": config.generations,
            "mode": if args.in_process { "in process" } else { "cluster" },
            "master": serving.cluster.as_ref().map(|c| c.address().to_string()),
            "out": std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf()).display().to_string(),
            "files": ["config.toml", "generations.jsonl", "champion.json",
                crate::outputs::reporter::CHAMPION_META_FILE, checkpoint::FILE_NAME,
                eant_worker::logs::RUN_LOG_FILE],
            "settings": config.to_toml(),
        });
        let champion = saved
            .as_ref()
            .and_then(|s| s.snapshot.population.first())
            .map(|c| (&c.genome, c.id));
        let url = serving.start_dashboard(
            address,
            dashboard_token,
            description,
            &mut reporter,
            champion,
        )?;
        tracing::info!(run_id, url, "dashboard serving");
        say(format!("dashboard: {url}"));
    }
    tracing::info!(
        run_id,
        out = %out.display(),
        resumed_at = saved.as_ref().map(|s| s.snapshot.generation),
        seed = config.seed,
        strategy = config.strategy.name(),
        generations = config.generations,
        threads,
        task = config.task,
        fingerprint = %task.fingerprint(),
        "run started"
    );
    let driven = serving.drive(task.as_ref(), exploration, threads, &stop, &mut reporter);
    let interrupted = matches!(
        driven,
        Err(DriverError::Runner(RunnerError::Interrupted { .. }))
    );
    serving.end_run(interrupted);
    let ended = match driven {
        Ok(summary) => finish(registry, &config, out, &run_id, &summary, &reporter).map(|()| {
            serving.set_phase(Phase::Finished);
            if args.linger && stop.signal().is_none() {
                serving.linger(&run_id, &stop);
            }
            RunEnd::Finished
        }),
        Err(DriverError::Runner(RunnerError::Interrupted { generation })) => {
            let signal = stop.signal().unwrap_or(StopSignal::Interrupt);
            serving.set_phase(Phase::Stopped);
            stopped(registry, out, &run_id, generation, signal, &reporter);
            Ok(RunEnd::Stopped(signal))
        }
        Err(err) => Err(err.into()),
    };
    serving.close()?;
    ended
}

/// A stopped run's end: its figure so far, and how to continue it.
fn stopped(
    registry: &Registry,
    out: &Path,
    run_id: &str,
    running: u32,
    signal: StopSignal,
    reporter: &FileReporter,
) {
    reporter.clear_progress();
    let program = eant_worker::cli::program_name("eant-master");
    let next = match RunFolder::inspect(out) {
        Ok(RunFolder::Resumable { generations }) => {
            let _ = draw_figure(registry, out, run_id, reporter);
            format!(
                "{generations} generation{} finished and checkpointed; continue the run \
                 with: {program} run --resume {}",
                if generations == 1 { " is" } else { "s are" },
                out.display()
            )
        }
        _ => "no generation had finished: nothing to resume; start it again with the same \
              command"
            .to_string(),
    };
    tracing::warn!(
        run_id,
        signal = signal.name(),
        generation = running,
        next,
        "run stopped"
    );
    say(format!(
        "stopped by {} in generation {running}: {next}",
        signal.name()
    ));
}

/// The run's own Figure 3, where its task draws one: the file's name once drawn. A
/// failure to draw it loses no result, so it only warns.
fn draw_figure(
    registry: &Registry,
    out: &Path,
    run_id: &str,
    reporter: &FileReporter,
) -> Option<String> {
    reporter.task_report().figure_lines()?;
    let figure = out.join("fitness.svg");
    let options = crate::tools::plot::PlotOptions::default();
    match crate::tools::plot::draw(registry, &[out.to_path_buf()], &figure, &options) {
        Ok(_) => Some("fitness.svg".into()),
        Err(err) => {
            tracing::warn!(run_id, error = %format!("{err:#}"), "fitness.svg not drawn");
            None
        }
    }
}

/// The run's end: the task's files and words, and its Figure 3 where the task draws one.
fn finish(
    registry: &Registry,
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
        .chain([crate::outputs::reporter::CHAMPION_META_FILE])
        .chain([checkpoint::FILE_NAME, eant_worker::logs::RUN_LOG_FILE])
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
    files.extend(draw_figure(registry, out, run_id, reporter));
    for line in &end.lines {
        say(line);
    }
    say(format!(
        "results in {}: {}",
        out.display(),
        files.join(", ")
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_takes_host_names_and_says_what_is_wrong() {
        assert_eq!(
            listen_address("127.0.0.1:50051").unwrap(),
            "127.0.0.1:50051".parse().unwrap()
        );
        assert_eq!(
            listen_address("[::1]:7").unwrap(),
            "[::1]:7".parse().unwrap()
        );
        assert!(
            listen_address("localhost:50052")
                .unwrap()
                .ip()
                .is_loopback()
        );
        let range = listen_address("127.0.0.1:99999").unwrap_err();
        assert!(
            range.contains("99999") && range.contains("0 to 65535"),
            "{range}"
        );
        let bare = listen_address("localhost").unwrap_err();
        assert!(bare.contains("no port"), "{bare}");
    }
}
