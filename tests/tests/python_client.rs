//! The Python client (`clients/python`, package `teleop`) against the real programs: its pytest
//! suite runs once against a live `teleop-lab demo` (status, history, mode, e-stop, reset, the
//! relay's impairment and counters, the WebSocket) and once, after the demo stopped, against
//! its MCAP recordings and a `teleop-lab run` folder.
//!
//! The interpreter is $TELEOP_PYTHON (the venv `.ci/run` makes from `.ci/requirements.txt`),
//! else `python3`; the client is imported from the checkout (PYTHONPATH=clients/python), so
//! the code tested is this tree's. Without pytest, pandas, mcap or websockets the test is
//! skipped, except on CI (`CI` set), where that is a failure. Every wait has a deadline.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_tests::{binary, interrupt, Process};

/// Startup, the pytest runs and the stop, with room for a slow machine.
const WAIT: Duration = Duration::from_secs(300);

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is in the workspace")
        .to_path_buf()
}

/// The interpreter with the client's dependencies, or None (skip) off CI.
fn python() -> Option<PathBuf> {
    let python = std::env::var_os("TELEOP_PYTHON").map_or_else(|| "python3".into(), PathBuf::from);
    let probe = Command::new(&python)
        .args(["-c", "import pytest, pandas, mcap, websockets"])
        .output();
    match probe {
        Ok(out) if out.status.success() => Some(python),
        other => {
            let why = match other {
                Ok(out) => String::from_utf8_lossy(&out.stderr).into_owned(),
                Err(e) => e.to_string(),
            };
            assert!(
                std::env::var_os("CI").is_none(),
                "{} cannot import the Python client's dependencies on CI (.ci/run installs \
                 .ci/requirements.txt into a venv and exports TELEOP_PYTHON): {why}",
                python.display()
            );
            println!(
                "skipping: {} lacks pytest/pandas/mcap/websockets: {why}",
                python.display()
            );
            None
        }
    }
}

/// `python -m pytest clients/python/tests/FILE` with `env`; asserts every test ran and passed.
fn pytest(python: &Path, file: &str, env: &[(&str, String)]) {
    let root = workspace();
    let mut cmd = Command::new(python);
    cmd.args(["-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider"])
        .arg(root.join("clients/python/tests").join(file))
        .env("PYTHONPATH", root.join("clients/python"))
        .env("CI", "1")
        .current_dir(&root);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("pytest runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "pytest {file} failed:\n{text}");
    assert!(
        text.contains(" passed") && !text.contains("skipped") && !text.contains("failed"),
        "pytest {file}: not every test ran and passed:\n{text}"
    );
}

#[test]
fn the_python_client_drives_a_live_demo_and_reads_its_recordings_and_a_run() {
    let Some(python) = python() else { return };
    for (package, bin) in [
        ("slave-station", "slave-station"),
        ("master-station", "master-station"),
        ("teleop-netem-relay", "netem"),
    ] {
        binary(package, bin);
    }
    let lab = binary("teleop-lab", "teleop-lab");
    let dir = tempfile::tempdir().unwrap();

    let run = dir.path().join("run");
    let status = Command::new(&lab)
        .args(["run", "--duration-s", "5", "--delay-ms", "20", "--out"])
        .arg(&run)
        .env("TELEOP_NO_PROGRESS", "1")
        .status()
        .unwrap();
    assert!(status.success(), "teleop-lab run: {status}");

    let demo_dir = dir.path().join("demo");
    let mut demo = Process::start(
        &lab,
        &[
            "demo",
            "--no-build",
            "--delay-ms",
            "20",
            "--out",
            demo_dir.to_str().unwrap(),
        ],
        dir.path(),
    );
    let endpoints = demo_dir.join("endpoints.json");
    let deadline = Instant::now() + WAIT;
    while !endpoints.exists() {
        assert!(
            Instant::now() < deadline,
            "no endpoints.json within {WAIT:?}:\n{}",
            demo.stderr().join("\n")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&endpoints).unwrap()).unwrap();
    let field = |k: &str| {
        e[k].as_str()
            .unwrap_or_else(|| panic!("no {k} in {e}"))
            .to_owned()
    };
    pytest(
        &python,
        "test_live.py",
        &[
            ("TELEOP_MASTER_URL", field("master_http")),
            ("TELEOP_SLAVE_URL", field("slave_http")),
            ("TELEOP_NETEM_URL", field("netem_http")),
            ("TELEOP_API_TOKEN", field("token")),
            ("TELEOP_DEMO_DIR", demo_dir.display().to_string()),
        ],
    );

    interrupt(&demo);
    let status = demo.wait(WAIT);
    assert!(
        status.success(),
        "demo: {status}\n{}",
        demo.stderr().join("\n")
    );
    pytest(
        &python,
        "test_files.py",
        &[
            ("TELEOP_RECORDING_DIR", demo_dir.display().to_string()),
            ("TELEOP_RUN_DIR", run.display().to_string()),
        ],
    );
}
