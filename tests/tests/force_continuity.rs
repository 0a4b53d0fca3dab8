//! Force and command continuity across a station's lifecycle (issue 11), over the real
//! stations on loopback, read where a device would read them: at the bridge (docs/BRIDGE.md).
//!
//! - **Slave restarted in contact.** A master with `[devices] kind = "udp"` whose haptic
//!   device is this test (a thread sending `Stylus` packets at ~1 kHz that presses into the
//!   slave's simulated foam and records every `Force` packet); the slave is SIGKILLed while
//!   the force is ≥ 1 N and a new one started on the same port at once, ten times over one
//!   master. Its stale window is 3 s here (`stale_after_ms`, default 250 ms), so that every new
//!   session comes up while the old force is still on — the case that jumped to 0 in one tick
//!   when the master built a new core per session. Asserted: every restart was inside the
//!   window (the master never logged its link stale), and no step between consecutive `Force`
//!   packets exceeds the slew limit (500 N/s: 0.5 N per 1 ms tick).
//! - **Master stopped in contact**, by SIGINT and by SIGTERM: from the signal, the device sees
//!   the force ramp to exactly 0 N within 50 ms (wall clock, measured on the real socket: the
//!   bound the issue gives), every step within the slew limit, and a zero as the last packet.
//! - **The slave's commands stay in its workspace** (`[station.safety] workspace_mm`, ±50 mm)
//!   with a robot that reports its tool at 89.5 mm: the first command is the workspace's edge,
//!   and none ever leaves it; on SIGINT the slave says it holds and its last command repeats
//!   the target (the hold itself is tested in virtual time, `slave-core/tests`).
//!
//! The figures are printed for docs/RELIABILITY.md. Every loop is bounded in count and time.

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{bridge_addr, log_field, start_master, start_slave, udp_device_config, Process};
use teleop_wire::bridge::{
    decode, encode, Command, Force, Kind, Limits, Packet, Payload, RobotState, Stylus,
};

const WAIT: Duration = Duration::from_secs(30);
/// The master's slew limit per 1 ms tick at its defaults (500 N/s), N.
const SLEW_N_PER_TICK: f64 = 0.5;
/// The bound on the stop ramp, ms.
const STOP_BOUND_MS: f64 = 50.0;
/// The force that counts as "in contact" for these tests, N (the held stylus gives ~2 N).
const CONTACT_N: f64 = 1.0;

/// The live tests run one at a time: each needs a steady 1 kHz device on a 2-core machine.
static LIVE: Mutex<()> = Mutex::new(());

fn live() -> MutexGuard<'static, ()> {
    LIVE.lock().unwrap_or_else(|p| p.into_inner())
}

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

/// Sends `sig` (`-INT`, `-TERM`) to `p`.
fn signal(p: &Process, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &p.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success(), "kill {sig} failed");
}

/// One `Force` packet as the test's device received it.
#[derive(Debug, Clone, Copy)]
struct Felt {
    at: Instant,
    seq: u64,
    f_n: f64,
}

/// The test's haptic device: a thread that sends a `Stylus` packet about every millisecond
/// along `path` (stylus position in mm, s after the start) and records every `Force`.
struct Hand {
    socket: Arc<UdpSocket>,
    felt: Arc<Mutex<Vec<Felt>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Hand {
    fn bind() -> Hand {
        Hand {
            socket: Arc::new(UdpSocket::bind("127.0.0.1:0").unwrap()),
            felt: Arc::default(),
            stop: Arc::default(),
            thread: None,
        }
    }

    fn addr(&self) -> SocketAddr {
        self.socket.local_addr().unwrap()
    }

    /// Starts talking to the station's end of the bridge at `station`.
    fn start(&mut self, station: SocketAddr, path: fn(f64) -> f64) {
        self.socket.connect(station).unwrap();
        // A receive waits at most ~1 ms (the kernel rounds it up to its tick when idle).
        self.socket
            .set_read_timeout(Some(Duration::from_millis(1)))
            .unwrap();
        let (socket, felt, stop) = (
            Arc::clone(&self.socket),
            Arc::clone(&self.felt),
            Arc::clone(&self.stop),
        );
        self.thread = Some(std::thread::spawn(move || {
            let start = Instant::now();
            let period = Duration::from_millis(1);
            let (mut next, mut seq) = (start, 0u64);
            let mut buf = [0u8; 256];
            // Bounded: the test stops it, or 10 minutes pass.
            while !stop.load(Ordering::Relaxed) && start.elapsed() < Duration::from_secs(600) {
                let now = Instant::now();
                if now >= next {
                    let t_s = (now - start).as_secs_f64();
                    let (x, ahead) = (path(t_s), path(t_s + 0.001));
                    seq += 1;
                    let p = Packet {
                        seq,
                        t_us: (t_s * 1e6) as u64,
                        payload: Payload::Stylus(Stylus {
                            x_mm: x,
                            v_mm_s: (ahead - x) / 0.001,
                        }),
                    };
                    // A closed station port answers with ICMP: counted by nobody, harmless.
                    let _ = socket.send(&encode(&p));
                    next = (next + period).max(now);
                }
                if let Ok(n) = socket.recv(&mut buf) {
                    let p = decode(&buf[..n], Kind::Force, &Limits::WIRE)
                        .unwrap_or_else(|e| panic!("the master sent a bad Force packet: {e}"));
                    let Payload::Force(Force { f_n }) = p.payload else {
                        unreachable!("decoded as a Force")
                    };
                    felt.lock().unwrap().push(Felt {
                        at: Instant::now(),
                        seq: p.seq,
                        f_n,
                    });
                }
            }
        }));
    }

    /// Every force received so far.
    fn felt(&self) -> Vec<Felt> {
        self.felt.lock().unwrap().clone()
    }

    /// Waits up to `within` until the newest force is at least `f_n`; returns it.
    fn wait_for_force(&self, f_n: f64, within: Duration) -> Option<f64> {
        let deadline = Instant::now() + within;
        while Instant::now() < deadline {
            let newest = self.felt.lock().unwrap().last().map(|f| f.f_n);
            if newest.is_some_and(|f| f >= f_n) {
                return newest;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Hand {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The largest change between two consecutively numbered `Force` packets, N, and how many
/// pairs were compared and how many numbers were missing (lost on loopback: not compared).
fn largest_step(felt: &[Felt]) -> (f64, usize, u64) {
    let (mut max, mut pairs, mut gaps) = (0.0f64, 0, 0);
    for w in felt.windows(2) {
        if w[1].seq == w[0].seq + 1 {
            max = max.max((w[1].f_n - w[0].f_n).abs());
            pairs += 1;
        } else {
            gaps += w[1].seq.saturating_sub(w[0].seq + 1);
        }
    }
    (max, pairs, gaps)
}

/// From −5 mm into the foam (surface at 0) at 4 mm/s, then held 5 mm deep (~2 N).
fn press(t_s: f64) -> f64 {
    (-5.0 + 4.0 * t_s).min(5.0)
}

/// A master for 600 s whose haptic device is `hand`, connecting to `slave`, with `station`
/// (TOML keys of `[station]`) in its file.
fn master_with_hand(dir: &Path, hand: &mut Hand, slave: &str, station: &str) -> Process {
    let cfg = udp_device_config(
        dir,
        "master.toml",
        hand.addr(),
        250.0,
        &format!("[station]\n{station}\n"),
    );
    let master = start_master(dir, slave, &["--config", &cfg, "--duration-s", "600"]);
    hand.start(bridge_addr(&master, WAIT), press);
    master
        .stderr_line(WAIT, |l| l.contains("the slave said hello"))
        .unwrap_or_else(|| panic!("{}", master.stderr().join("\n")));
    master
}

#[test]
fn a_slave_killed_and_restarted_in_contact_never_makes_the_force_step_beyond_the_slew_limit() {
    let _one_at_a_time = live();
    let dir = certs_dir();
    let d = dir.path();
    let (mut slave, addr) = start_slave(d, "127.0.0.1:0", &[], WAIT);
    let addr = addr.to_string();
    let mut hand = Hand::bind();
    // The re-index is off: with it, a model arriving after the restart is put at the still
    // stylus (nothing felt until the hand presses on), and this test measures force steps
    // while in contact.
    let mut master = master_with_hand(
        d,
        &mut hand,
        &addr,
        "stale_after_ms = 3000.0\nreindex = false",
    );
    const RUNS: u64 = 10;
    let mut before = Vec::new();
    let mut back_ms = Vec::new();
    let mut kills = Vec::new();
    for run in 1..=RUNS {
        // Pressed for 2 s (the new slave's model has settled), in contact, then the slave dies.
        std::thread::sleep(Duration::from_secs(2));
        let f = hand.wait_for_force(CONTACT_N, WAIT).unwrap_or_else(|| {
            panic!(
                "run {run}: never in contact:\n{}",
                master.stderr().join("\n")
            )
        });
        before.push(f);
        slave.kill();
        let killed = Instant::now();
        kills.push(killed);
        let (again, _) = start_slave(d, &addr, &[], WAIT);
        slave = again;
        let session = (run + 1).to_string();
        master
            .stderr_line(WAIT, |l| {
                l.contains("connected to the slave") && log_field(l, "session") == Some(&session)
            })
            .unwrap_or_else(|| {
                panic!("run {run}: no new session:\n{}", master.stderr().join("\n"))
            });
        back_ms.push(killed.elapsed().as_secs_f64() * 1000.0);
    }
    // Back in contact once more, so the last restart's recovery is in the record too.
    assert!(hand.wait_for_force(CONTACT_N, WAIT).is_some());
    signal(&master, "-INT");
    assert!(
        master.wait(WAIT).success(),
        "{}",
        master.stderr().join("\n")
    );
    let felt = hand.felt();
    drop(hand);
    let log = master.stderr().join("\n");
    assert!(!log.contains("panicked"), "{log}");
    assert!(
        !log.contains("no word from the slave"),
        "a restart fell outside the stale window:\n{log}"
    );
    let (max, pairs, gaps) = largest_step(&felt);
    // What each restart did to the force: its range over the 2 s after the kill.
    for (run, k) in kills.iter().enumerate() {
        let window: Vec<f64> = felt
            .iter()
            .filter(|f| f.at >= *k && f.at < *k + Duration::from_secs(2))
            .map(|f| f.f_n)
            .collect();
        eprintln!(
            "run {}: {:.2} N at the kill, then {:.2}–{:.2} N",
            run + 1,
            before[run],
            window.iter().copied().fold(f64::MAX, f64::min),
            window.iter().copied().fold(f64::MIN, f64::max)
        );
    }
    let back_max = back_ms.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "slave killed and restarted {RUNS}× in contact (force before {:.2}–{:.2} N): new \
         session ≤ {back_max:.0} ms after each kill; {pairs} force steps at the device, the \
         largest {max:.3} N (slew limit {SLEW_N_PER_TICK} N/tick); {gaps} packets lost",
        before.iter().copied().fold(f64::MAX, f64::min),
        before.iter().copied().fold(0.0, f64::max),
    );
    assert!(
        max <= SLEW_N_PER_TICK + 1e-9,
        "the force stepped {max} N in one tick"
    );
    // The record covers the runs (≥ 2 s each at ~1 kHz; a loaded machine skips ticks).
    assert!(
        pairs as u64 > RUNS * 1000,
        "only {pairs} consecutive force packets"
    );
}

/// Stops a master pressed into the foam with `sig`; asserts the ramp and the final zero and
/// returns (ms from the signal to the first 0 N, the force before it, the largest step).
fn stop_in_contact(sig: &str) -> (f64, f64, f64) {
    let _one_at_a_time = live();
    let dir = certs_dir();
    let d = dir.path();
    let (_slave, addr) = start_slave(d, "127.0.0.1:0", &[], WAIT);
    let mut hand = Hand::bind();
    let mut master = master_with_hand(d, &mut hand, &addr.to_string(), "");
    hand.wait_for_force(CONTACT_N, WAIT)
        .unwrap_or_else(|| panic!("never in contact:\n{}", master.stderr().join("\n")));
    // Held in contact for a second, then the signal.
    std::thread::sleep(Duration::from_secs(1));
    let f_before = hand.felt().last().map_or(0.0, |f| f.f_n);
    assert!(f_before >= CONTACT_N, "out of contact: {f_before} N");
    let sent = Instant::now();
    signal(&master, sig);
    assert!(
        master.wait(WAIT).success(),
        "{}",
        master.stderr().join("\n")
    );
    // Anything still on its way.
    std::thread::sleep(Duration::from_millis(50));
    let felt = hand.felt();
    drop(hand);
    let log = master.stderr().join("\n");
    assert!(log.contains("stopping: ramping the force to 0 N"), "{log}");
    let last = felt.last().expect("forces were received");
    assert_eq!(last.f_n, 0.0, "the last packet is not a zero: {last:?}");
    let zero = felt
        .iter()
        .find(|f| f.at >= sent && f.f_n == 0.0)
        .expect("a zero after the signal");
    let to_zero_ms = zero.at.duration_since(sent).as_secs_f64() * 1000.0;
    let after: Vec<&Felt> = felt.iter().filter(|f| f.at >= sent).collect();
    assert!(
        after
            .iter()
            .skip_while(|f| f.f_n != 0.0)
            .all(|f| f.f_n == 0.0),
        "the force came back after reaching 0"
    );
    let (max, _, _) = largest_step(&felt);
    assert!(
        max <= SLEW_N_PER_TICK + 1e-9,
        "the force stepped {max} N in one tick"
    );
    // The ramp in the station's own time as well: one force packet per 1 kHz tick, counted
    // from the last packet still at 90 % of the contact force to the first zero.
    let zero_idx = after.iter().position(|f| f.f_n == 0.0).unwrap();
    let ramp_start = after[..zero_idx]
        .iter()
        .rposition(|f| f.f_n >= 0.9 * f_before)
        .unwrap_or(0);
    let ramp_ticks = zero_idx - ramp_start;
    assert!(
        ramp_ticks as f64 <= STOP_BOUND_MS,
        "{sig}: the ramp took {ramp_ticks} ticks (1 ms each) to reach 0 N"
    );
    assert!(
        to_zero_ms <= STOP_BOUND_MS,
        "{sig}: the force reached 0 N {to_zero_ms:.1} ms after the signal"
    );
    let ramp = after.iter().take_while(|f| f.f_n != 0.0).count();
    eprintln!(
        "master {sig} in contact ({f_before:.2} N): 0 N at the device {to_zero_ms:.1} ms after \
         the signal, the ramp {ramp_ticks} ticks, {ramp} packets after the signal, largest \
         step {max:.3} N, last packet 0 N"
    );
    (to_zero_ms, f_before, max)
}

#[test]
fn a_master_stopped_by_sigint_in_contact_ramps_the_force_to_zero_within_50_ms_and_ends_on_zero() {
    stop_in_contact("-INT");
}

#[test]
fn a_master_stopped_by_sigterm_in_contact_ramps_the_force_to_zero_within_50_ms_and_ends_on_zero() {
    stop_in_contact("-TERM");
}

#[test]
fn the_slave_never_commands_outside_its_workspace_and_holds_when_stopped() {
    let _one_at_a_time = live();
    let dir = certs_dir();
    let d = dir.path();
    let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
    let cfg = udp_device_config(d, "slave.toml", robot.local_addr().unwrap(), 250.0, "");
    let (mut slave, quic) = start_slave(d, "127.0.0.1:0", &["--config", &cfg], WAIT);
    robot.connect(bridge_addr(&slave, WAIT)).unwrap();
    robot
        .set_read_timeout(Some(Duration::from_millis(1)))
        .unwrap();
    let _master = start_master(d, &quic.to_string(), &["--duration-s", "600"]);
    // The tool reported at 89.5 mm (inside the bridge's accepted ±100 mm, outside the ±50 mm
    // workspace) for 1 s after the first command, then following the commands with a
    // first-order lag; 3 s after the first command the slave is stopped while the robot goes
    // on reporting.
    const OUTSIDE_MM: f64 = 89.5;
    let (mut x_mm, mut seq) = (OUTSIDE_MM, 0u64);
    let mut commands: Vec<f64> = Vec::new();
    let mut buf = [0u8; 256];
    let start = Instant::now();
    let (mut first_at, mut stopped_at) = (None::<Instant>, None::<Instant>);
    while start.elapsed() < WAIT + WAIT
        && stopped_at.is_none_or(|t| t.elapsed() < Duration::from_secs(1))
    {
        seq += 1;
        let state = RobotState {
            x_mm,
            v_mm_s: 0.0,
            f_n: 0.0,
        };
        let p = Packet {
            seq,
            t_us: seq,
            payload: Payload::RobotState(state),
        };
        // Refused once the slave has exited: harmless.
        let _ = robot.send(&encode(&p));
        // A state every 5 ms; the commands that come meanwhile.
        let sent_at = Instant::now();
        while sent_at.elapsed() < Duration::from_millis(5) {
            let Ok(n) = robot.recv(&mut buf) else {
                continue;
            };
            let c = decode(&buf[..n], Kind::Command, &Limits::WIRE).unwrap();
            let Payload::Command(Command { x_cmd_mm }) = c.payload else {
                unreachable!()
            };
            commands.push(x_cmd_mm);
            let first = *first_at.get_or_insert_with(Instant::now);
            if first.elapsed() > Duration::from_secs(1) {
                x_mm += 0.5 * (x_cmd_mm - x_mm);
            }
        }
        if stopped_at.is_none() && first_at.is_some_and(|t| t.elapsed() > Duration::from_secs(3)) {
            signal(&slave, "-INT");
            stopped_at = Some(Instant::now());
        }
    }
    assert!(
        stopped_at.is_some(),
        "no command in time:\n{}",
        slave.stderr().join("\n")
    );
    assert!(slave.wait(WAIT).success(), "{}", slave.stderr().join("\n"));
    let log = slave.stderr().join("\n");
    eprintln!(
        "slave with the tool at {OUTSIDE_MM} mm: {} commands, first {:.3} mm, range [{:.3}, \
         {:.3}] mm (workspace ±50 mm); last two {:?}",
        commands.len(),
        commands[0],
        commands.iter().copied().fold(f64::MAX, f64::min),
        commands.iter().copied().fold(f64::MIN, f64::max),
        &commands[commands.len().saturating_sub(2)..]
    );
    assert!(
        commands.len() > 300,
        "only {} commands:\n{log}",
        commands.len()
    );
    // The first at the edge, or one speed-limited step (0.46 mm) in if the master's first
    // command came first.
    assert!(
        (50.0 - 0.46..=50.0).contains(&commands[0]),
        "the first command is not the workspace's edge: {}",
        commands[0]
    );
    assert!(
        commands.iter().all(|x| (-50.0..=50.0).contains(x)),
        "a command outside the workspace: {commands:?}"
    );
    // It follows the master's stylus from the edge (a watchdog hold on a loaded machine may
    // then make it wait for alignment, the re-engagement rule, before it gets all the way).
    assert!(
        commands.iter().any(|&x| x < commands[0] - 1.0),
        "the target never came back towards the master's stylus:\n{log}"
    );
    assert!(log.contains("stopping: the robot holds"), "{log}");
    let n = commands.len();
    assert_eq!(
        commands[n - 1],
        commands[n - 2],
        "the last command does not hold the target"
    );
}
