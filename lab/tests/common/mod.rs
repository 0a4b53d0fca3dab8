//! What the lab's command-line tests share: running the real `teleop-lab` binary.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs `teleop-lab ARGS` (progress bars off) and returns what it did.
pub fn lab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_teleop-lab"))
        .args(args)
        .env("TELEOP_NO_PROGRESS", "1")
        .output()
        .expect("teleop-lab runs")
}

/// Runs `teleop-lab ARGS` and asserts that it succeeded, showing its stderr if not.
pub fn ok(args: &[&str]) -> Output {
    let out = lab(args);
    assert!(
        out.status.success(),
        "teleop-lab {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A path as the `&str` an argument list wants.
pub fn p(path: &Path) -> &str {
    path.to_str().expect("a UTF-8 temporary path")
}
