//! `eant-master`: the main job and the tools around it.

mod tools;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use eant_common::genome::Genome;
use eant_common::servo::PoseSet;

#[derive(Parser)]
#[command(
    name = "eant-master",
    version,
    about = "EANT with CMA-ES on a master/worker cluster"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
    /// Print the error of each baseline controller on the servo task.
    Baseline {
        #[arg(long, value_enum, default_value = "test")]
        set: Set,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a genome file on the servo task.
    Eval {
        genome: PathBuf,
        #[arg(long, value_enum, default_value = "test")]
        set: Set,
        #[arg(long)]
        json: bool,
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

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("eant-master: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Baseline { set, json } => tools::baseline(set.into(), json)?,
        Command::Eval { genome, set, json } => tools::eval(&genome, set.into(), json)?,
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
