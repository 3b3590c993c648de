//! `eant-worker`: joins a master and runs its jobs.

use std::process::ExitCode;

use clap::Parser;

#[derive(Parser)]
#[command(name = "eant-worker", version, about = "An EANT worker")]
struct Cli {
    /// The master's URL, e.g. http://127.0.0.1:50051.
    #[arg(long)]
    master: String,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    eprintln!(
        "eant-worker: cannot join {}: this build has no cluster protocol yet (protocol version {})",
        cli.master,
        eant_proto::PROTOCOL_VERSION
    );
    ExitCode::FAILURE
}
