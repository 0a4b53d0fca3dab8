//! Recording (`--record FILE.mcap`) over real processes on 127.0.0.1: both stations record a
//! live session, `teleop-lab export` turns each recording into the record CSV, and
//! `teleop-lab analyze --slave-mcap --master-mcap` aligns the clocks and measures the
//! prediction error; a slave killed with SIGKILL leaves a file the mcap reader reads up to
//! its last complete chunk, less than a second before the kill.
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

    for (file, role, header) in [
        (
            "master.mcap",
            "master",
            "time_s,x_mm,xdot_mm_s,force_n,rendered_n",
        ),
        (
            "slave.mcap",
            "slave",
            "time_s,x_mm,xdot_mm_s,force_n,target_mm",
        ),
    ] {
        let out = lab(dir.path(), &["export", "--mcap", file, "--out", "rec"]);
        let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(summary["role"], role, "{out}");
        assert_eq!(summary["complete"], true, "{out}");
        let csv = std::fs::read_to_string(dir.path().join(format!("rec/{role}.csv"))).unwrap();
        assert!(csv.starts_with(header), "{}", &csv[..200.min(csv.len())]);
        // ~6 s at 1 kHz or ~10 s at 200 Hz: well over a thousand rows either way.
        assert!(
            csv.lines().count() > 1_000,
            "{role}: {} rows",
            csv.lines().count()
        );
    }
    let manifest = std::fs::read_to_string(dir.path().join("rec/manifest.toml")).unwrap();
    let manifest: toml::Value = toml::from_str(&manifest).unwrap();
    assert_eq!(manifest["role"].as_str(), Some("slave"));
    assert!(manifest["git_commit"]
        .as_str()
        .is_some_and(|c| !c.is_empty()));
    assert!(manifest["config"]["station"]["rate_hz"]
        .as_float()
        .is_some());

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
    let rmse = v["prediction_rmse_palpation_n"].as_f64();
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
}
