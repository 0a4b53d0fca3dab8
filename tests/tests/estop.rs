//! The e-stop's authority and the re-engagement over the real stations (QUIC on loopback, the
//! HTTP APIs), the test playing the master's haptic device over the UDP bridge so that it
//! places the stylus where the scenario needs it (docs/ARCHITECTURE.md#e-stop-and-re-engagement):
//!
//! 1. the stylus presses 4 mm into the slave's simulated foam and holds;
//! 2. `POST /api/estop` on the master latches it; `POST /api/estop/reset` on the **slave**
//!    lets nothing go: while the stylus drifts 18 mm deeper the slave's target stays exactly
//!    where it was, its tool does not move, and both statuses report the master's latch;
//! 3. `POST /api/estop/reset` on the master with the stylus 18 mm from the slave: the slave
//!    waits for alignment (both statuses say so, with the distance), its force stays within its
//!    level before the e-stop + 0.5 N and no limit acts;
//! 4. the stylus comes back: the slave re-engages within 1 mm and follows it out, its target
//!    never faster than the speed limit.
//!
//! Every wait polls with a deadline; every child is killed when its guard drops. What is
//! asserted is positions, forces and counts, never timings.

use serde_json::Value;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{http_addr, log_field, master_exe, start_master, start_slave, Process};
use teleop_wire::bridge::{encode, Packet, Payload, Stylus};

const WAIT: Duration = Duration::from_secs(30);
/// Where the stylus holds in the foam (surface at 0), mm.
const PRESS_MM: f64 = 4.0;
/// How far the stylus drifts from the slave while latched, mm.
const AWAY_MM: f64 = 18.0;
/// The slave's speed limit (`[station.safety] speed_max_mm_s`), mm/s, and its loop period, s.
const SPEED_MAX_MM_S: f64 = 92.0;
const SLAVE_DT_S: f64 = 0.005;

/// The simulated hand on the master's device: the stylus moves towards `goal_mm` at
/// `speed_mm_s`, sent to the master's bridge every millisecond from a thread of its own.
struct Hand {
    state: Arc<Mutex<(f64, f64, f64)>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Hand {
    fn start(sock: UdpSocket, x0_mm: f64) -> Hand {
        let state = Arc::new(Mutex::new((x0_mm, x0_mm, 0.0)));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, halt) = (state.clone(), stop.clone());
        sock.set_nonblocking(true).unwrap();
        let thread = std::thread::spawn(move || {
            let start = Instant::now();
            let (mut last, mut seq, mut buf) = (Instant::now(), 0u64, [0u8; 256]);
            while !halt.load(Ordering::Relaxed) {
                while sock.recv(&mut buf).is_ok() {} // the rendered forces: not needed
                let dt = last.elapsed().as_secs_f64().max(1e-6);
                last = Instant::now();
                let (x, v) = {
                    let mut st = s.lock().unwrap();
                    let (x, goal, speed) = *st;
                    let step = (goal - x).clamp(-speed * dt, speed * dt);
                    st.0 = x + step;
                    (st.0, step / dt)
                };
                seq += 1;
                let p = Packet {
                    seq,
                    t_us: start.elapsed().as_micros() as u64,
                    payload: Payload::Stylus(Stylus {
                        x_mm: x,
                        v_mm_s: v.clamp(-500.0, 500.0),
                    }),
                };
                let _ = sock.send(&encode(&p));
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        Hand {
            state,
            stop,
            thread: Some(thread),
        }
    }

    /// Moves the stylus to `goal_mm` at `speed_mm_s` from now on.
    fn move_to(&self, goal_mm: f64, speed_mm_s: f64) {
        let mut st = self.state.lock().unwrap();
        st.1 = goal_mm;
        st.2 = speed_mm_s;
    }

    fn x_mm(&self) -> f64 {
        self.state.lock().unwrap().0
    }

    /// Waits until the stylus is at its goal.
    fn arrive(&self) {
        let deadline = Instant::now() + WAIT;
        while {
            let st = self.state.lock().unwrap();
            st.0 != st.1
        } {
            assert!(Instant::now() < deadline, "the stylus never arrived");
            std::thread::sleep(Duration::from_millis(10));
        }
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

struct Station {
    process: Process,
    base: String,
    token: String,
}

/// `(status, body)` of one request to `url`.
fn call(method: &str, url: &str, token: Option<&str>) -> (u16, String) {
    let mut req = ureq::request(method, url).timeout(Duration::from_secs(10));
    if let Some(t) = token {
        req = req.set("Authorization", &format!("Bearer {t}"));
    }
    match req.call() {
        Ok(r) => (r.status(), r.into_string().unwrap()),
        Err(ureq::Error::Status(code, r)) => (code, r.into_string().unwrap()),
        Err(e) => panic!("{method} {url}: {e}"),
    }
}

impl Station {
    fn status(&self) -> Value {
        let (code, body) = call("GET", &format!("{}/api/status", self.base), None);
        assert_eq!(code, 200, "{body}");
        serde_json::from_str(&body).unwrap()
    }

    fn post(&self, path: &str) -> Value {
        let url = format!("{}/api/{path}", self.base);
        let (code, body) = call("POST", &url, Some(&self.token));
        assert_eq!(code, 200, "POST {path}: {body}");
        serde_json::from_str(&body).unwrap()
    }

    /// Polls the status until `pred` holds; panics with the last one after [`WAIT`].
    fn wait_for(&self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + WAIT;
        loop {
            let s = self.status();
            if pred(&s) {
                return s;
            }
            assert!(
                Instant::now() < deadline,
                "{what}: not within {WAIT:?}; last status: {s}\n{}",
                self.process.stderr().join("\n")
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{} is not a number: {v}", path.join(".")))
}

/// The stylus to `x_mm` at `speed_mm_s`, and the slave's target after it. A stall of this
/// loaded machine longer than the watchdog's hold (the test's hand thread, or a station's
/// loop) makes the slave wait for alignment, as it must; then the hand does what an operator
/// does: back to where the slave holds, and on again once it follows.
fn follow_to(hand: &Hand, slave: &Station, x_mm: f64, speed_mm_s: f64) {
    for _ in 0..5 {
        hand.move_to(x_mm, speed_mm_s);
        hand.arrive();
        let s = slave.wait_for("the slave to follow or wait", |v| {
            (num(v, &["sample", "x_cmd_mm"]) - x_mm).abs() < 1e-9
                || v["safety"]["engagement"] == "waiting for alignment"
        });
        if s["safety"]["engagement"] == "following" {
            return;
        }
        eprintln!("the slave waits for alignment (a stall?): the hand goes back to it");
        hand.move_to(num(&s, &["sample", "x_cmd_mm"]), 5.0);
        hand.arrive();
        slave.wait_for("re-aligned", |v| v["safety"]["engagement"] == "following");
    }
    panic!("the slave never followed the stylus to {x_mm} mm");
}

/// The origins of the latches a status names.
fn origins(v: &Value) -> Vec<String> {
    v["safety"]["estop_latches"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|l| Some(l["origin"].as_str()?.to_string()))
                .collect()
        })
        .unwrap_or_default()
}

/// A slave (simulated foam) with a generated token and a master whose device is `hand`'s
/// socket over the bridge, both with their HTTP APIs on free ports.
fn start_pair(dir: &Path, hand: &UdpSocket) -> (Station, Station, SocketAddr) {
    let _ = master_exe(); // built before the slave's clock runs
    let http = ["--http", "127.0.0.1:0", "--duration-s", "300"];
    let (slave, quic) = start_slave(dir, "127.0.0.1:0", &http, WAIT);
    let line = slave
        .stdout_line(WAIT, |l| l.starts_with("api token: "))
        .expect("the slave's token");
    let slave_base = format!("http://{}", http_addr(&slave, WAIT));
    std::fs::write(
        dir.join("master.token"),
        "0123456789abcdef0123456789abcdef\n",
    )
    .unwrap();
    // This test is about who may release an e-stop and how the slave re-engages, in the
    // stylus's own frame: the first-contact re-index (its offset between the stylus and the
    // commands) is off here; with it, the cores' tests cover the e-stop
    // (master-core/tests/estop.rs).
    std::fs::write(
        dir.join("master.toml"),
        format!(
            "[station]\nreindex = false\n\n[devices]\nkind = \"udp\"\n\n[devices.udp]\nbind = \"127.0.0.1:0\"\npeer = \"{}\"\n\
             timeout_ms = 250.0\n",
            hand.local_addr().unwrap()
        ),
    )
    .unwrap();
    let mut args = vec![
        "--config",
        "master.toml",
        "--api-token-file",
        "master.token",
    ];
    args.extend_from_slice(&http);
    let master = start_master(dir, &quic.to_string(), &args);
    let bridge = master
        .stderr_line(WAIT, |l| l.contains("device bridge open"))
        .unwrap_or_else(|| panic!("no bridge:\n{}", master.stderr().join("\n")));
    let bridge: SocketAddr = log_field(&bridge, "bind").unwrap().parse().unwrap();
    let master_base = format!("http://{}", http_addr(&master, WAIT));
    (
        Station {
            process: slave,
            base: slave_base,
            token: line["api token: ".len()..].trim().to_string(),
        },
        Station {
            process: master,
            base: master_base,
            token: "0123456789abcdef0123456789abcdef".into(),
        },
        bridge,
    )
}

#[test]
fn the_slaves_reset_never_lets_the_masters_estop_go_and_a_reset_18_mm_away_waits_for_alignment() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let (slave, master, bridge) = start_pair(dir.path(), &sock);
    sock.connect(bridge).unwrap();
    let hand = Hand::start(sock, -5.0);
    master.wait_for("the link", |v| v["link"]["connected"] == true);

    // 1. Into the foam, 4 mm, and hold until the tool is there and settled.
    follow_to(&hand, &slave, PRESS_MM, 2.0);
    slave.wait_for("the tool at 4 mm", |v| {
        (num(v, &["sample", "x_s_mm"]) - PRESS_MM).abs() < 0.05
    });
    std::thread::sleep(Duration::from_secs(1));
    let settle = Instant::now();
    let mut f_before = f64::MIN;
    while settle.elapsed() < Duration::from_millis(500) {
        f_before = f_before.max(num(&slave.status(), &["sample", "f_s_n"]));
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(f_before > 0.2, "no contact force: {f_before} N");

    // 2. The master's e-stop; the slave's reset lets nothing go.
    master.post("estop");
    for st in [&master, &slave] {
        st.wait_for("the master's latch on both", |v| {
            origins(v) == ["master"] && v["safety"]["estop_latched"] == true
        });
    }
    let held = slave.status();
    let (target, tool) = (
        num(&held, &["sample", "x_cmd_mm"]),
        num(&held, &["sample", "x_s_mm"]),
    );
    let limits_before = num(&held, &["safety", "limits_hit"]);
    let answer = slave.post("estop/reset");
    assert!(
        answer["detail"].as_str().unwrap().contains("master"),
        "{answer}"
    );
    hand.move_to(PRESS_MM + AWAY_MM, 10.0);
    let (mut moved_target, mut moved_tool, mut polls) = (0.0f64, 0.0f64, 0);
    let watch = Instant::now();
    while watch.elapsed() < Duration::from_secs(3) {
        let (s, m) = (slave.status(), master.status());
        for v in [&s, &m] {
            assert_eq!(origins(v), ["master"], "{}", v["safety"]);
        }
        moved_target = moved_target.max((num(&s, &["sample", "x_cmd_mm"]) - target).abs());
        moved_tool = moved_tool.max((num(&s, &["sample", "x_s_mm"]) - tool).abs());
        polls += 1;
        std::thread::sleep(Duration::from_millis(50));
    }
    hand.arrive();
    println!(
        "master e-stop + slave reset: the stylus went {AWAY_MM} mm deeper; over {polls} polls \
         the slave's target moved {moved_target:.4} mm, its tool {moved_tool:.4} mm; both latched"
    );
    assert_eq!(moved_target, 0.0, "the slave's target moved");
    assert!(moved_tool < 0.05, "the slave's tool moved {moved_tool} mm");

    // 3. The master's reset, the stylus 18 mm away: the slave waits for alignment.
    master.post("estop/reset");
    for st in [&master, &slave] {
        st.wait_for("no latch, waiting for alignment", |v| {
            v["safety"]["estop_latched"] == false
                && v["safety"]["engagement"] == "waiting for alignment"
                && v["safety"]["alignment_distance_mm"]
                    .as_f64()
                    .is_some_and(|d| (d - AWAY_MM).abs() < 0.5)
        });
    }
    let mut f_max = f64::MIN;
    let watch = Instant::now();
    while watch.elapsed() < Duration::from_secs(3) {
        let s = slave.status();
        assert_eq!(s["safety"]["engagement"], "waiting for alignment", "{s}");
        assert_eq!(
            num(&s, &["sample", "x_cmd_mm"]),
            target,
            "moved while waiting"
        );
        f_max = f_max.max(num(&s, &["sample", "f_s_n"]));
        std::thread::sleep(Duration::from_millis(50));
    }
    let limits = num(&slave.status(), &["safety", "limits_hit"]) - limits_before;
    println!(
        "reset 18 mm away: {f_before:.3} N before the e-stop, at most {f_max:.3} N while \
         waiting, {limits} limit hits"
    );
    assert!(
        f_max <= f_before + 0.5,
        "{f_max} N while waiting, {f_before} N before"
    );
    assert_eq!(limits, 0.0, "limits acted while waiting");

    // 4. Back to the slave: it re-engages within 1 mm and follows the stylus out 3 mm.
    hand.move_to(target, 5.0);
    let engaged = slave.wait_for("following again", |v| {
        v["safety"]["engagement"] == "following"
    });
    let x_hand = hand.x_mm();
    assert!(
        (x_hand - target).abs() <= 1.0 + 5.0 * 0.1,
        "engaged with the stylus {} mm away",
        x_hand - target
    );
    assert_eq!(engaged["safety"]["align_mm"], Value::Null);
    follow_to(&hand, &slave, target - 3.0, 10.0);
    let (code, body) = call(
        "GET",
        &format!("{}/api/history?seconds=10", slave.base),
        None,
    );
    assert_eq!(code, 200);
    let h: Value = serde_json::from_str(&body).unwrap();
    let samples: Vec<(f64, f64)> = h["samples"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|s| Some((s["t_s"].as_f64()?, s["x_cmd_mm"].as_f64()?)))
        .collect();
    let mut speed_max = 0.0f64;
    for w in samples.windows(2) {
        let ticks = ((w[1].0 - w[0].0) / SLAVE_DT_S).round().max(1.0);
        let step = (w[1].1 - w[0].1).abs();
        assert!(
            step <= ticks * SPEED_MAX_MM_S * SLAVE_DT_S + 1e-9,
            "the target moved {step} mm in {ticks} ticks"
        );
        speed_max = speed_max.max(step / (ticks * SLAVE_DT_S));
    }
    println!("re-engaged: the target at most {speed_max:.1} mm/s over the last 10 s");
    drop(hand);
}
