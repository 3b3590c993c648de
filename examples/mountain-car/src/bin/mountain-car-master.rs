//! The master of the mountain-car example: `eant-master` with one more task.

fn main() -> std::process::ExitCode {
    eant_master::cli::main(eant_mountain_car::registry())
}
