//! The external-device UDP bridge (docs/BRIDGE.md) with the real stations: the test plays the
//! robot controller of a `slave-station --device udp`, or the haptic device of a
//! `master-station --device udp`, over loopback. Valid packets flow and the stations act on
//! them; then a flood of malformed, truncated, oversized, wrong-version, wrong-kind, NaN/inf,
//! out-of-range and stale packets interleaved with valid ones: every bad one is counted under
//! its reason, everything the station sends back stays finite and within its limits, and the
//! station keeps following the valid packets; then the device falls silent and the station
//! holds (slave) or renders zero force (master). Also: the Python snippet of BRIDGE.md packs
//! and unpacks what the Rust codec does.
//!
//! The flood is self-clocked — one burst per packet the station sends, i.e. per loop tick, so
//! at most two bursts are ever queued (far below the kernel's default socket buffer) and no
//! packet is lost: the station's counters must equal what was sent, exactly. Every loop is
//! bounded in count and time; no timing is asserted.

use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{log_field, Process};
use teleop_wire::bridge::{
    decode, encode, Command, Force, Kind, Limits, Packet, Payload, Reason, RobotState, Stylus,
};

const WAIT: Duration = Duration::from_secs(30);

/// The two live tests run one at a time: each floods a station at its loop rate, and on a
/// 2-core machine two floods at once would mostly measure each other.
static LIVE: Mutex<()> = Mutex::new(());

fn live() -> MutexGuard<'static, ()> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

fn num(line: &str, key: &str) -> u64 {
    log_field(line, key)
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {key}= in {line}"))
}

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

/// Writes `[devices] kind = "udp"` with the bridge on a free port and `peer` as the device.
/// The silence timeout is 250 ms rather than the default 100 ms: the test's own device
/// stalls for longer than 100 ms now and then on a loaded two-core machine, and a silence in
/// mid-flood restarts the bridge's sequence numbers, which spoils the exact counts.
fn udp_config(dir: &Path, name: &str, peer: SocketAddr) -> String {
    teleop_tests::udp_device_config(dir, name, peer, 250.0, "")
}

/// The station's bridge address, from its start-up line.
fn bridge_addr(p: &Process) -> SocketAddr {
    teleop_tests::bridge_addr(p, WAIT)
}

/// A slave for 600 s on a free port, with `extra`; returns it with its address.
fn start_slave(dir: &Path, extra: &[&str]) -> (Process, SocketAddr) {
    let mut args = vec!["--duration-s", "600"];
    args.extend_from_slice(extra);
    teleop_tests::start_slave(dir, "127.0.0.1:0", &args, WAIT)
}

/// A master for 600 s connecting to `slave`, with `extra`.
fn start_master(dir: &Path, slave: SocketAddr, extra: &[&str]) -> Process {
    let mut args = vec!["--duration-s", "600"];
    args.extend_from_slice(extra);
    teleop_tests::start_master(dir, &slave.to_string(), &args)
}

/// The last line matching `pred`, waiting up to `within` for one that also satisfies `done`.
fn wait_line(p: &Process, within: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
    let deadline = Instant::now() + within;
    loop {
        if let Some(l) = p.stderr().into_iter().rev().find(|l| pred(l)) {
            return Some(l);
        }
        if Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// What the test sent, by the reason the station must give.
#[derive(Debug, Default)]
struct Sent {
    valid: u64,
    bad: HashMap<&'static str, u64>,
}

impl Sent {
    fn bad_total(&self) -> u64 {
        self.bad.values().sum()
    }

    /// The station's dropped-packets line must carry exactly these counts.
    fn check(&self, line: &str) {
        assert_eq!(num(line, "invalid"), self.bad_total(), "{line}");
        for r in Reason::ALL {
            let want = self.bad.get(r.name()).copied().unwrap_or(0);
            assert_eq!(num(line, r.name()), want, "{}: {line}", r.name());
        }
        assert_eq!(num(line, "valid"), self.valid, "{line}");
        assert_eq!(
            num(line, "received"),
            self.valid + self.bad_total(),
            "{line}"
        );
    }
}

/// A valid packet of `kind` (to be spoiled), with in-range values.
fn packet(kind: Kind, seq: u64, t_us: u64) -> Vec<u8> {
    let payload = match kind {
        Kind::Stylus => Payload::Stylus(Stylus {
            x_mm: -1.0,
            v_mm_s: 0.5,
        }),
        Kind::Force => Payload::Force(Force { f_n: 0.5 }),
        Kind::RobotState => Payload::RobotState(RobotState {
            x_mm: 1.0,
            v_mm_s: 0.5,
            f_n: 0.3,
        }),
        Kind::Command => Payload::Command(Command { x_cmd_mm: 1.0 }),
    };
    encode(&Packet { seq, t_us, payload })
}

/// The `i`-th bad packet for a station that takes `kind`, whose newest accepted sequence
/// number is `newest`, with the reason it must be refused for. `out_of_range` gives values
/// just outside the station's limits (or dangerous ones: 150 N would latch the slave's
/// e-stop, 500 mm is far outside any workspace).
fn bad_packet(
    i: u64,
    kind: Kind,
    newest: u64,
    out_of_range: &dyn Fn(u64) -> Payload,
    any_valid: &dyn Fn(u64) -> Payload,
) -> (Vec<u8>, Reason) {
    let next = newest + 1 + i % 5; // would be accepted, were it valid
    let j = i / 12;
    let mut b = packet(kind, next, i);
    let reason = match i % 12 {
        0 => {
            b.truncate((j % kind.packet_len() as u64) as usize);
            Reason::Truncated
        }
        1 => {
            b.resize(kind.packet_len() + 1 + (j % 1500) as usize, 0xA5);
            Reason::Oversize
        }
        2 => {
            b[4] = 2 + (j % 250) as u8; // never 1
            Reason::Version
        }
        3 => {
            b[(j % 4) as usize] ^= 1 + (j % 255) as u8;
            Reason::Magic
        }
        4 => {
            let others: Vec<Kind> = Kind::ALL.into_iter().filter(|&k| k != kind).collect();
            match j % 4 {
                3 => b[5] = [0u8, 5, 9, 255][(j / 4 % 4) as usize],
                n => b = packet(others[n as usize], next, i),
            }
            Reason::Kind
        }
        5 => {
            b[6 + (j % 2) as usize] = 1 + (j % 255) as u8;
            Reason::Reserved
        }
        6 | 7 => {
            let nonfinite = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(j % 3) as usize];
            let fields = (kind.packet_len() - 24) / 8;
            let at = 24 + 8 * (j as usize / 3 % fields);
            b[at..at + 8].copy_from_slice(&nonfinite.to_le_bytes());
            Reason::NonFinite
        }
        8 | 9 => {
            b = encode(&Packet {
                seq: next,
                t_us: i,
                payload: out_of_range(j),
            });
            Reason::OutOfRange
        }
        _ => {
            // Valid values, old or duplicate sequence number.
            b = encode(&Packet {
                seq: newest - (j % 3).min(newest),
                t_us: i,
                payload: any_valid(j),
            });
            Reason::Stale
        }
    };
    (b, reason)
}

/// Receives the packets of `kind` the station sent: waits up to `within` for one, then takes
/// every other one already queued (so that a test that fell behind answers a backlog with one
/// burst, not one per packet). Empty after `within`.
fn recv(sock: &UdpSocket, kind: Kind, within: Duration) -> Vec<Packet> {
    let mut buf = [0u8; 256];
    let mut got = Vec::new();
    sock.set_nonblocking(false).unwrap();
    sock.set_read_timeout(Some(within)).unwrap();
    while let Ok(n) = sock.recv(&mut buf) {
        got.push(
            decode(&buf[..n], kind, &Limits::WIRE).unwrap_or_else(|e| {
                panic!("the station sent a packet its own decoder refuses: {e}")
            }),
        );
        sock.set_nonblocking(true).unwrap();
    }
    got
}

#[test]
fn the_slave_counts_every_bad_robot_packet_keeps_tracking_and_holds_when_the_robot_is_silent() {
    let _one_at_a_time = live();
    let dir = certs_dir();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = udp_config(dir.path(), "slave.toml", robot.local_addr().unwrap());
    let (slave, quic) = start_slave(dir.path(), &["--config", &cfg]);
    robot.connect(bridge_addr(&slave)).unwrap();
    let master = start_master(dir.path(), quic, &[]);
    master
        .stderr_line(WAIT, |l| l.contains("the slave said hello"))
        .unwrap_or_else(|| panic!("{}", master.stderr().join("\n")));

    // The test's robot: the tool follows the target with a first-order lag; a linear spring
    // of 0.3 N/mm below the surface at 0 mm.
    const K_N_MM: f64 = 0.3;
    let (mut x_mm, mut v_mm_s, mut seq) = (-5.0f64, 0.0f64, 0u64);
    let mut sent = Sent::default();
    let state = |x_mm: f64, v_mm_s: f64| RobotState {
        x_mm,
        v_mm_s,
        f_n: K_N_MM * x_mm.max(0.0),
    };
    let send_valid = |seq: &mut u64, sent: &mut Sent, x: f64, v: f64, t_us: u64| {
        *seq += 1;
        let p = Packet {
            seq: *seq,
            t_us,
            payload: Payload::RobotState(state(x, v)),
        };
        robot.send(&encode(&p)).unwrap();
        sent.valid += 1;
    };
    let mut commands: Vec<(Instant, f64)> = Vec::new();
    let mut follow = |c: &Packet, x_mm: &mut f64, v_mm_s: &mut f64| {
        let Payload::Command(Command { x_cmd_mm }) = c.payload else {
            unreachable!("decoded as a Command")
        };
        commands.push((Instant::now(), x_cmd_mm));
        let x_new = *x_mm + 0.5 * (x_cmd_mm - *x_mm);
        *v_mm_s = (x_new - *x_mm) / 0.005;
        *x_mm = x_new;
    };

    // 1. Valid states until the station answers, then 3 s of tracking (600 ticks).
    let start = Instant::now();
    let mut ticks = 0;
    while ticks < 600 && start.elapsed() < WAIT {
        let got = recv(&robot, Kind::Command, Duration::from_millis(5));
        for c in &got {
            ticks += 1;
            follow(c, &mut x_mm, &mut v_mm_s);
        }
        if got.is_empty() && ticks > 0 {
            // A late tick: wait on (the station sends every tick once it has a target).
            continue;
        }
        send_valid(&mut seq, &mut sent, x_mm, v_mm_s, ticks);
    }
    assert_eq!(ticks, 600, "{}", slave.stderr().join("\n"));

    // 2. The flood: per tick (command), 50 bad packets with one valid one among them.
    const FLOOD: u64 = 200_000;
    const BURST: u64 = 50;
    let out_of_range = |j: u64| {
        let s = RobotState {
            x_mm: 1.0,
            v_mm_s: 0.0,
            f_n: 0.3,
        };
        Payload::RobotState(match j % 6 {
            0 => RobotState { f_n: 150.0, ..s },
            1 => RobotState { f_n: -1e9, ..s },
            2 => RobotState { x_mm: 500.0, ..s },
            3 => RobotState {
                x_mm: -100.001,
                ..s
            },
            4 => RobotState {
                v_mm_s: 1000.5,
                ..s
            },
            _ => RobotState {
                v_mm_s: -f64::MAX,
                ..s
            },
        })
    };
    let any_valid = |j: u64| Payload::RobotState(state(j as f64 % 10.0, 0.0));
    let flood_start = Instant::now();
    let mut i = 0u64;
    while i < FLOOD && flood_start.elapsed() < Duration::from_secs(60) {
        let got = recv(&robot, Kind::Command, Duration::from_secs(2));
        assert!(
            !got.is_empty(),
            "no command during the flood after {i} packets"
        );
        for c in &got {
            follow(c, &mut x_mm, &mut v_mm_s);
        }
        let newest = seq;
        let valid_at = (i / BURST) % BURST;
        for k in 0..BURST {
            if k == valid_at {
                send_valid(&mut seq, &mut sent, x_mm, v_mm_s, i);
            }
            let (b, reason) = bad_packet(i, Kind::RobotState, newest, &out_of_range, &any_valid);
            robot.send(&b).unwrap();
            *sent.bad.entry(reason.name()).or_default() += 1;
            i += 1;
        }
    }
    let flood_commands = commands.len();

    // 3. Silence: the robot stops talking; commands keep coming, held.
    let silent_from = Instant::now();
    while silent_from.elapsed() < Duration::from_millis(1500) {
        for c in recv(&robot, Kind::Command, Duration::from_millis(100)) {
            let Payload::Command(Command { x_cmd_mm }) = c.payload else {
                unreachable!()
            };
            commands.push((Instant::now(), x_cmd_mm));
        }
    }

    println!(
        "slave bridge: sent {} bad and {} valid packets; flood {:.1} s, {flood_commands} commands",
        sent.bad_total(),
        sent.valid,
        (silent_from - flood_start).as_secs_f64()
    );
    let slave_log = || slave.stderr().join("\n");
    // Every bad packet counted under its reason, every valid one accepted.
    let line = wait_line(&slave, WAIT, |l| {
        l.contains("bridge: dropped")
            && log_field(l, "invalid") == Some(&sent.bad_total().to_string())
    })
    .unwrap_or_else(|| panic!("sent {sent:?}; no line with that count:\n{}", slave_log()));
    sent.check(&line);
    assert!(
        sent.bad_total() >= FLOOD / 2,
        "the flood was cut short: {sent:?}"
    );
    for r in Reason::ALL {
        assert!(
            sent.bad.get(r.name()).copied().unwrap_or(0) > 0,
            "{}",
            r.name()
        );
    }

    // Nothing unsafe came back, and nothing bad reached the core: no e-stop (150 N), no
    // force or workspace limit (500 mm), contact and a stiffness estimate from the spring.
    assert!(
        commands
            .iter()
            .all(|&(_, x)| x.is_finite() && (-50.0..=50.0).contains(&x)),
        "a command outside the workspace"
    );
    let log = slave_log();
    assert!(!log.contains("E-STOP"), "{log}");
    assert!(!log.contains("force limit reached"), "{log}");
    let status: Vec<String> = slave
        .stderr()
        .into_iter()
        .filter(|l| l.contains(" status ") && l.contains("force_n="))
        .collect();
    assert!(
        status.iter().all(|l| log_field(l, "force_n")
            .and_then(|f| f.parse::<f64>().ok())
            .is_none_or(|f| f.is_nan() || (0.0..=K_N_MM * 50.0).contains(&f))),
        "a force the test never sent reached the core:\n{}",
        status.join("\n")
    );
    let k: Vec<f64> = status
        .iter()
        .filter(|l| {
            log_field(l, "in_contact") == Some("true")
                && log_field(l, "watchdog") == Some("Tracking")
        })
        .filter_map(|l| log_field(l, "k")?.parse().ok())
        .collect();
    assert!(
        k.last()
            .is_some_and(|&k| (0.5 * K_N_MM..=2.0 * K_N_MM).contains(&k)),
        "no contact estimate near the spring's {K_N_MM} N/mm: {k:?}\n{}",
        status.join("\n")
    );

    // Silence: logged, the target held, and the master's force faded (no upstream).
    assert!(log.contains("the robot controller is silent"), "{log}");
    let held: Vec<f64> = commands
        .iter()
        .filter(|(t, _)| t.duration_since(silent_from) > Duration::from_millis(600))
        .map(|&(_, x)| x)
        .collect();
    assert!(
        held.len() > 100,
        "commands stopped while the robot was silent"
    );
    assert!(
        held.iter().all(|&x| x == held[0]),
        "the target moved: {held:?}"
    );
    let m = master.stderr().join("\n");
    assert!(
        m.contains("no word from the slave: fading the force out"),
        "{m}"
    );
}

#[test]
fn the_master_counts_every_bad_stylus_packet_renders_within_limits_and_zero_when_silent() {
    let _one_at_a_time = live();
    let dir = certs_dir();
    let (slave, quic) = start_slave(dir.path(), &[]);
    let hand = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = udp_config(dir.path(), "master.toml", hand.local_addr().unwrap());
    let master = start_master(dir.path(), quic, &["--config", &cfg]);
    hand.connect(bridge_addr(&master)).unwrap();
    master
        .stderr_line(WAIT, |l| l.contains("the slave said hello"))
        .unwrap_or_else(|| panic!("{}", master.stderr().join("\n")));

    // The stylus: from −5 mm into the foam (surface at 0) at 2 mm/s, then held at 4 mm.
    const HOLD_MM: f64 = 4.0;
    let stylus_at = |t_s: f64| (-5.0 + 2.0 * t_s).min(HOLD_MM);
    let mut sent = Sent::default();
    let mut seq = 0u64;
    let mut forces: Vec<(Instant, f64)> = Vec::new();
    let start = Instant::now();
    let send_valid = |seq: &mut u64, sent: &mut Sent| {
        let t_s = start.elapsed().as_secs_f64();
        let (x, next) = (stylus_at(t_s), stylus_at(t_s + 0.001));
        *seq += 1;
        let p = Packet {
            seq: *seq,
            t_us: (t_s * 1e6) as u64,
            payload: Payload::Stylus(Stylus {
                x_mm: x,
                v_mm_s: (next - x) / 0.001,
            }),
        };
        hand.send(&encode(&p)).unwrap();
        sent.valid += 1;
    };
    let out_of_range = |j: u64| {
        Payload::Stylus(match j % 4 {
            0 => Stylus {
                x_mm: 500.0,
                v_mm_s: 0.0,
            },
            1 => Stylus {
                x_mm: -60.5,
                v_mm_s: 0.0,
            },
            2 => Stylus {
                x_mm: 0.0,
                v_mm_s: 1e5,
            },
            _ => Stylus {
                x_mm: 0.0,
                v_mm_s: -1000.1,
            },
        })
    };
    let any_valid = |j: u64| {
        Payload::Stylus(Stylus {
            x_mm: 30.0 + (j % 20) as f64,
            v_mm_s: 0.0,
        })
    };
    // Per tick (the station's force packets), 20 bad ones with one valid one among them, until
    // the stylus has been held for 2 s and at least FLOOD bad ones went out (each burst ends
    // with a bad one, so the station's last dropped-packets line counts every valid one too).
    const FLOOD: u64 = 100_000;
    const BURST: u64 = 20;
    let mut i = 0u64;
    let hold_from = Duration::from_secs_f64((HOLD_MM + 5.0) / 2.0);
    while (start.elapsed() < hold_from + Duration::from_secs(2) || i < FLOOD)
        && start.elapsed() < Duration::from_secs(60)
    {
        let got = recv(&hand, Kind::Force, Duration::from_millis(2));
        if got.is_empty() {
            continue; // a late tick: wait on
        }
        for f in got {
            let Payload::Force(Force { f_n }) = f.payload else {
                unreachable!()
            };
            forces.push((Instant::now(), f_n));
        }
        let newest = seq;
        let valid_at = (i / BURST) % BURST;
        for k in 0..BURST {
            if k == valid_at {
                send_valid(&mut seq, &mut sent);
            }
            let (b, reason) = bad_packet(i, Kind::Stylus, newest, &out_of_range, &any_valid);
            hand.send(&b).unwrap();
            *sent.bad.entry(reason.name()).or_default() += 1;
            i += 1;
        }
    }
    let held_for = start.elapsed().saturating_sub(hold_from);

    // Silence.
    let silent_from = Instant::now();
    while silent_from.elapsed() < Duration::from_millis(1500) {
        for f in recv(&hand, Kind::Force, Duration::from_millis(100)) {
            let Payload::Force(Force { f_n }) = f.payload else {
                unreachable!()
            };
            forces.push((Instant::now(), f_n));
        }
    }

    let line = wait_line(&master, WAIT, |l| {
        l.contains("bridge: dropped")
            && log_field(l, "invalid") == Some(&sent.bad_total().to_string())
    })
    .unwrap_or_else(|| {
        panic!(
            "sent {sent:?}; no line with that count:\n{}",
            master.stderr().join("\n")
        )
    });
    sent.check(&line);
    println!(
        "master bridge: {} bad and {} valid packets, {} forces, held {:.1} s",
        sent.bad_total(),
        sent.valid,
        forces.len(),
        held_for.as_secs_f64()
    );
    assert!(
        sent.bad_total() >= FLOOD,
        "the flood was cut short: {sent:?}"
    );

    // Every force finite and within the device limit; the foam was felt through the bridge.
    assert!(forces.iter().all(|&(_, f)| f.is_finite() && f.abs() <= 3.3));
    assert!(
        forces.iter().any(|&(_, f)| f > 0.05),
        "the master never rendered the foam: max {:?}",
        forces.iter().map(|f| f.1).fold(f64::NAN, f64::max)
    );
    // The slave followed the valid stylus, not the 30–50 mm stale nor the 500 mm refused.
    let s = slave.stderr();
    let targets: Vec<f64> = s
        .iter()
        .filter(|l| l.contains(" status ") && log_field(l, "watchdog") == Some("Tracking"))
        .filter_map(|l| log_field(l, "target_mm")?.parse().ok())
        .collect();
    assert!(
        targets.iter().all(|&t| (-5.5..=HOLD_MM + 0.5).contains(&t)),
        "the slave's target left the stylus's path: {targets:?}"
    );
    // The slave follows the stylus less the master's re-indexed offset (the first model
    // arrived with the stylus inside the foam: the commands carry the tissue depth).
    let offset_mm: f64 = master
        .stderr()
        .iter()
        .rev()
        .find(|l| l.contains(" status ") && log_field(l, "link_up") == Some("true"))
        .and_then(|l| log_field(l, "offset_mm")?.parse().ok())
        .unwrap_or_else(|| {
            panic!(
                "no offset_mm in the master's status:\n{}",
                master.stderr().join("\n")
            )
        });
    assert!(
        (-0.5..=HOLD_MM + 5.0).contains(&offset_mm),
        "an offset the stylus's path cannot give: {offset_mm} mm"
    );
    assert!(
        targets
            .last()
            .is_some_and(|&t| (t - (HOLD_MM - offset_mm)).abs() < 0.2),
        "the slave did not follow the held stylus ({HOLD_MM} mm less the offset {offset_mm} mm): {targets:?}\n{}",
        s.join("\n")
    );
    // Silence: zero force (past the 250 ms timeout and the slew), and the slave holds.
    let late: Vec<f64> = forces
        .iter()
        .filter(|(t, _)| t.duration_since(silent_from) > Duration::from_millis(600))
        .map(|&(_, f)| f)
        .collect();
    assert!(
        late.len() > 100,
        "forces stopped while the device was silent"
    );
    assert!(late.iter().all(|&f| f == 0.0), "{late:?}");
    let m = master.stderr().join("\n");
    assert!(m.contains("the haptic device is silent"), "{m}");
    let s = slave.stderr().join("\n");
    assert!(
        s.contains("watchdog: no valid command, holding position"),
        "{s}"
    );
}

fn docs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs")
}

/// Whether `python3` can be run. Without it the Python checks are skipped, except on CI
/// (`CI` set), where that is a failure.
fn python3_runs() -> bool {
    match std::process::Command::new("python3")
        .arg("--version")
        .output()
    {
        Ok(o) if o.status.success() => true,
        other => {
            assert!(
                std::env::var_os("CI").is_none(),
                "python3 is not runnable on CI: {other:?}"
            );
            println!("python3 not runnable ({other:?}): skipping the Python check");
            false
        }
    }
}

/// `python3 docs/bridge_example.py ARGS`: its stdout, trimmed; panics if it fails.
fn bridge_example(args: &[String]) -> String {
    let out = std::process::Command::new("python3")
        .arg(docs_dir().join("bridge_example.py"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python3 bridge_example.py {}: {}",
        args.first().map_or("", String::as_str),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap().trim().to_owned()
}

/// Python's `repr` of each output, back to f64 (exact: `repr` round-trips).
fn floats(line: &str) -> Vec<f64> {
    line.split_whitespace()
        .map(|w| w.parse().unwrap_or_else(|e| panic!("{w}: {e}")))
        .collect()
}

#[test]
fn the_python_silence_rule_gives_what_the_rust_one_does() {
    use teleop_wire::bridge::silence::{HapticOutput, RobotTarget, SILENCE_US};
    if !python3_runs() {
        return;
    }
    // A haptic device ticking every 1 ms for 400 ms. The station sends a force every 1 ms
    // except in 80–200 ms (silent: longer than the 50 ms deadline) and 300–340 ms (a gap
    // shorter than it), and jumps by more than the device's ramp at 60 and 220 ms.
    let force_at = |ms: u64| -> Option<f64> {
        let heard = !(80..200).contains(&ms) && !(300..340).contains(&ms);
        heard.then(|| match ms {
            0..60 => 0.03 * ms as f64,
            60..220 => 3.1,
            _ => 0.4 + (ms as f64 * 0.05).sin(),
        })
    };
    let (mut rust, mut args) = (HapticOutput::new(), vec!["haptic".to_owned()]);
    let mut want = Vec::new();
    for ms in 0..400u64 {
        let t = ms * 1000 + 7; // the device's clock is not the station's
        if let Some(f_n) = force_at(ms) {
            rust.heard(t, Force { f_n });
            args.push(format!("{t}={f_n:?}"));
        }
        want.push(rust.at(t));
        args.push(t.to_string());
    }
    let got = floats(&bridge_example(&args));
    assert_eq!(got, want);
    assert!(want[..80].iter().any(|&f| f > 1.0), "the force was on");
    assert_eq!(
        want[80 + SILENCE_US as usize / 1000 + 8],
        0.0,
        "0 after the deadline"
    );
    assert!(want[330] > 0.0, "a shorter gap keeps the force");

    // A robot controller ticking every 5 ms for 500 ms, its tool lagging the target; commands
    // except in 100–250 ms.
    let (mut rust, mut args) = (RobotTarget::new(), vec!["robot".to_owned()]);
    let (mut x_mm, mut want) = (-5.0f64, Vec::new());
    for tick in 0..100u64 {
        let t = tick * 5000 + 3;
        if !(20..50).contains(&tick) {
            let x_cmd_mm = (tick as f64 * 0.1).sin() * 4.0;
            rust.heard(t, Command { x_cmd_mm });
            args.push(format!("{t}={x_cmd_mm:?}"));
        }
        let target = rust.at(t, x_mm);
        args.push(format!("{t}@{x_mm:?}"));
        want.push(target);
        x_mm += 0.3 * (target - x_mm);
    }
    let got = floats(&bridge_example(&args));
    assert_eq!(got, want);
    let held = &want[31..50];
    assert!(held.iter().all(|&x| x == held[0]), "held: {held:?}");
}

#[test]
fn the_python_snippet_matches_the_rust_codec_and_the_doc() {
    let script = docs_dir().join("bridge_example.py");
    let text = std::fs::read_to_string(&script).unwrap();
    let doc = std::fs::read_to_string(docs_dir().join("BRIDGE.md")).unwrap();
    assert!(
        doc.contains(&format!("```python\n{text}```")),
        "docs/BRIDGE.md must include docs/bridge_example.py verbatim"
    );
    let python = |args: &[&str]| {
        std::process::Command::new("python3")
            .arg(&script)
            .args(args)
            .output()
    };
    if !python3_runs() {
        return;
    }
    let run = |args: &[&str]| {
        let out = python(args).unwrap();
        assert!(
            out.status.success(),
            "python3 {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap().trim().to_owned()
    };
    let cases = [
        Payload::Stylus(Stylus {
            x_mm: -4.5,
            v_mm_s: 0.1,
        }),
        Payload::Force(Force { f_n: 1.0 / 3.0 }),
        Payload::RobotState(RobotState {
            x_mm: 6.25,
            v_mm_s: -1e-7,
            f_n: 2.9,
        }),
        Payload::Command(Command { x_cmd_mm: -5.0 }),
    ];
    for (n, payload) in cases.into_iter().enumerate() {
        let p = Packet {
            seq: u64::MAX - n as u64,
            t_us: 1_234_567 + n as u64,
            payload,
        };
        let bytes = encode(&p);
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        let values: Vec<f64> = match payload {
            Payload::Stylus(s) => vec![s.x_mm, s.v_mm_s],
            Payload::Force(f) => vec![f.f_n],
            Payload::RobotState(r) => vec![r.x_mm, r.v_mm_s, r.f_n],
            Payload::Command(c) => vec![c.x_cmd_mm],
        };
        // Rust → Python.
        let got = run(&["unpack", &hex]);
        let words: Vec<&str> = got.split_whitespace().collect();
        let kind = payload.kind();
        assert_eq!(words[0], kind.name(), "{got}");
        assert_eq!(words[1], p.seq.to_string());
        assert_eq!(words[2], p.t_us.to_string());
        let parsed: Vec<f64> = words[3..].iter().map(|w| w.parse().unwrap()).collect();
        assert_eq!(parsed, values, "{got}");
        // Python → Rust, byte for byte.
        let mut args = vec![
            "pack".to_owned(),
            kind.name().to_owned(),
            p.seq.to_string(),
            p.t_us.to_string(),
        ];
        args.extend(values.iter().map(|v| format!("{v:?}")));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_eq!(run(&args), hex);
        assert_eq!(decode(&bytes, kind, &Limits::WIRE), Ok(p));
    }
    // The snippet refuses what the decoder refuses on structure and finiteness.
    let nan = encode(&Packet {
        seq: 1,
        t_us: 0,
        payload: Payload::Force(Force { f_n: f64::NAN }),
    });
    let hex: String = nan.iter().map(|b| format!("{b:02x}")).collect();
    let out = python(&["unpack", &hex]).unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("Force.f_n is nan"));
}
