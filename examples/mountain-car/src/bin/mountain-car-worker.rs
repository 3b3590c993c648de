//! The worker of the mountain-car example: `eant-worker` with one more task.

fn main() -> std::process::ExitCode {
    eant_worker::cli::main(eant_mountain_car::registry())
}
