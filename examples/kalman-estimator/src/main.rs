//! `servoflow-kalman`: the full servoflow CLI with a Kalman target-velocity estimator added.

fn main() -> std::process::ExitCode {
    let mut reg = servoflow::registry();
    servoflow_example_kalman::register(&mut reg);
    servoflow::cli::main_with(reg)
}
