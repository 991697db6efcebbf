//! What the trainer's end-to-end test binaries share: the binary under test, run from the
//! repository root (where `configs/`, `scenarios/` and `models/` are).

use std::process::{Command, Output};

/// The `trainer` binary with `args`, from the repository root, not yet run.
pub fn trainer_command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_trainer"));
    c.args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    c
}

/// Runs the `trainer` binary with `args` to its end.
pub fn trainer(args: &[&str]) -> Output {
    trainer_command(args).output().expect("trainer runs")
}
