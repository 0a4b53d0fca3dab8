//! `teleop-lab demo` as a user runs it: the whole live stack (slave-station, netem,
//! master-station) on loopback, for a fixed duration or until SIGINT; it writes
//! endpoints.json while running and summary.json at the end, and leaves no child behind.
//!
//! Every wait has a deadline. The demo is killed when its guard drops, and its children
//! (whose PIDs endpoints.json names) are killed by [`Orphans`] should a test fail half-way.
//! No timing is asserted.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_tests::{binary, Process};

/// Startup, the run itself and the stop, with room for a slow machine.
const WAIT: Duration = Duration::from_secs(120);

/// teleop-lab, with the three programs it starts built beside it (the demo looks for them
/// next to its own executable).
fn demo_exe() -> PathBuf {
    binary("slave-station", "slave-station");
    binary("master-station", "master-station");
    binary("teleop-netem", "netem");
    binary("teleop-lab", "teleop-lab")
}

/// Whether `pid` is a live process (not gone, not a zombie).
fn alive(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z'))
    })
}

/// Kills the children named in endpoints.json that are still running when dropped (only
/// processes whose command line still names the program, so a reused PID is left alone).
struct Orphans(Vec<(u64, &'static str)>);

impl Drop for Orphans {
    fn drop(&mut self) {
        for &(pid, program) in &self.0 {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if alive(pid) && String::from_utf8_lossy(&cmdline).contains(program) {
                let _ = Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status();
            }
        }
    }
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}:\n{text}", path.display()))
}

/// Waits for endpoints.json (written once all three children are up).
fn wait_for_endpoints(out: &Path, demo: &Process) -> Value {
    let path = out.join("endpoints.json");
    let deadline = Instant::now() + WAIT;
    while !path.exists() {
        assert!(
            Instant::now() < deadline,
            "no endpoints.json within {WAIT:?}; stderr:\n{}",
            demo.stderr().join("\n")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    read_json(&path)
}

/// The three children of endpoints.json, checked: a PID, a loopback address and a log each.
fn check_endpoints(e: &Value) -> Orphans {
    let mut pids = Vec::new();
    for (who, program) in [
        ("slave", "slave-station"),
        ("netem", "netem"),
        ("master", "master-station"),
    ] {
        let pid = e[who]["pid"]
            .as_u64()
            .unwrap_or_else(|| panic!("no {who}.pid in {e}"));
        pids.push((pid, program));
        assert!(
            Path::new(e[who]["log"].as_str().expect("a log path")).is_file(),
            "{e}"
        );
    }
    let orphans = Orphans(pids);
    for who in ["slave", "netem"] {
        let addr: std::net::SocketAddr = e[who]["addr"].as_str().unwrap().parse().unwrap();
        assert!(addr.ip().is_loopback(), "{e}");
        assert_eq!(e[who]["port"].as_u64(), Some(u64::from(addr.port())), "{e}");
        assert_ne!(addr.port(), 0, "{e}");
    }
    assert_eq!(e["master"]["connect"], e["netem"]["addr"], "{e}");
    assert_eq!(e["netem"]["forward"], e["slave"]["addr"], "{e}");
    orphans
}

/// summary.json: the settings, a finite RMSE or the documented null with its reason, and
/// every child ended.
fn check_summary(out: &Path, stopped_by: &str) -> Value {
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["stopped_by"], stopped_by, "{s}");
    assert_eq!(s["mode"], "hc", "{s}");
    assert_eq!(s["delay_ms"].as_f64(), Some(50.0), "{s}");
    assert_eq!(s["seed"].as_u64(), Some(1), "{s}");
    assert_eq!(s["env"], "foam", "{s}");
    let source = s["source"].as_str().expect("a source");
    assert!(["status lines", "mcap recordings"].contains(&source), "{s}");
    match &s["prediction_rmse_n"] {
        Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{s}"),
        // The documented fallback: null when no slave sample found a match, with why.
        Value::Null => assert!(!s["evaluated"].as_str().unwrap().is_empty(), "{s}"),
        other => panic!("prediction_rmse_n = {other}: {s}"),
    }
    let max_force = s["max_force_n"].as_f64().expect("a max force");
    assert!(max_force.is_finite() && max_force >= 0.0, "{s}");
    for who in ["slave", "netem", "master"] {
        assert!(s["children"][who]["status"].is_string(), "{s}");
        assert!(out.join(format!("{who}.log")).is_file());
    }
    s
}

#[test]
fn a_demo_with_a_duration_runs_the_stack_and_writes_endpoints_summary_and_logs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let mut demo = Process::start(
        &demo_exe(),
        &[
            "demo",
            "--duration-s",
            "8",
            "--delay-ms",
            "50",
            "--out",
            out_s,
        ],
        dir.path(),
    );
    let e = wait_for_endpoints(&out, &demo);
    let _orphans = check_endpoints(&e);
    let status = demo.wait(WAIT);
    let log = demo.stderr().join("\n");
    assert!(status.success(), "demo exited with {status}:\n{log}");
    let s = check_summary(&out, "duration");
    for who in ["slave", "netem", "master"] {
        let pid = e[who]["pid"].as_u64().unwrap();
        assert!(!alive(pid), "{who} (pid {pid}) still runs");
        assert_eq!(s["children"][who]["pid"].as_u64(), Some(pid), "{s}");
    }
    // The run was connected: the master logged its link, the relay its counters.
    let master_log = std::fs::read_to_string(out.join("master.log")).unwrap();
    assert!(
        master_log.contains("connected to the slave"),
        "{master_log}"
    );
    assert!(
        s["netem"]["up"]["delivered"].as_u64().unwrap_or(0) > 0,
        "{s}"
    );
    assert!(out.join("certs/ca.pem").is_file());
    assert!(log.contains("prediction RMSE"), "{log}");
    assert!(log.contains("summary.json"), "{log}");
}

#[test]
fn a_demo_stopped_by_sigint_still_writes_the_summary_and_leaves_no_child() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let mut demo = Process::start(
        &demo_exe(),
        &["demo", "--delay-ms", "50", "--out", out_s],
        dir.path(),
    );
    let e = wait_for_endpoints(&out, &demo);
    let _orphans = check_endpoints(&e);
    std::thread::sleep(Duration::from_secs(4));
    let sent = Command::new("kill")
        .args(["-INT", &demo.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = demo.wait(WAIT);
    let log = demo.stderr().join("\n");
    assert!(status.success(), "demo exited with {status}:\n{log}");
    let s = check_summary(&out, "signal");
    for who in ["slave", "netem", "master"] {
        let pid = e[who]["pid"].as_u64().unwrap();
        assert!(!alive(pid), "{who} (pid {pid}) still runs:\n{log}");
        assert_eq!(s["children"][who]["killed"], false, "{s}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_value_and_help_teaches() {
    let exe = demo_exe();
    for (args, named) in [
        (vec!["demo", "--loss", "1.5"], "--loss"),
        (vec!["demo", "--delay-ms", "-5"], "--delay-ms"),
        (vec!["demo", "--env", "granite"], "--env"),
        (vec!["demo", "--mode", "telepathy"], "--mode"),
    ] {
        let out = Command::new(&exe).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(named) && err.contains(args[2]),
            "{args:?}: {err}"
        );
    }
    let help = Command::new(&exe)
        .args(["demo", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    for needle in [
        "Examples:",
        "endpoints.json",
        "summary.json",
        "--duration-s",
        "auto",
    ] {
        assert!(help.contains(needle), "{needle}:\n{help}");
    }
}
