//! The master's command line, for `eant-master` and for any build with tasks of its own
//! ([`main`]): the main job (`run`) and the tools around it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use eant_common::genome::Genome;
use eant_common::registry::Registry;

use crate::modes::{run, seeds};
use crate::tools::{self, plot, status, table};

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

#[derive(Subcommand)]
enum Command {
    /// Run EANT on a task: by default on an embedded cluster (this master and one worker
    /// per core, over gRPC on loopback, which other workers may join), or with
    /// --in-process on this process's threads alone.
    Run(Box<run::RunArgs>),
    /// Ask a running master for its state: generation, population, workers, queue.
    Status {
        /// The master's URL, e.g. http://127.0.0.1:50051.
        #[arg(long)]
        master: String,
        /// The master's shared token, if it requires one.
        #[arg(long, env = "EANT_TOKEN", hide_env_values = true)]
        token: Option<String>,
        /// A file holding the master's shared token.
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
    /// Print the error of each of a task's classic controllers (the servo tasks': no
    /// movement, Image Jacobian, the per-pose floor, ...).
    Baseline {
        /// The task (default: the registry's first).
        #[arg(long)]
        task: Option<String>,
        /// The task's pose set. servo3: paper937 (the paper's 937 fitness poses, the
        /// default) or extra2000 (the 2000 after them); servo6: test (937, the default)
        /// or train (2000).
        #[arg(long)]
        set: Option<String>,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a genome file on a task, as the task reports it (the servo task: e on
    /// the fitness poses beside the classic controllers; a pole task: steps, fitness
    /// and success test).
    Eval(tools::EvalArgs),
    /// EANT on one configuration for many seeds, in process, and the summary a
    /// comparison needs: success rate, median, mean and range of evaluations,
    /// generalisation scores, network sizes.
    Seeds(seeds::SeedsArgs),
    /// A figure from run directories, after the paper's Figure 3: per generation, each
    /// servo3 run's champion error with the no-movement and Image Jacobian errors as
    /// reference lines, or each pole run's champion steps (sp, dpv) or Gruau fitness
    /// (dpnv), solved generations marked.
    Plot {
        /// Run directories (each with config.toml and generations.jsonl).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// The figure: FIG.svg, or FIG.png (rendered from the same SVG).
        #[arg(long)]
        out: PathBuf,
        /// A logarithmic vertical axis.
        #[arg(long)]
        log: bool,
        /// The horizontal axis: exploration generations, or evaluations spent (log axis;
        /// a traced one-optimisation run is drawn from its trace.jsonl).
        #[arg(long = "x", value_enum, default_value = "generations")]
        x_axis: plot::XAxis,
        /// The figure's title (default: the runs' task, what is drawn, and their methods).
        #[arg(long)]
        title: Option<String>,
        /// Add the runs' median curve (against evaluations, of each run's best so far).
        #[arg(long)]
        median: bool,
        /// Mark a point, e.g. a published result: X,Y,LABEL; repeatable.
        #[arg(long = "mark", value_parser = plot::parse_mark)]
        marks: Vec<plot::Mark>,
        /// Draw a horizontal line, e.g. a task's bar: Y,LABEL; repeatable.
        #[arg(long = "line", value_parser = plot::parse_line)]
        lines: Vec<(String, f64)>,
        /// One colour per method, not per run (many seeds of a few methods).
        #[arg(long)]
        by_method: bool,
    },
    /// The results table (Markdown) from run directories: for servo3 runs each
    /// champion's error on both pose sets, its size, the evaluations and the wall time so
    /// far; for pole runs the task, seed, generations, evaluations, when the run solved,
    /// the champion's steps or Gruau fitness, and the success tests.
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
    /// Print the settings of a run: every key with its default and a one-line meaning,
    /// as a TOML file `run --config` accepts.
    Config {
        /// Print the defaults (the task's preset over the paper's settings).
        #[arg(long, required = true)]
        defaults: bool,
        /// The task whose settings to print (default: the registry's first).
        #[arg(long)]
        task: Option<String>,
    },
    /// Genome tools: make the minimal genome, or check and describe a genome file.
    #[command(subcommand)]
    Genome(GenomeCommand),
    /// Draw a genome's network: inputs, hidden and output neurons in layers, forward
    /// and recurrent jumpers styled apart, each weight's sign (colour) and size (width).
    /// Without --svg or --dot, the layers and connections as text.
    Show {
        /// The genome file (JSON, format eant-genome/1), e.g. a run's champion.json.
        file: PathBuf,
        /// Write the drawing as SVG to this file (- for standard output).
        #[arg(long)]
        svg: Option<PathBuf>,
        /// Write the drawing as Graphviz DOT to this file (- for standard output).
        #[arg(long)]
        dot: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum GenomeCommand {
    /// Print the minimal genome (one linear output neuron per output, fed by every input).
    Minimal {
        /// Network inputs (10: the servo tasks').
        #[arg(long, default_value_t = 10)]
        inputs: usize,
        /// Network outputs (3: servo3's).
        #[arg(long, default_value_t = 3)]
        outputs: usize,
    },
    /// Validate a genome file and print its size.
    Check {
        /// The genome file (JSON, format eant-genome/1).
        file: PathBuf,
    },
}

fn init_logging(format: LogFormat) {
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    crate::outputs::progress::allow_bar(terminal && matches!(format, LogFormat::Text));
    eant_worker::logs::install(
        matches!(format, LogFormat::Json),
        crate::outputs::progress::LogWriter,
    );
}

/// `--task` takes the registry's names, each with its one line of help.
fn with_tasks(command: clap::Command, registry: &Registry) -> clap::Command {
    let tasks = || {
        PossibleValuesParser::new(
            registry
                .tasks()
                .map(|t| PossibleValue::new(t.name().to_string()).help(t.about().to_string())),
        )
    };
    ["run", "seeds", "eval", "config", "baseline"]
        .into_iter()
        .fold(command, |command, name| {
            command.mut_subcommand(name, |sub| {
                sub.mut_arg("task", |arg| arg.value_parser(tasks()))
            })
        })
}

/// The exit status of a command that failed.
const FAILURE: u8 = 1;

/// A master process for the tasks of `registry`: parses the command line, runs the
/// command, and returns the exit code. `eant-master` is `main(eant_tasks::registry())`.
pub fn main(registry: Registry) -> ExitCode {
    ExitCode::from(main_with_args(registry, std::env::args_os()))
}

/// [`main`] on the given command line (its first word is the program's name), returning
/// the exit status: the entry point of a host that is not a plain binary, such as the
/// Python package's `python -m eant`.
pub fn main_with_args(
    registry: Registry,
    args: impl IntoIterator<Item = std::ffi::OsString>,
) -> u8 {
    let (program, cli) = match parse(&registry, args) {
        Ok(parsed) => parsed,
        Err(err) => err.exit(),
    };
    // The tools print and end, as Unix tools do when their reader goes; a run (and
    // `seeds`, many runs) drops the output nobody reads and goes on: it serves workers,
    // and its results are in its files.
    if !matches!(cli.command, Command::Run(_) | Command::Seeds(_)) {
        eant_worker::cli::die_on_closed_pipe();
    }
    match execute(cli, registry) {
        Ok(status) => status,
        Err(err) => {
            eant_worker::logs::complain(format!(
                "{program}: {}",
                eant_worker::cli::error_text(&err)
            ));
            FAILURE
        }
    }
}

/// [`main_with_args`] for a library host (a notebook): a command line that does not
/// parse, and a command that fails, are errors for the host to show, and the process's
/// signal dispositions stay the host's. The exit status of a command that ran (0, or
/// that of the signal that stopped a run).
pub fn try_main_with_args(
    registry: Registry,
    args: impl IntoIterator<Item = std::ffi::OsString>,
) -> Result<u8> {
    let (_, cli) = parse(&registry, args).map_err(|err| anyhow::anyhow!("{}", err.render()))?;
    execute(cli, registry)
}

fn parse(
    registry: &Registry,
    args: impl IntoIterator<Item = std::ffi::OsString>,
) -> Result<(String, Cli), clap::Error> {
    let mut args: Vec<std::ffi::OsString> = args.into_iter().collect();
    if args.is_empty() {
        args.push("eant-master".into());
    }
    let program = eant_worker::cli::program_name_of(&args[0], "eant-master");
    let matches =
        with_tasks(Cli::command().name(program.clone()), registry).try_get_matches_from(args)?;
    Ok((program, Cli::from_arg_matches(&matches)?))
}

fn execute(cli: Cli, registry: Registry) -> Result<u8> {
    init_logging(cli.log_format);
    eant_common::simd::set_default_kernel(cli.kernel)
        .map_err(|err| anyhow::anyhow!("--kernel: {err}"))?;
    Ok(match run(cli, registry)? {
        run::RunEnd::Finished => 0,
        run::RunEnd::Stopped(signal) => signal.exit_status(),
    })
}

fn run(cli: Cli, registry: Registry) -> Result<run::RunEnd> {
    match cli.command {
        Command::Run(args) => return run::run(&registry, &args),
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
            title,
            median,
            marks,
            lines,
            by_method,
        } => {
            let options = plot::PlotOptions {
                log_scale: log,
                x_axis,
                title,
                median,
                marks,
                lines,
                by_method,
            };
            plot::plot(&registry, &runs, &out, &options)?
        }
        Command::Table {
            runs,
            generations,
            budgets,
        } => table::table(&registry, &runs, &generations, &budgets)?,
        Command::Baseline { task, set, json } => {
            tools::baseline(&registry, task.as_deref(), set.as_deref(), json)?
        }
        Command::Eval(args) => tools::eval(&registry, &args)?,
        Command::Config { defaults: _, task } => {
            let task = match task {
                Some(task) => task,
                None => registry
                    .default_task()
                    .context("no task is registered")?
                    .to_string(),
            };
            print!("{}", tools::defaults::defaults(&registry, &task)?)
        }
        Command::Seeds(args) => {
            seeds::seeds(&registry, &args)?;
        }
        Command::Genome(GenomeCommand::Minimal { inputs, outputs }) => {
            print!("{}", Genome::minimal(inputs, outputs)?.to_json());
        }
        Command::Show { file, svg, dot } => {
            let genome = tools::load_genome(&file)?;
            let drawing = tools::draw::Drawing::of(&genome);
            if svg.is_none() && dot.is_none() {
                print!("{}: {}", file.display(), drawing.summary());
            }
            for (path, text) in [(svg, drawing.svg()), (dot, drawing.dot())]
                .into_iter()
                .filter_map(|(path, text)| Some((path?, text)))
            {
                tools::write_output(&path, &text)?;
            }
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
    Ok(run::RunEnd::Finished)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every option and argument of every command says what it does.
    fn undocumented(command: &clap::Command, path: &str, out: &mut Vec<String>) {
        for arg in command.get_arguments() {
            let id = arg.get_id().as_str();
            if id != "help" && id != "version" && arg.get_help().is_none() {
                out.push(format!("{path} {id}"));
            }
        }
        for sub in command.get_subcommands() {
            undocumented(sub, &format!("{path} {}", sub.get_name()), out);
        }
    }

    #[test]
    fn every_option_has_help() {
        let mut missing = Vec::new();
        undocumented(&Cli::command(), "eant-master", &mut missing);
        assert!(missing.is_empty(), "without help: {missing:?}");
    }
}
