//! The two stations as separate processes over QUIC on 127.0.0.1: they connect, the master
//! feels the tissue the slave touches, the master reconnects after the slave restarts, a
//! master from another CA is refused, and the configuration file fails loudly and by name.
//!
//! Every wait has a deadline and every child is killed when its guard drops. No timing is
//! asserted: the loop period figures in the status lines are only parsed, never judged.

use std::time::Duration;
use teleop_link::keygen;
use teleop_tests::{
    assert_slave_refused, log_field, master_exe, slave_exe, start_master, start_master_with_stdin,
    start_slave, Process,
};

const WAIT: Duration = Duration::from_secs(30);

fn status_lines(p: &Process) -> Vec<String> {
    p.stderr()
        .into_iter()
        .filter(|l| l.contains(" status ") && l.contains("force_n="))
        .collect()
}

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

#[test]
fn master_and_slave_connect_and_the_master_feels_the_contact() {
    let dir = certs_dir();
    let (mut slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &["--duration-s", "10"], WAIT);
    let addr = addr.to_string();
    let mut master = start_master(dir.path(), &addr, &["--duration-s", "6"]);
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(status.success(), "master exited with {status}:\n{log}");
    assert!(log.contains("connected to the slave"), "{log}");
    let forces: Vec<f64> = status_lines(&master)
        .iter()
        .filter_map(|l| log_field(l, "force_n")?.parse().ok())
        .collect();
    assert!(!forces.is_empty(), "no status line with a force:\n{log}");
    assert!(forces.iter().all(|f| f.is_finite()), "{forces:?}");
    assert!(
        forces.iter().any(|&f| f > 0.05),
        "the master never felt the tissue: {forces:?}"
    );
    // The loop period is reported (not judged: no timing assertions in tests).
    assert!(status_lines(&master)
        .iter()
        .any(|l| log_field(l, "period_mean_us").is_some_and(|v| v.parse::<f64>().is_ok())));

    let status = slave.wait(WAIT);
    let slave_log = slave.stderr().join("\n");
    assert!(status.success(), "slave exited with {status}:\n{slave_log}");
    assert!(
        status_lines(&slave)
            .iter()
            .any(|l| log_field(l, "in_contact") == Some("true")),
        "the slave was never in contact:\n{slave_log}"
    );
    assert!(slave_log.contains("accepted a master"), "{slave_log}");
}

#[test]
fn the_master_reconnects_with_a_new_session_after_the_slave_restarts() {
    let dir = certs_dir();
    let (mut slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr_s = addr.to_string();
    let mut master = start_master(dir.path(), &addr_s, &["--duration-s", "15"]);
    assert!(
        master
            .stderr_line(WAIT, |l| l.contains("the slave said hello"))
            .is_some(),
        "{}",
        master.stderr().join("\n")
    );
    // The slave dies without a word; a new one comes up on the same port.
    slave.kill();
    let (_slave2, _) = start_slave(dir.path(), &addr_s, &[], WAIT);
    let reconnected = master.stderr_line(WAIT, |l| {
        l.contains("connected to the slave") && log_field(l, "session") == Some("2")
    });
    assert!(
        reconnected.is_some(),
        "no second session:\n{}",
        master.stderr().join("\n")
    );
    let status = master.wait(WAIT);
    assert!(status.success(), "{}", master.stderr().join("\n"));
}

#[test]
fn an_e_stop_from_the_console_stays_latched_across_a_reconnection_until_reset() {
    let dir = certs_dir();
    let (mut slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr_s = addr.to_string();
    let mut master = start_master_with_stdin(dir.path(), &addr_s, &["--duration-s", "20"]);
    let said_hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(said_hello.is_some(), "{}", master.stderr().join("\n"));
    master.send_line("estop");
    let latched = |p: &Process| p.stderr_line(WAIT, |l| l.contains("E-STOP latched"));
    assert!(latched(&slave).is_some(), "{}", slave.stderr().join("\n"));
    // A new slave on the same port: the master's next session carries the e-stop over.
    slave.kill();
    let (slave2, _) = start_slave(dir.path(), &addr_s, &[], WAIT);
    assert!(latched(&slave2).is_some(), "{}", slave2.stderr().join("\n"));
    assert!(master
        .stderr()
        .iter()
        .any(|l| l.contains("the e-stop is still latched")));
    master.send_line("reset");
    let cleared = slave2.stderr_line(WAIT, |l| l.contains("e-stop cleared"));
    assert!(cleared.is_some(), "{}", slave2.stderr().join("\n"));
}

#[test]
fn a_master_whose_certificate_another_ca_signed_is_refused() {
    let dir = certs_dir();
    // The intruder trusts our CA (so it would accept our slave) but carries a certificate
    // from another keygen run.
    let other = tempfile::tempdir().unwrap();
    keygen(other.path()).unwrap();
    let intruder = dir.path().join("intruder");
    std::fs::create_dir(&intruder).unwrap();
    std::fs::copy(dir.path().join("certs/ca.pem"), intruder.join("ca.pem")).unwrap();
    for f in ["master.pem", "master.key"] {
        std::fs::copy(other.path().join(f), intruder.join(f)).unwrap();
    }
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr = addr.to_string();
    // The refusal is retried like any failure of an attempt (its close is not authenticated,
    // docs/RELIABILITY.md Security/Link); a master that never got in exits non-zero at its
    // end, naming the refusal.
    let mut master = start_master(
        dir.path(),
        &addr,
        &["--certs", "intruder", "--duration-s", "3"],
    );
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(!status.success(), "the intruder was not refused:\n{log}");
    assert!(log.contains("never reached the slave"), "{log}");
    assert!(log.contains("refused"), "{log}");
    assert_slave_refused(
        &slave,
        "refused a master: its certificate is not signed by our CA",
        WAIT,
    );
}

#[test]
fn the_default_configuration_round_trips_and_bad_keys_are_named() {
    let dir = certs_dir();
    // Nothing listens on port 9 (discard) of loopback; no default port is taken from others.
    let stations = [
        (slave_exe(), ["--listen", "127.0.0.1:0"]),
        (master_exe(), ["--connect", "127.0.0.1:9"]),
    ];
    for (exe, addr) in stations {
        let out = std::process::Command::new(&exe)
            .arg("--print-default-config")
            .output()
            .unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("[station]") && text.contains("# "), "{text}");
        let file = dir.path().join("default.toml");
        std::fs::write(&file, &text).unwrap();
        // The printed file is accepted as it stands.
        let mut p = Process::start(
            &exe,
            &[
                "--config",
                "default.toml",
                addr[0],
                addr[1],
                "--http",
                "off",
                "--duration-s",
                "0.3",
            ],
            dir.path(),
        );
        // (The master reaches no slave, which is fine: it retries until the duration ends.)
        let status = p.wait(WAIT);
        assert!(status.success(), "{}", p.stderr().join("\n"));

        std::fs::write(&file, text.replace("rate_hz", "rate_hzz")).unwrap();
        let mut p = Process::start(&exe, &["--config", "default.toml"], dir.path());
        let status = p.wait(WAIT);
        let log = p.stderr().join("\n");
        assert!(!status.success());
        assert!(
            log.contains("rate_hzz") && log.contains("default.toml"),
            "{log}"
        );

        let help = std::process::Command::new(&exe)
            .arg("--help")
            .output()
            .unwrap();
        let help = String::from_utf8(help.stdout).unwrap();
        assert!(help.contains("--print-default-config") && help.contains("--duration-s"));
    }
}

#[test]
fn a_mode_switch_while_running_reaches_both_stations() {
    let dir = certs_dir();
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr_s = addr.to_string();
    let mut master =
        start_master_with_stdin(dir.path(), &addr_s, &["--mode", "hc", "--duration-s", "20"]);
    let said_hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(said_hello.is_some(), "{}", master.stderr().join("\n"));
    master.send_line("mode kv");
    // The slave switches at the agreed sequence point; the master renders the new mode once
    // the slave's acknowledged point arrives.
    let slave_switched =
        slave.stderr_line(WAIT, |l| l.contains("mode changed") && l.contains("kv"));
    assert!(slave_switched.is_some(), "{}", slave.stderr().join("\n"));
    let master_switched = master.stderr_line(WAIT, |l| {
        l.contains("rendering mode changed") && l.contains("kv")
    });
    assert!(master_switched.is_some(), "{}", master.stderr().join("\n"));
}
