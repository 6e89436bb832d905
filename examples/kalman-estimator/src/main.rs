//! `servoflow-kalman`: the full servoflow CLI with a Kalman target-velocity estimator added.

fn main() -> std::process::ExitCode {
    servoflow::cli::main_with(servoflow::registry())
}
