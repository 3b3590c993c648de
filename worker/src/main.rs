//! `eant-worker`: the worker for the built-in tasks (the servo task and the pole
//! benchmarks). A build with tasks of its own calls `eant_worker::cli::main` with its
//! registry instead.

fn main() -> std::process::ExitCode {
    eant_worker::cli::main(eant_common::registry::Registry::builtin())
}
