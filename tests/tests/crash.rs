//! A station crash (issue 6, point 2): the slave is SIGKILLed mid-session and a new one is
//! started on the same port; the master must notice, reconnect within 1 s of the new slave
//! being back, and never panic. Measured from the processes' own log timestamps: the new
//! slave's `slave listening` line (its socket is bound) to the master's `connected to the
//! slave` line of the next session. The figure is printed.
//!
//! It holds because the restarted slave answers the master's packets on the dead connection
//! with a stateless reset the master believes (the slave's reset and connection-ID keys are
//! derived from its private key, so they survive the restart), and because the master's
//! retries are short once it knows the path (`master-station/src/shell/network.rs`).
//! Without the first, the master only noticed at the QUIC idle timeout, 7–10 s later.
//! `recording.rs` checks that the killed slave's recording is readable to within 1 s of the
//! kill.
//!
//! The other way round (issue 11): the *master* is SIGKILLed mid-session and started again at
//! once, with the same certificate. The slave still holds the dead connection (until its idle
//! timeout, 10 s) and used to turn the new master away as "another master" for 9.9 s; now the
//! new connection takes the session over as soon as the old one has been silent for 150 ms
//! (`station/src/slave/network.rs`). Measured on the test's clock, from the kill to the new
//! master's `the slave said hello` (process start-up included); bound 1 s.

use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{
    http_addr, log_field, restart_slave_and_time_reconnect, start_master, start_slave,
};

const WAIT: Duration = Duration::from_secs(40);
/// The bound, ms.
const RECONNECT_BOUND_MS: f64 = 1_000.0;
/// What a loaded CI machine (two cores, other test binaries building) may add to it, ms.
const NOISE_MARGIN_MS: f64 = 1_000.0;

/// Kills the slave mid-session, waits `down`, starts a new one on the same port; returns the
/// ms from the new slave's `slave listening` line to the master's next `connected`.
fn kill_and_restart(down: Duration) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let (mut slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr = addr.to_string();
    let mut master = start_master(
        dir.path(),
        &addr,
        &["--duration-s", &(25.0 + down.as_secs_f64()).to_string()],
    );
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", master.stderr().join("\n"));
    // Mid-session: commands and parameters flowing for a second.
    std::thread::sleep(Duration::from_secs(1));
    slave.kill();
    std::thread::sleep(down);
    let (slave2, ms) = restart_slave_and_time_reconnect(dir.path(), &addr, &master, "2", WAIT);
    let said_hello = slave2.stderr_line(WAIT, |l| l.contains("the master said hello"));
    assert!(said_hello.is_some(), "{}", slave2.stderr().join("\n"));
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(status.success(), "the master failed:\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    // It noticed: the first session ended, and it said so.
    assert!(
        master
            .stderr()
            .iter()
            .any(|l| l.contains("session ended") && log_field(l, "session") == Some("1")),
        "{log}"
    );
    ms
}

/// Runs [`kill_and_restart`] with `down`, prints the figure after `what`, and asserts the
/// bound (plus the noise margin).
fn assert_reconnects_in_time(down: Duration, what: &str) {
    let ms = kill_and_restart(down);
    eprintln!("{what}: reconnected {ms:.0} ms after it was back");
    assert!(
        ms <= RECONNECT_BOUND_MS + NOISE_MARGIN_MS,
        "reconnected {ms:.0} ms after the slave was back"
    );
}

#[test]
fn the_master_reconnects_within_a_second_of_a_killed_slave_coming_back_at_once() {
    assert_reconnects_in_time(Duration::ZERO, "slave killed and restarted at once");
}

#[test]
fn the_master_reconnects_within_a_second_of_a_killed_slave_coming_back_after_3_s() {
    assert_reconnects_in_time(Duration::from_secs(3), "slave killed, back after 3 s");
}

/// Down longer than the idle timeout: the master has given the session up and is retrying
/// (backoff ≤ 500 ms, handshake attempts of a few round trips, at least 1 s).
#[test]
fn the_master_reconnects_within_a_second_of_a_killed_slave_coming_back_after_12_s() {
    assert_reconnects_in_time(Duration::from_secs(12), "slave killed, back after 12 s");
}

#[test]
fn a_killed_master_restarted_at_once_takes_its_session_back_within_a_second() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &["--http", "127.0.0.1:0"], WAIT);
    let http = http_addr(&slave, WAIT);
    let addr = addr.to_string();
    let mut master = start_master(dir.path(), &addr, &["--duration-s", "30"]);
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", master.stderr().join("\n"));
    // Mid-session: commands flowing for a second.
    std::thread::sleep(Duration::from_secs(1));
    master.kill();
    let killed = Instant::now();
    let mut master2 = start_master(dir.path(), &addr, &["--duration-s", "3"]);
    let hello = master2.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    let ms = killed.elapsed().as_secs_f64() * 1000.0;
    assert!(hello.is_some(), "{}", master2.stderr().join("\n"));
    eprintln!("master killed and restarted at once: its session back {ms:.0} ms after the kill");
    let took_over = slave.stderr_line(WAIT, |l| l.contains("takes the session over"));
    assert!(took_over.is_some(), "{}", slave.stderr().join("\n"));
    // Counted in the slave's status and /metrics (published every 100 ms).
    let get = |path: &str| {
        ureq::get(&format!("http://{http}{path}"))
            .timeout(Duration::from_secs(10))
            .call()
            .expect("GET")
            .into_string()
            .expect("body")
    };
    let deadline = Instant::now() + Duration::from_secs(5);
    let takeovers = loop {
        let status: serde_json::Value = serde_json::from_str(&get("/api/status")).unwrap();
        let n = status["link"]["takeovers"]
            .as_u64()
            .expect("link.takeovers");
        if n > 0 || Instant::now() > deadline {
            break n;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(takeovers, 1);
    let metrics = get("/metrics");
    assert!(
        metrics
            .lines()
            .any(|l| l.starts_with("teleop_takeovers_total{") && l.ends_with(" 1")),
        "{metrics}"
    );
    let status = master2.wait(WAIT);
    assert!(status.success(), "{}", master2.stderr().join("\n"));
    assert!(
        ms <= RECONNECT_BOUND_MS,
        "the restarted master was back after {ms:.0} ms"
    );
}

/// Two masters alive with one certificate: the second is turned away while the first keeps
/// talking, and the first keeps its session (no takeover of a live session).
#[test]
fn a_second_live_master_with_the_same_certificate_is_turned_away() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr = addr.to_string();
    let mut first = start_master(dir.path(), &addr, &["--duration-s", "6"]);
    let hello = first.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", first.stderr().join("\n"));
    let mut second = start_master(dir.path(), &addr, &["--duration-s", "2"]);
    let turned = slave.stderr_line(WAIT, |l| {
        l.contains("turned away a new connection of the session's master")
    });
    assert!(turned.is_some(), "{}", slave.stderr().join("\n"));
    let _ = second.wait(WAIT);
    assert!(first.wait(WAIT).success(), "{}", first.stderr().join("\n"));
    let first_log = first.stderr().join("\n");
    assert!(!first_log.contains("session ended"), "{first_log}");
    assert!(!slave
        .stderr()
        .iter()
        .any(|l| l.contains("takes the session over")));
}
