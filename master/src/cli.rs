//! The master's command line, for `eant-master` and for any build with tasks of its own
//! ([`main`]): the main job (`run`) and the tools around it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use eant_common::config::Strategy;
use eant_common::genome::Genome;
use eant_common::registry::Registry;
use eant_common::servo::PoseSet;

use crate::{plot, run, seeds, status, table, tools};

#[derive(Parser)]
#[command(
    name = "eant-master",
    version,
    about = "EANT with CMA-ES on a master/worker cluster"
)]
struct Cli {
    /// How log events are written to standard error.
    #[arg(long, value_enum, default_value = "text", global = true)]
    log_format: LogFormat,
    /// The SIMD kernel for fitness evaluation in this process: auto (the widest this CPU
    /// runs), portable, avx2 or avx512. Every kernel gives the same bits; this changes
    /// speed only.
    #[arg(long, env = "EANT_KERNEL", default_value = "auto", global = true)]
    kernel: eant_common::simd::Kernel,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum LogFormat {
    /// Human-readable lines (`pretty` is the same).
    #[value(alias = "pretty")]
    Text,
    /// One JSON object per event.
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum StrategyArg {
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

#[derive(Clone, Copy, ValueEnum)]
enum Set {
    /// The paper's 937 fitness poses.
    Test,
    /// The 2000 held-out poses.
    Train,
}

impl From<Set> for PoseSet {
    fn from(s: Set) -> Self {
        match s {
            Set::Test => PoseSet::Test,
            Set::Train => PoseSet::Train,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run EANT on the servo task or a pole benchmark (in process, on this machine's cores).
    Run {
        /// A TOML file of run settings (see `config.toml` in any run's output).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The fitness task, over the config file's; its preset fills the keys the file
        /// leaves out.
        #[arg(long)]
        task: Option<String>,
        #[arg(long)]
        seed: Option<u64>,
        /// Generations to run, counting generation 0.
        #[arg(long)]
        generations: Option<u32>,
        #[arg(long, value_enum)]
        strategy: Option<StrategyArg>,
        /// Where config.toml, generations.jsonl and champion.json go.
        #[arg(long, default_value = "eant-run")]
        out: PathBuf,
        /// Replace the results of an earlier run in --out.
        #[arg(long)]
        overwrite: bool,
        /// Continue the run in this directory from its checkpoint.json, bit-identically;
        /// its outputs stay there. Settings given with it must match the checkpoint's.
        #[arg(long, conflicts_with_all = ["overwrite", "out"])]
        resume: Option<PathBuf>,
        /// Resume the run in --out if it holds a checkpoint, or start it there if not: one
        /// command a service manager can restart at any point (settings must match, as
        /// for --resume).
        #[arg(long = "continue", conflicts_with_all = ["overwrite", "resume"])]
        continue_run: bool,
        /// Threads for the optimisations (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// In-process workers on loopback (default: one per thread); 0 waits for
        /// external `eant-worker`s.
        #[arg(long)]
        workers: Option<usize>,
        /// The address the master listens on.
        #[arg(long, default_value = "127.0.0.1:50051")]
        listen: std::net::SocketAddr,
        /// Run the engine in this process, without the cluster.
        #[arg(long)]
        in_process: bool,
        /// How long a worker's lease on a job lasts without renewal, in milliseconds;
        /// workers heartbeat six times per lease.
        #[arg(long, default_value_t = 30_000)]
        lease_ttl_ms: u64,
        /// Runs of a job (lease expiries and rejected results count) before it is given
        /// up and its individual gets the worst fitness.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..))]
        max_attempts: u32,
        /// Workers registered at once; further ones are refused.
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u64).range(1..))]
        max_workers: u64,
        /// A shared token every worker must present; required to listen beyond loopback.
        #[arg(long, env = "EANT_TOKEN", hide_env_values = true)]
        token: Option<String>,
        /// A file holding the shared token.
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// The master's TLS certificate chain (PEM); workers then connect with https://.
        #[arg(long, requires = "tls_key")]
        tls_cert: Option<PathBuf>,
        /// The private key (PEM) of --tls-cert.
        #[arg(long, requires = "tls_cert")]
        tls_key: Option<PathBuf>,
    },
    /// Ask a running master for its state: generation, population, workers, queue.
    Status {
        /// The master's URL, e.g. http://127.0.0.1:50051.
        #[arg(long)]
        master: String,
        #[arg(long, env = "EANT_TOKEN", hide_env_values = true)]
        token: Option<String>,
        #[arg(long)]
        token_file: Option<PathBuf>,
        /// The CA certificate (PEM) that signed the master's; needed for an https:// master.
        #[arg(long)]
        tls_ca: Option<PathBuf>,
        /// The name to check the master's certificate against (default: the URL's host).
        #[arg(long, requires = "tls_ca")]
        tls_domain: Option<String>,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print the error of each baseline controller on the servo task.
    Baseline {
        #[arg(long, value_enum, default_value = "test")]
        set: Set,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a genome file on a task, as the task reports it (the servo task: e on
    /// the fitness poses beside the classic controllers; a pole task: steps, fitness
    /// and success test).
    Eval {
        genome: PathBuf,
        /// The task to evaluate on, over the config file's (default: the config's task,
        /// or servo3).
        #[arg(long)]
        task: Option<String>,
        /// A run's settings (e.g. its config.toml), for its task's settings.
        #[arg(long)]
        config: Option<PathBuf>,
        /// One of the task's own settings, over the config's: e.g. fitness_set=train
        /// (servo3) or cart_friction=true (the pole tasks). Repeatable.
        #[arg(long = "setting", value_name = "KEY=VALUE")]
        settings: Vec<String>,
        #[arg(long)]
        json: bool,
    },
    /// EANT on one configuration for many seeds, in process, and the summary a
    /// comparison needs: success rate, median, mean and range of evaluations,
    /// generalisation scores, network sizes.
    Seeds {
        /// A TOML file of run settings.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The fitness task, over the config file's.
        #[arg(long)]
        task: Option<String>,
        /// The first seed.
        #[arg(long, default_value_t = 1)]
        first: u64,
        /// How many seeds: first, first + 1, ...
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
        seeds: u64,
        /// Threads for each run's optimisations (default: every core).
        #[arg(long)]
        threads: Option<usize>,
        /// Also write every run's record, one JSON object per line, to this file.
        #[arg(long)]
        jsonl: Option<PathBuf>,
        /// Also write every solved run's solution genome to DIR/<seed>.json (created).
        #[arg(long, value_name = "DIR")]
        solutions: Option<PathBuf>,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The paper's Figure 3 from run directories: each run's best error per generation,
    /// with the no-movement and Image Jacobian errors as reference lines (SVG).
    Plot {
        /// Run directories (each with config.toml and generations.jsonl).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// A logarithmic error axis.
        #[arg(long)]
        log: bool,
        /// The horizontal axis: exploration generations, or evaluations spent (log axis;
        /// a traced one-optimisation run is drawn from its trace.jsonl).
        #[arg(long = "x", value_enum, default_value = "generations")]
        x_axis: plot::XAxis,
    },
    /// The results table (Markdown) from run directories: each champion's error on both
    /// pose sets, its size, the evaluations and the wall time so far.
    Table {
        /// Run directories (each with config.toml and generations.jsonl).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Generations to list (repeatable); default: each run's last.
        #[arg(long = "at")]
        generations: Vec<u32>,
        /// Evaluation budgets to list (repeatable): each run's champion within that many
        /// evaluations (a traced one-optimisation run's from its trace.jsonl).
        #[arg(long = "budget")]
        budgets: Vec<u64>,
    },
    /// Genome tools: make the minimal genome, or check and describe a genome file.
    #[command(subcommand)]
    Genome(GenomeCommand),
}

#[derive(Subcommand)]
enum GenomeCommand {
    /// Print the minimal genome (one linear output neuron per output, fed by every input).
    Minimal {
        #[arg(long, default_value_t = 10)]
        inputs: usize,
        #[arg(long, default_value_t = 3)]
        outputs: usize,
    },
    /// Validate a genome file and print its size.
    Check { file: PathBuf },
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colour codes only for a terminal, not for a log file or a collector.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

/// `--task` takes the registry's names, each with its one line of help.
fn with_tasks(command: clap::Command, registry: &Registry) -> clap::Command {
    let tasks = || {
        PossibleValuesParser::new(
            registry
                .tasks()
                .map(|t| PossibleValue::new(t.name()).help(t.about())),
        )
    };
    ["run", "seeds", "eval"]
        .into_iter()
        .fold(command, |command, name| {
            command.mut_subcommand(name, |sub| {
                sub.mut_arg("task", |arg| arg.value_parser(tasks()))
            })
        })
}

/// A master process for the tasks of `registry`: parses the command line, runs the
/// command, and returns the exit code. `eant-master` is `main(Registry::builtin())`.
pub fn main(registry: Registry) -> ExitCode {
    let program = eant_worker::cli::program_name("eant-master");
    let matches = with_tasks(Cli::command().name(program.clone()), &registry).get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(err) => err.exit(),
    };
    init_logging(cli.log_format);
    if let Err(err) = eant_common::simd::set_default_kernel(cli.kernel) {
        eprintln!("{program}: --kernel: {err}");
        return ExitCode::FAILURE;
    }
    match run(cli, registry) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("{program}: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli, registry: Registry) -> Result<()> {
    match cli.command {
        Command::Run {
            config,
            task,
            seed,
            generations,
            strategy,
            out,
            overwrite,
            resume,
            continue_run,
            threads,
            workers,
            listen,
            in_process,
            lease_ttl_ms,
            max_attempts,
            max_workers,
            token,
            token_file,
            tls_cert,
            tls_key,
        } => {
            let token = eant_proto::auth::resolve_token(token, token_file.as_deref())
                .map_err(anyhow::Error::msg)?;
            let tls = match (tls_cert, tls_key) {
                (Some(cert), Some(key)) => {
                    Some(eant_proto::tls::ServerTls::from_files(&cert, &key)?)
                }
                _ => None,
            };
            let threads = threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            if threads == 0 {
                anyhow::bail!("--threads must be at least 1");
            }
            run::run(&run::RunArgs {
                registry,
                config,
                task,
                seed,
                generations,
                strategy: strategy.map(Into::into),
                out,
                overwrite,
                resume,
                continue_run,
                threads,
                listen,
                workers,
                in_process,
                lease_ttl: std::time::Duration::from_millis(lease_ttl_ms.max(100)),
                max_attempts,
                max_workers: max_workers as usize,
                token,
                tls,
            })?;
        }
        Command::Status {
            master,
            token,
            token_file,
            tls_ca,
            tls_domain,
            json,
        } => {
            let token = eant_proto::auth::resolve_token(token, token_file.as_deref())
                .map_err(anyhow::Error::msg)?;
            let tls = tls_ca
                .map(|ca| eant_proto::tls::ClientTls::from_file(&ca, tls_domain))
                .transpose()?;
            status::status(&master, token, tls.as_ref(), json)?;
        }
        Command::Plot {
            runs,
            out,
            log,
            x_axis,
        } => plot::plot(&registry, &runs, &out, log, x_axis)?,
        Command::Table {
            runs,
            generations,
            budgets,
        } => table::table(&registry, &runs, &generations, &budgets)?,
        Command::Baseline { set, json } => tools::baseline(set.into(), json)?,
        Command::Eval {
            genome,
            task,
            config,
            settings,
            json,
        } => tools::eval(
            &registry,
            &tools::EvalArgs {
                genome,
                config,
                task,
                settings,
                json,
            },
        )?,
        Command::Seeds {
            config,
            task,
            first,
            seeds,
            threads,
            jsonl,
            solutions,
            json,
        } => {
            let threads = threads
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            if threads == 0 {
                anyhow::bail!("--threads must be at least 1");
            }
            seeds::seeds(&seeds::SeedsArgs {
                registry,
                config,
                task,
                first,
                count: seeds,
                threads,
                jsonl,
                solutions,
                json,
            })?;
        }
        Command::Genome(GenomeCommand::Minimal { inputs, outputs }) => {
            print!("{}", Genome::minimal(inputs, outputs)?.to_json());
        }
        Command::Genome(GenomeCommand::Check { file }) => {
            let genome = tools::load_genome(&file)?;
            println!(
                "{}: valid; {} inputs, {} outputs, {} genes, {} neurons, {} weights{}",
                file.display(),
                genome.inputs(),
                genome.outputs(),
                genome.len(),
                genome.neuron_count(),
                genome.weight_count(),
                if genome.has_recurrent() {
                    ", recurrent"
                } else {
                    ""
                }
            );
        }
    }
    Ok(())
}
