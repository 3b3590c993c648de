//! `eant-master`: the main job and the tools around it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use eant_common::genome::Genome;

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

#[derive(Subcommand)]
enum Command {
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
        Command::Genome(GenomeCommand::Minimal { inputs, outputs }) => {
            print!("{}", Genome::minimal(inputs, outputs)?.to_json());
        }
        Command::Genome(GenomeCommand::Check { file }) => {
            let text = std::fs::read_to_string(&file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let genome = Genome::from_json(&text).with_context(|| format!("{}", file.display()))?;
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
