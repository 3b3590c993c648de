//! The worker's command line, for `eant-worker` and for any build with tasks of its own
//! ([`main`]): joins a master and runs its jobs until the run ends or it is stopped
//! (SIGTERM or Ctrl-C: it stops pulling, finishes the jobs it holds, and deregisters).

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, ValueEnum};
use eant_common::registry::Registry;

use crate::WorkerOptions;
use crate::logs::complain;

#[derive(Clone, Copy, ValueEnum)]
enum LogFormat {
    /// Human-readable lines (`pretty` is the same).
    #[value(alias = "pretty")]
    Text,
    /// One JSON object per event.
    Json,
}

#[derive(Parser)]
#[command(name = "eant-worker", version, about = "An EANT worker")]
struct Args {
    /// The master's URL, e.g. http://127.0.0.1:50051 (https:// with --tls-ca). A
    /// malformed URL or a host that does not resolve is an error at once.
    #[arg(long, env = "EANT_MASTER")]
    master: String,
    /// Seconds to keep retrying a master that refuses connections before giving up, each
    /// attempt logged with its cause. Once registered, a worker waits for its master to
    /// come back (a resumed run) for as long as it runs.
    #[arg(long, env = "EANT_CONNECT_TIMEOUT", default_value_t = 300)]
    connect_timeout: u64,
    /// Jobs held at once.
    #[arg(long, env = "EANT_SLOTS", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..))]
    slots: u32,
    /// Threads for the optimisations (default: every core the process may use).
    #[arg(long, env = "EANT_THREADS", value_parser = clap::value_parser!(u32).range(1..))]
    threads: Option<u32>,
    /// How this worker appears in the master's logs and status (default: host-pid).
    #[arg(long, env = "EANT_WORKER_NAME")]
    name: Option<String>,
    /// The master's shared token.
    #[arg(long, env = "EANT_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// A file holding the master's shared token.
    #[arg(long)]
    token_file: Option<std::path::PathBuf>,
    /// The CA certificate (PEM) that signed the master's; needed for an https:// master.
    #[arg(long)]
    tls_ca: Option<std::path::PathBuf>,
    /// The name to check the master's certificate against (default: the URL's host).
    #[arg(long, requires = "tls_ca")]
    tls_domain: Option<String>,
    /// How log events are written to standard error.
    #[arg(long, value_enum, default_value = "text")]
    log_format: LogFormat,
    /// Also append every log event to this file, as JSON lines (the events of
    /// `--log-format json`): a log that outlives a closed terminal or collector.
    #[arg(long, env = "EANT_LOG_FILE")]
    log_file: Option<std::path::PathBuf>,
    /// The SIMD kernel for fitness evaluation: auto (the widest this CPU runs), portable,
    /// avx2 or avx512. Every kernel gives the same bits; this changes speed only.
    #[arg(long, env = "EANT_KERNEL", default_value = "auto")]
    kernel: eant_common::simd::Kernel,
}

async fn stop_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => {}
                    _ = tokio::signal::ctrl_c() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
    tracing::info!("stop requested: finishing the jobs held, then leaving");
}

/// Lets a closed pipe end the process quietly, as it ends `cat` or `grep`: Rust ignores
/// SIGPIPE, so `eant-master eval ... | head` would otherwise panic on its next print.
/// Only for commands that serve no network: a server writing to a peer that has just
/// died gets SIGPIPE too, and must survive it (so never in a worker or a master's run).
pub fn die_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in `main`, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The name this program was started as (its file's), for usage lines and messages.
pub fn program_name(default: &str) -> String {
    match std::env::args_os().next() {
        Some(first) => program_name_of(&first, default),
        None => default.to_string(),
    }
}

/// The program name a command line's first word gives (its file's stem), or `default`.
pub fn program_name_of(first: &std::ffi::OsStr, default: &str) -> String {
    std::path::Path::new(first)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| default.to_string())
}

/// The exit status of a command that failed.
const FAILURE: u8 = 1;

/// A worker process for the tasks of `registry`: parses the command line, joins the
/// master and returns the exit code. `eant-worker` is `main(eant_tasks::registry())`.
pub fn main(registry: Registry) -> ExitCode {
    ExitCode::from(main_with_args(registry, std::env::args_os()))
}

/// [`main`] on the given command line (its first word is the program's name), returning
/// the exit status, for a host
/// that is not a plain binary (the Python package's `python -m eant worker`).
pub fn main_with_args(
    registry: Registry,
    args: impl IntoIterator<Item = std::ffi::OsString>,
) -> u8 {
    let mut args: Vec<std::ffi::OsString> = args.into_iter().collect();
    if args.is_empty() {
        args.push("eant-worker".into());
    }
    let program = program_name_of(&args[0], "eant-worker");
    let matches = Args::command().name(program.clone()).get_matches_from(args);
    let cli = match Args::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(err) => err.exit(),
    };
    crate::logs::install(
        matches!(cli.log_format, LogFormat::Json),
        crate::logs::Stderr,
    );
    let log_file = crate::logs::keep_events();
    if let Some(path) = &cli.log_file {
        if let Err(err) = log_file.write_to(path, true) {
            complain(format!("{program}: --log-file {}: {err}", path.display()));
            return FAILURE;
        }
    } else {
        drop(log_file);
    }
    if let Err(err) = eant_common::simd::set_default_kernel(cli.kernel) {
        complain(format!("{program}: --kernel: {err}"));
        return FAILURE;
    }
    tracing::info!(kernel = %eant_common::simd::default_kernel(), tasks = ?registry.names(), "fitness kernel");
    let threads = cli.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |n| n as usize,
    );
    let name = cli.name.unwrap_or_else(|| {
        let host = std::fs::read_to_string("/etc/hostname").unwrap_or_else(|_| "worker".into());
        format!("{}-{}", host.trim(), std::process::id())
    });
    let token = match eant_proto::auth::resolve_token(cli.token, cli.token_file.as_deref()) {
        Ok(token) => token,
        Err(err) => {
            complain(format!("{program}: {err}"));
            return FAILURE;
        }
    };
    let tls = match cli
        .tls_ca
        .as_deref()
        .map(|ca| eant_proto::tls::ClientTls::from_file(ca, cli.tls_domain))
        .transpose()
    {
        Ok(tls) => tls,
        Err(err) => {
            complain(format!("{program}: {err}"));
            return FAILURE;
        }
    };
    let options = WorkerOptions {
        master: cli.master,
        name,
        slots: cli.slots as usize,
        threads,
        token,
        tls,
        registry,
        connect_timeout: std::time::Duration::from_secs(cli.connect_timeout),
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(err) => {
            complain(format!("{program}: cannot start the runtime: {err}"));
            return FAILURE;
        }
    };
    match runtime.block_on(crate::run(options, stop_signal())) {
        Ok(()) => 0,
        Err(err) => {
            complain(format!("{program}: {}", error_text(&err)));
            FAILURE
        }
    }
}

/// An error and its causes on one line, each said once: a layer that quotes its
/// source in its own words (`not valid JSON: EOF while parsing …`) is not followed by
/// the same words again.
pub fn error_text(err: &anyhow::Error) -> String {
    each_cause_once(err.chain().map(|cause| cause.to_string()))
}

/// Causes joined by ": ", each left out where the text so far already says it (layers
/// often repeat their source's words).
pub(crate) fn each_cause_once(causes: impl Iterator<Item = String>) -> String {
    let mut text = String::new();
    for said in causes {
        if text.contains(&said) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&said);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_option_has_help() {
        let command = Args::command();
        let missing: Vec<&str> = command
            .get_arguments()
            .filter(|a| a.get_help().is_none())
            .map(|a| a.get_id().as_str())
            .filter(|id| !["help", "version"].contains(id))
            .collect();
        assert!(missing.is_empty(), "without help: {missing:?}");
    }

    #[test]
    fn each_cause_is_said_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("not valid: {0}")]
        struct Quoting(#[from] std::io::Error);
        let inner = std::io::Error::other("EOF while parsing a list");
        let err = anyhow::Error::from(Quoting(inner)).context("/tmp/bad.json");
        assert_eq!(
            error_text(&err),
            "/tmp/bad.json: not valid: EOF while parsing a list"
        );
        let plain = anyhow::anyhow!("the cause").context("the context");
        assert_eq!(error_text(&plain), "the context: the cause");
    }
}
