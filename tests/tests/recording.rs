//! Recording (`--record FILE.mcap`) over real processes on 127.0.0.1: both stations record a
//! live session, `teleop-lab export` turns each recording into the files `teleop-lab run`
//! writes, with the same columns, and `teleop-lab analyze --slave-mcap --master-mcap` aligns
//! the clocks and measures the prediction error; every message validates against its
//! channel's JSON Schema (the `foxglove.Log` ones against Foxglove's published schema) when
//! read with the official Python `mcap` package. A slave killed with SIGKILL leaves a file
//! the mcap reader reads up to its last complete chunk, less than a second before the kill,
//! and `teleop-lab recover` rewrites it so that the official reader's `make_reader` reads it.
//!
//! The Python checks use `TELEOP_PYTHON` (the venv `.ci/run` makes from
//! `.ci/requirements.txt`), else `python3`; without the `mcap` and `jsonschema` packages
//! they are skipped, except on CI (`CI` set), where that is a failure.
//!
//! Every wait has a deadline and every child is killed when its guard drops.

use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use teleop_link::keygen;
use teleop_tests::{binary, master_exe, slave_exe, start_master, start_slave, Process};

const WAIT: Duration = Duration::from_secs(30);

fn lab_exe() -> PathBuf {
    binary("teleop-lab", "teleop-lab")
}

/// The workspace's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Python with the official `mcap` reader and `jsonschema`: `TELEOP_PYTHON`, else
/// `python3`. None (the check is skipped) without them, except on CI, where it panics.
fn python_with_mcap() -> Option<PathBuf> {
    let python = std::env::var_os("TELEOP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("python3"));
    let ok = std::process::Command::new(&python)
        .args(["-c", "import mcap.reader, jsonschema"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(python);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} cannot import mcap and jsonschema on CI (.ci/requirements.txt)",
        python.display()
    );
    eprintln!(
        "{} cannot import mcap and jsonschema: skipping the official reader's check",
        python.display()
    );
    None
}

/// `tools/check_recording.py FILE`: the official reader's `make_reader(f).iter_messages()`
/// over the file, each message validated against its channel's schema; its JSON report, and
/// whether it passed.
fn official_check(python: &Path, file: &Path) -> (serde_json::Value, bool) {
    let out = std::process::Command::new(python)
        .arg(root().join("tools/check_recording.py"))
        .arg(file)
        .arg("--foxglove-log-schema")
        .arg(root().join("record/schemas/foxglove.Log.json"))
        .output()
        .expect("the Python check runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "check_recording.py {}: {e}\nstdout: {stdout}\nstderr: {}",
            file.display(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (report, out.status.success())
}

/// The header line of `dir/name`.
fn header(dir: &Path, name: &str) -> String {
    let text = std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()));
    text.lines().next().unwrap_or_default().to_string()
}

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

/// Starts a slave recording to `record` and returns it with its address.
fn start_recording_slave(dir: &Path, record: &str, extra: &[&str]) -> (Process, String) {
    let mut args = vec!["--record", record];
    args.extend_from_slice(extra);
    let (slave, addr) = start_slave(dir, "127.0.0.1:0", &args, WAIT);
    (slave, addr.to_string())
}

/// Runs `teleop-lab ARGS` in `dir` to completion; returns its stdout, panicking on failure.
fn lab(dir: &Path, args: &[&str]) -> String {
    let mut p = Process::start(&lab_exe(), args, dir);
    let status = p.wait(WAIT);
    assert!(
        status.success(),
        "teleop-lab {args:?} exited with {status}:\n{}",
        p.stderr().join("\n")
    );
    p.stdout().join("\n")
}

#[test]
fn both_stations_record_and_the_lab_exports_and_analyzes_the_recordings() {
    let dir = certs_dir();
    let (mut slave, addr) =
        start_recording_slave(dir.path(), "slave.mcap", &["--duration-s", "10"]);
    let mut master = start_master(
        dir.path(),
        &addr,
        &["--duration-s", "6", "--record", "master.mcap"],
    );
    let status = master.wait(WAIT);
    assert!(status.success(), "{}", master.stderr().join("\n"));
    let status = slave.wait(WAIT);
    assert!(status.success(), "{}", slave.stderr().join("\n"));
    assert!(slave
        .stderr()
        .iter()
        .any(|l| l.contains("recording finished") && l.contains("dropped=0")));

    // The lab's virtual-time run: the columns every export must have.
    lab(
        dir.path(),
        &["run", "--mode", "hc", "--duration-s", "2", "--out", "lab"],
    );
    let lab_dir = dir.path().join("lab");
    for (file, role, files) in [
        ("master.mcap", "master", &["master.csv"][..]),
        ("slave.mcap", "slave", &["slave.csv", "params.csv"][..]),
    ] {
        let out_dir = format!("rec-{role}");
        let out = lab(dir.path(), &["export", "--mcap", file, "--out", &out_dir]);
        let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(summary["role"], role, "{out}");
        assert_eq!(summary["complete"], true, "{out}");
        let rec = dir.path().join(&out_dir);
        // One output shape: the files `run` writes, with identical columns.
        for name in files {
            assert_eq!(
                header(&rec, name),
                header(&lab_dir, name),
                "{name}: export and run differ"
            );
        }
        let csv = std::fs::read_to_string(rec.join(format!("{role}.csv"))).unwrap();
        // ~6 s at 1 kHz or ~10 s at 200 Hz: well over a thousand rows either way.
        assert!(
            csv.lines().count() > 1_000,
            "{role}: {} rows",
            csv.lines().count()
        );
        // And the recording's clock samples and safety events.
        assert_eq!(header(&rec, "clock.csv"), "time_s,clock_offset_us,rtt_us");
        assert_eq!(header(&rec, "safety.csv"), "time_s,kind,state,detail");
    }
    // The master's heartbeats gave clock samples; its simulated operator's phase is recorded.
    let rec_master = dir.path().join("rec-master");
    let clock = std::fs::read_to_string(rec_master.join("clock.csv")).unwrap();
    assert!(clock.lines().count() > 3, "{clock}");
    let master_csv = std::fs::read_to_string(rec_master.join("master.csv")).unwrap();
    assert!(
        master_csv.lines().skip(1).all(|l| !l.ends_with(',')),
        "every master row has its phase"
    );
    // The slave's watchdog left its states in safety.csv.
    let safety = std::fs::read_to_string(dir.path().join("rec-slave/safety.csv")).unwrap();
    assert!(safety.contains(",watchdog,"), "{safety}");
    let manifest = std::fs::read_to_string(dir.path().join("rec-slave/manifest.toml")).unwrap();
    let manifest: toml::Value = toml::from_str(&manifest).unwrap();
    assert_eq!(manifest["role"].as_str(), Some("slave"));
    // The commit the station was built from, compiled in: the checkout's HEAD, though the
    // station ran in a folder outside any checkout.
    let head = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(root())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    if let Some(head) = head {
        assert_eq!(manifest["git_commit"].as_str(), Some(head.as_str()));
    }
    assert!(manifest["versions"]["teleop"].as_str().is_some());
    assert!(manifest["config"]["station"]["rate_hz"]
        .as_float()
        .is_some());

    // Both recordings through the official reader: every message validates against its
    // channel's schema; the Log channel carries Foxglove's schema; no channel is empty.
    if let Some(python) = python_with_mcap() {
        for file in ["master.mcap", "slave.mcap"] {
            let (report, ok) = official_check(&python, &dir.path().join(file));
            assert!(ok, "{file}: {report}");
            assert_eq!(
                report["schemas"]["/log"], "foxglove.Log",
                "{file}: {report}"
            );
            assert!(report["topics"]["/log"].as_u64() > Some(0), "{report}");
            let hello = report["topics"]["/messages/received"].as_u64();
            assert!(hello > Some(0), "{file}: {report}");
        }
    }

    let out = lab(
        dir.path(),
        &[
            "analyze",
            "--slave-mcap",
            "slave.mcap",
            "--master-mcap",
            "master.mcap",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let rmse = v["prediction_rmse_all_n"].as_f64();
    assert!(rmse.is_some_and(f64::is_finite), "{out}");
    assert!(v["matched"].as_u64().unwrap() > 0, "{out}");
}

#[test]
fn a_slave_killed_with_sigkill_leaves_a_recording_readable_to_within_a_second_of_the_kill() {
    let dir = certs_dir();
    // Build both first, so that the 3 s count from the slave's start.
    let _ = master_exe();
    let _ = slave_exe();
    let (mut slave, addr) = start_recording_slave(dir.path(), "slave.mcap", &[]);
    let started = Instant::now();
    let _master = start_master(dir.path(), &addr, &["--duration-s", "20"]);
    std::thread::sleep(Duration::from_secs(3).saturating_sub(started.elapsed()));
    let killed_unix_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    slave.kill();

    // The standard reader, without the end magic (the file has no summary or footer): every
    // message up to the last complete chunk, then an error on the half-written one.
    let file = std::fs::File::open(dir.path().join("slave.mcap")).unwrap();
    let options = mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true);
    let (mut samples, mut last_t_us, mut messages) = (0u64, 0u64, 0u64);
    for m in mcap::io::MessageReader::new_with_options(BufReader::new(file), options) {
        let Ok(m) = m else { break };
        messages += 1;
        if m.channel.topic == "/slave/sample" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            last_t_us = v["t_us"].as_u64().unwrap();
            samples += 1;
        }
    }
    assert!(samples > 100, "{samples} samples, {messages} messages");

    // The slave clock's epoch is in the manifest: the kill on that clock.
    let out = lab(
        dir.path(),
        &["export", "--mcap", "slave.mcap", "--out", "rec"],
    );
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["complete"], false, "{out}");
    assert_eq!(summary["samples"].as_u64(), Some(samples), "{out}");
    let manifest = std::fs::read_to_string(dir.path().join("rec/manifest.toml")).unwrap();
    let manifest: toml::Value = toml::from_str(&manifest).unwrap();
    let epoch_ns = u128::try_from(
        manifest["clock_epoch_unix_ns"]
            .as_integer()
            .expect("the epoch in the manifest"),
    )
    .unwrap();
    let killed_us = ((killed_unix_ns - epoch_ns) / 1_000) as u64;
    let lost_us = killed_us.saturating_sub(last_t_us);
    eprintln!(
        "killed at {killed_us} µs on the slave clock; last recorded sample {last_t_us} µs: \
         {lost_us} µs lost ({samples} samples readable)"
    );
    assert!(last_t_us <= killed_us + 1_000, "a sample after the kill?");
    assert!(lost_us < 1_000_000, "lost {lost_us} µs of recording");

    // `teleop-lab recover` makes it a complete file holding every message read above.
    let out = lab(dir.path(), &["recover", "slave.mcap", "recovered.mcap"]);
    let recovered: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(recovered["input_complete"], false, "{out}");
    assert_eq!(recovered["messages"].as_u64(), Some(messages), "{out}");

    // The official Python reader: `make_reader` refuses the killed file (it seeks to a
    // summary that is not there) and reads the recovered one — every message up to the last
    // flush, each valid against its channel's schema.
    if let Some(python) = python_with_mcap() {
        let (report, ok) = official_check(&python, &dir.path().join("slave.mcap"));
        assert!(!ok, "the killed file read as complete? {report}");
        let (report, ok) = official_check(&python, &dir.path().join("recovered.mcap"));
        assert!(ok, "{report}");
        assert_eq!(report["messages"].as_u64(), Some(messages), "{report}");
        assert_eq!(
            report["topics"]["/slave/sample"].as_u64(),
            Some(samples),
            "{report}"
        );
        let last_ns = report["last_log_time_ns"]["/slave/sample"]
            .as_u64()
            .unwrap();
        assert_eq!(
            u128::from(last_ns),
            epoch_ns + u128::from(last_t_us) * 1_000,
            "the last sample is the last one before the kill"
        );
        // The slave's session and safety news went to Foxglove's Log channel.
        assert!(report["topics"]["/log"].as_u64() > Some(0), "{report}");
        // No empty channels: the slave measures no clock offsets, so it has no /clock.
        assert!(report["topics"].get("/clock").is_none(), "{report}");
    }
}
