//! The `servoflow` command line (a thin binary over the library).

fn main() -> std::process::ExitCode {
    servoflow::cli::main_with(servoflow::registry())
}
