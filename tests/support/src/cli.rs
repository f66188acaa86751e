//! Running a command-line tool from a test: the tools' own tests and the launcher's
//! (`cargo metadata`, `cargo tree`) check a command's success and read its JSON alike.

use std::process::{Command, Output};

/// Runs `command` to its end; fails the test, showing its stderr, unless it exited 0.
pub fn output_ok(command: &mut Command) -> Output {
    let out = command.output().expect("running the command");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// What `command` printed, read as one JSON value; it must exit 0 (`output_ok`).
pub fn json_ok(command: &mut Command) -> serde_json::Value {
    serde_json::from_slice(&output_ok(command).stdout).expect("stdout is one JSON value")
}
