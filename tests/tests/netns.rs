//! Master, relay and slave as three hosts: each in its own network namespace with its own
//! address, joined by veth pairs (master ↔ relay on 10.77.1.0/24, relay ↔ slave on
//! 10.77.2.0/24), so the only way from the master to the slave is through the `netem` relay.
//!
//! The session must come up, datagrams must flow both ways (the stations' `received=`
//! counters, the relay's per-direction counters), the round trip the master measures must be
//! at least twice the relay's one-way delay, and a master dialling the slave's address
//! directly must get nowhere (its namespace has no route there).
//!
//! Needs root (CAP_SYS_ADMIN and CAP_NET_ADMIN) and iproute2's `ip`. Without them the test
//! prints `skipped: <reason>` on stderr and returns — except that under CI (env `CI` set) a
//! missing `ip` fails, since `.ci/run` must install iproute2. The namespaces are deleted by a
//! guard even when an assertion fails; every child is killed by its own guard first. No
//! timing is asserted beyond the RTT lower bound, which a correct relay cannot undercut.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use teleop_tests::{binary, log_field, Process};

const WAIT: Duration = Duration::from_secs(30);
/// The relay's one-way delay, each direction, ms.
const DELAY_MS: u64 = 20;
/// The slave's QUIC port on its own host, and the relay's on the master-facing side.
const SLAVE_PORT: u16 = 4433;
const RELAY_PORT: u16 = 5000;

/// The hosts' addresses: master on the first link, the relay on both, the slave on the second.
const MASTER_IP: &str = "10.77.1.1";
const RELAY_MASTER_SIDE_IP: &str = "10.77.1.2";
const RELAY_SLAVE_SIDE_IP: &str = "10.77.2.1";
const SLAVE_IP: &str = "10.77.2.2";

/// Runs `ip ARGS`; the error is what `ip` printed, with the command.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("cannot run `ip {}`: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}` failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Runs `ip ARGS` and panics if it fails: setup past the point where namespaces work.
fn ip_ok(args: &[&str]) {
    if let Err(e) = ip(args) {
        panic!("{e}");
    }
}

/// Three network namespaces, deleted when dropped (the processes in them must be gone
/// first: declare this guard before them so that it drops after them).
struct Hosts {
    master: String,
    relay: String,
    slave: String,
    made: Vec<String>,
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for ns in self.made.iter().rev() {
            // Deleting a namespace also deletes the veth ends inside it.
            if let Err(e) = ip(&["netns", "del", ns]) {
                eprintln!("cleanup: {e}");
            }
        }
    }
}

/// The effective user id, from /proc (None where there is no /proc).
fn euid() -> Option<u32> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Uid:"))?;
    line.split_whitespace().nth(2)?.parse().ok()
}

/// Makes the three hosts and their links, or says why they cannot be made here (the test is
/// then skipped). Panics under CI when `ip` itself is missing.
fn make_hosts() -> Result<Hosts, String> {
    match euid() {
        Some(0) => {}
        Some(uid) => return Err(format!("not root (effective uid {uid})")),
        None => return Err("no /proc/self/status: not Linux?".into()),
    }
    if let Err(e) = Command::new("ip").arg("-V").output() {
        let reason = format!("no `ip` binary (iproute2): {e}");
        if e.kind() == std::io::ErrorKind::NotFound && std::env::var_os("CI").is_some() {
            panic!(
                "{reason}; under CI this test must run: .ci/run must install iproute2 \
                 (`apt-get install -y --no-install-recommends iproute2`)"
            );
        }
        return Err(reason);
    }
    let pid = std::process::id();
    let mut hosts = Hosts {
        master: format!("tn-m-{pid}"),
        relay: format!("tn-r-{pid}"),
        slave: format!("tn-s-{pid}"),
        made: Vec::new(),
    };
    for ns in [
        hosts.master.clone(),
        hosts.relay.clone(),
        hosts.slave.clone(),
    ] {
        ip(&["netns", "add", &ns])?;
        hosts.made.push(ns);
    }
    let (m, r, s) = (
        hosts.master.as_str(),
        hosts.relay.as_str(),
        hosts.slave.as_str(),
    );
    // The veth ends are created inside their namespaces, so their names need not be unique
    // on the machine.
    ip(&[
        "link", "add", "vm", "netns", m, "type", "veth", "peer", "name", "vr1", "netns", r,
    ])?;
    ip(&[
        "link", "add", "vr2", "netns", r, "type", "veth", "peer", "name", "vs", "netns", s,
    ])?;
    for (ns, dev, addr) in [
        (m, "vm", MASTER_IP),
        (r, "vr1", RELAY_MASTER_SIDE_IP),
        (r, "vr2", RELAY_SLAVE_SIDE_IP),
        (s, "vs", SLAVE_IP),
    ] {
        ip_ok(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev]);
        ip_ok(&["-n", ns, "link", "set", dev, "up"]);
    }
    for ns in [m, r, s] {
        ip_ok(&["-n", ns, "link", "set", "lo", "up"]);
    }
    Ok(hosts)
}

/// Starts `exe ARGS` inside namespace `ns` (`ip netns exec` execs the program, so the child
/// is the program itself and its guard kills it).
fn start_in(ns: &str, exe: &Path, args: &[&str], cwd: &Path) -> Process {
    let exe = exe.to_str().expect("a UTF-8 path");
    let mut all = vec!["netns", "exec", ns, exe];
    all.extend_from_slice(args);
    Process::start(Path::new("ip"), &all, cwd)
}

/// `--http off` if the program has the flag (the HTTP API), so no port is opened needlessly.
fn http_off(exe: &Path) -> Vec<&'static str> {
    let help = Command::new(exe)
        .arg("--help")
        .output()
        .expect("the station runs");
    if String::from_utf8_lossy(&help.stdout).contains("--http") {
        vec!["--http", "off"]
    } else {
        Vec::new()
    }
}

/// A master's arguments: dial `connect` with the certificates in `certs`, run for
/// `duration_s`, no HTTP API if `exe` has one.
fn master_args<'a>(exe: &Path, connect: &'a str, duration_s: &'a str) -> Vec<&'a str> {
    let mut args = vec![
        "--connect",
        connect,
        "--certs",
        "certs",
        "--duration-s",
        duration_s,
    ];
    args.extend(http_off(exe));
    args
}

/// The values of numeric field `key` over a station's status lines, in order.
fn status_fields(p: &Process, key: &str) -> Vec<u64> {
    p.stderr()
        .iter()
        .filter(|l| l.contains(" status "))
        .filter_map(|l| log_field(l, key)?.parse().ok())
        .collect()
}

/// The largest value of numeric field `key` over a station's status lines.
fn max_status_field(p: &Process, key: &str) -> Option<u64> {
    status_fields(p, key).into_iter().max()
}

/// The relay's packets sent on in direction `dir` (`down` or `up`) by its last stats line,
/// `netem: t=…s down: rx N tx N … | up: rx N tx N …`.
fn relay_tx(relay: &Process, dir: &str) -> Option<u64> {
    let line = relay
        .stderr()
        .into_iter()
        .rfind(|l| l.starts_with("netem: t="))?;
    let part = line.split(&format!("{dir}: ")).nth(1)?;
    let mut words = part.split_whitespace();
    words.find(|w| *w == "tx")?;
    words.next()?.parse().ok()
}

#[test]
fn master_relay_and_slave_on_three_hosts_talk_only_through_the_relay() {
    let hosts = match make_hosts() {
        Ok(hosts) => hosts,
        Err(reason) => {
            eprintln!("skipped: {reason}");
            return;
        }
    };
    let slave_exe: PathBuf = binary("slave-station", "slave-station");
    let master_exe: PathBuf = binary("master-station", "master-station");
    let netem_exe: PathBuf = binary("teleop-netem-relay", "netem");
    let lab_exe: PathBuf = binary("teleop-lab", "teleop-lab");

    let dir = tempfile::tempdir().unwrap();
    let keygen = Command::new(&lab_exe)
        .args(["keygen", "--out", "certs", "--san", SLAVE_IP])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        keygen.status.success(),
        "keygen: {}",
        String::from_utf8_lossy(&keygen.stderr)
    );

    // The master's host has no route to the slave's network.
    let route = ip(&["-n", &hosts.master, "route", "get", SLAVE_IP]);
    assert!(
        route.as_ref().is_err_and(|e| e.contains("unreachable")),
        "the master's namespace can route to the slave: {route:?}"
    );

    let slave_listen = format!("{SLAVE_IP}:{SLAVE_PORT}");
    let mut slave_args = vec!["--listen", slave_listen.as_str(), "--certs", "certs"];
    slave_args.extend(http_off(&slave_exe));
    let slave = start_in(&hosts.slave, &slave_exe, &slave_args, dir.path());
    let listening = slave.stdout_line(WAIT, |l| l.starts_with("listening on "));
    assert_eq!(
        listening.as_deref(),
        Some(format!("listening on {slave_listen}").as_str()),
        "slave stderr:\n{}",
        slave.stderr().join("\n")
    );

    let relay_listen = format!("{RELAY_MASTER_SIDE_IP}:{RELAY_PORT}");
    let delay = DELAY_MS.to_string();
    let mut relay_args = vec![
        "--listen",
        relay_listen.as_str(),
        "--forward",
        slave_listen.as_str(),
        "--delay-ms",
        delay.as_str(),
        "--seed",
        "1",
        "--stats-every-s",
        "1",
    ];
    relay_args.extend(http_off(&netem_exe));
    let relay = start_in(&hosts.relay, &netem_exe, &relay_args, dir.path());
    let started = relay.stderr_line(WAIT, |l| l.contains("netem relay started"));
    assert!(
        started
            .as_deref()
            .is_some_and(|l| log_field(l, "listen") == Some(relay_listen.as_str())),
        "relay stderr:\n{}",
        relay.stderr().join("\n")
    );

    let via_relay = master_args(&master_exe, &relay_listen, "8");
    let mut master = start_in(&hosts.master, &master_exe, &via_relay, dir.path());
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(status.success(), "master exited with {status}:\n{log}");
    assert!(log.contains("connected to the slave"), "{log}");

    // Datagrams both ways: the slave received commands, the master received the slave's
    // messages, and the relay carried packets in each direction.
    let master_received = max_status_field(&master, "received").unwrap_or(0);
    assert!(master_received > 0, "the master received nothing:\n{log}");
    let slave_received = max_status_field(&slave, "received").unwrap_or(0);
    assert!(
        slave_received > 0,
        "the slave received no command:\n{}",
        slave.stderr().join("\n")
    );
    // (The stats line at t=1 s after the master's 8 s run has certainly been printed.)
    let relay_log = || relay.stderr().join("\n");
    assert!(
        relay
            .stderr_line(WAIT, |l| l.starts_with("netem: t="))
            .is_some(),
        "{}",
        relay_log()
    );
    for dir in ["down", "up"] {
        let tx = relay_tx(&relay, dir);
        assert!(
            tx.is_some_and(|n| n > 0),
            "the relay carried nothing {dir}: {tx:?}\n{}",
            relay_log()
        );
    }

    // The round trip went through the relay: every RTT the master reported (its minimum-RTT
    // heartbeat estimate; 0 before the first estimate) is at least the relay's delay each way.
    let rtts_us: Vec<u64> = status_fields(&master, "rtt_us")
        .into_iter()
        .filter(|&r| r > 0)
        .collect();
    let floor_us = 2 * DELAY_MS * 1000;
    assert!(!rtts_us.is_empty(), "the master reported no RTT:\n{log}");
    assert!(
        rtts_us.iter().all(|&r| r >= floor_us),
        "an RTT below 2 × the relay's {DELAY_MS} ms: the traffic bypassed the relay? \
         {rtts_us:?}\n{log}"
    );

    eprintln!(
        "netns: master received {master_received}, slave received {slave_received}, relay \
         carried down {:?} up {:?}, rtts {rtts_us:?} µs (relay delay {DELAY_MS} ms each way)",
        relay_tx(&relay, "down"),
        relay_tx(&relay, "up"),
    );

    // A master dialling the slave's own address directly gets nowhere: separate hosts.
    let accepted_before = slave
        .stderr()
        .iter()
        .filter(|l| l.contains("accepted a master"))
        .count();
    let direct_args = master_args(&master_exe, &slave_listen, "3");
    let mut direct = start_in(&hosts.master, &master_exe, &direct_args, dir.path());
    direct.wait(WAIT);
    let direct_log = direct.stderr().join("\n");
    eprintln!("netns: the master dialling {slave_listen} directly logged:\n{direct_log}");
    assert!(
        !direct_log.contains("connected to the slave"),
        "a master reached the slave without the relay:\n{direct_log}"
    );
    // Its datagrams found no route (quinn logs the send error, ENETUNREACH).
    assert!(
        direct_log.contains("Network is unreachable"),
        "the direct attempt did not fail for want of a route:\n{direct_log}"
    );
    let accepted_after = slave
        .stderr()
        .iter()
        .filter(|l| l.contains("accepted a master"))
        .count();
    assert_eq!(
        accepted_before,
        accepted_after,
        "{}",
        slave.stderr().join("\n")
    );
    assert!(accepted_before >= 1, "{}", slave.stderr().join("\n"));

    drop((direct, master, relay, slave));
    drop(hosts);
}
