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
use eant_common::driver::{DriverError, RunSummary, RunnerError, continue_in_process, drive};
use eant_common::explore::Exploration;
use eant_common::registry::{Prepared, Registry, Source};
use eant_common::task::Task;

use crate::outputs::checkpoint::{self, Checkpoint};
use crate::outputs::reporter::FileReporter;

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
    /// Run the engine in this process, without the cluster.
    #[arg(long)]
    pub in_process: bool,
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
    let path = dir.join(checkpoint::FILE_NAME);
    if !path.exists() && dir.join("config.toml").exists() {
        bail!(
            "{} holds no checkpoint: its run stopped before generation 0 finished; \
             start it again with --out {} --overwrite",
            dir.display(),
            dir.display()
        );
    }
    Ok(Checkpoint::load(&path)?)
}

/// Any `--config` or override of a resumed run must agree with the checkpoint's
/// settings, key for key, and its task must be the checkpoint's, or the resume is
/// refused.
fn check_resume(saved: &Checkpoint, prepared: &Prepared, dir: &Path) -> Result<()> {
    let differences = saved.config.differences(&prepared.config);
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

/// Runs EANT as the command line says, on a task of `registry`, and writes the run's
/// outputs.
pub fn run(registry: &Registry, args: &RunArgs) -> Result<()> {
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
    // The master listens before the run folder is touched: a run that cannot start (its
    // port in use, say) leaves nothing behind to refuse or resume.
    let cluster = if args.in_process {
        None
    } else {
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
        };
        let spec = eant_proto::convert::task_spec(&wire);
        Some(Listening::start(Arc::clone(&task), spec, options)?)
    };
    let mut reporter = match &saved {
        Some(saved) => FileReporter::resume(out, saved, report)?,
        None => {
            let overwrite = matches!(start, Start::New { overwrite: true });
            FileReporter::create(out, overwrite, run_id.clone(), task.fingerprint(), report)?
        }
    };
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
    let summary = match cluster {
        None => continue_in_process(task.as_ref(), exploration, threads, &mut reporter)?,
        Some(cluster) => cluster.drive(task.as_ref(), exploration, &mut reporter)?,
    };
    finish(registry, &config, out, &run_id, &summary, &reporter)
}

/// How the master listens: its token and TLS, from the command line.
struct Listen {
    token: Option<String>,
    tls: Option<eant_proto::tls::ServerTls>,
}

impl Listen {
    /// Beyond loopback a master needs a token, and should have TLS.
    fn of(args: &RunArgs) -> Result<Self> {
        let token = eant_proto::auth::resolve_token(args.token.clone(), args.token_file.as_deref())
            .map_err(anyhow::Error::msg)?;
        let tls = match (&args.tls_cert, &args.tls_key) {
            (Some(cert), Some(key)) => Some(eant_proto::tls::ServerTls::from_files(cert, key)?),
            _ => None,
        };
        if !args.listen.ip().is_loopback() && token.is_none() {
            bail!(
                "refusing to listen on {} without a token: bind a loopback address (the default)",
                args.listen
            );
        }
        if !args.listen.ip().is_loopback() && tls.is_none() {
            tracing::warn!(listen = %args.listen,
                "no TLS: the token and the jobs cross the network in plaintext (see --tls-cert)");
        }
        Ok(Listen { token, tls })
    }
}

/// A master that listens: its servers on a runtime of their own.
struct Listening {
    runtime: tokio::runtime::Runtime,
    cluster: crate::modes::cluster::Cluster,
}

impl Listening {
    /// Binds the master's address and starts its servers and embedded workers.
    fn start(
        task: Arc<dyn Task>,
        spec: eant_proto::v1::TaskSpec,
        options: crate::modes::cluster::ClusterOptions,
    ) -> Result<Self> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .context("starting the runtime")?;
        let cluster =
            runtime.block_on(crate::modes::cluster::Cluster::start(task, spec, options))?;
        Ok(Listening { runtime, cluster })
    }

    /// The generation loop on this thread, its jobs through the cluster; then the
    /// servers stop.
    fn drive(
        mut self,
        task: &dyn Task,
        exploration: Exploration,
        reporter: &mut FileReporter,
    ) -> Result<RunSummary> {
        let handle = self.runtime.handle().clone();
        let summary = drive(
            task,
            exploration,
            &mut self.cluster.runner(handle),
            reporter,
        );
        let interrupted = matches!(
            summary,
            Err(DriverError::Runner(RunnerError::Interrupted { .. }))
        );
        self.runtime.block_on(self.cluster.shutdown(interrupted))?;
        Ok(summary?)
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
    if reporter.task_report().figure_lines().is_some() {
        let figure = out.join("fitness.svg");
        let options = crate::tools::plot::PlotOptions::default();
        let drawn = crate::tools::plot::draw(registry, &[out.to_path_buf()], &figure, &options);
        match drawn {
            Ok(_) => files.push("fitness.svg".into()),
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
