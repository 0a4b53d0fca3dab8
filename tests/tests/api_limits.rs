//! The HTTP API under attack, over the real binaries on 127.0.0.1 (issue 11): 20,000 idle
//! connections must leave `POST /api/estop` answering within 100 ms and the master running
//! (its loop ticking, a reconnect to a restarted slave working, no "Too many open files"); a
//! flood of `/api/history?seconds=60` must trip no watchdog at the slave and raise no
//! overruns at the master; a cross-origin page and a DNS-rebinding `Host` are refused on
//! reads, writes and the WebSocket upgrade, while a configured origin gets CORS for itself
//! only.
//!
//! Every load loop is bounded in count and time; the figures are printed (docs/RELIABILITY.md).
//! The one wall-clock bound asserted is the issue's: the e-stop's answer within 100 ms.

use serde_json::Value;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{http_addr, log_field, start_master, start_slave, Process};

const WAIT: Duration = Duration::from_secs(40);
const TOKEN: &str = "limits-test-token-0123456789abcdef";
/// The figure: idle connections opened against the master's API.
const IDLE_CONNECTIONS: usize = 20_000;
/// The bound on the e-stop's answer while they are held.
const ESTOP_BOUND: Duration = Duration::from_millis(100);
/// Descriptors a holder process keeps for itself beyond its idle connections.
const FD_MARGIN: u64 = 256;

/// One raw HTTP/1.1 exchange on a fresh connection (`Connection: close`): the status, the
/// headers (names lower-cased) and the body. `host` None sends the address as the Host.
struct Raw {
    status: u16,
    headers: Vec<(String, String)>,
    body: String,
}

impl Raw {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
    fn json(&self) -> Value {
        serde_json::from_str(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {:?}", self.body))
    }
}

fn raw(addr: SocketAddr, method: &str, path: &str, headers: &[(&str, &str)]) -> Raw {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(5))
        .unwrap_or_else(|e| panic!("connect {addr}: {e}"));
    // Generous: on a loaded machine the API's thread (nice 10) waits its turn.
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        req.push_str(&format!("Host: {addr}\r\n"));
    }
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    if !headers
        .iter()
        .any(|(k, _)| k.eq_ignore_ascii_case("upgrade"))
    {
        req.push_str("Connection: close\r\nContent-Length: 0\r\n");
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).unwrap();
    let mut bytes = Vec::new();
    let mut buf = [0u8; 8192];
    let upgrade = headers
        .iter()
        .any(|(k, _)| k.eq_ignore_ascii_case("upgrade"));
    loop {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                bytes.extend_from_slice(&buf[..n]);
                // An upgrade's answer (101 or a refusal) is judged by its head.
                if upgrade && bytes.windows(4).any(|w| w == b"\r\n\r\n") {
                    let head_end = bytes.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
                    let head = String::from_utf8_lossy(&bytes[..head_end]).to_lowercase();
                    let len = head
                        .lines()
                        .find_map(|l| l.strip_prefix("content-length: "))
                        .and_then(|v| v.trim().parse::<usize>().ok());
                    if head.starts_with("http/1.1 101")
                        || len.is_some_and(|n| bytes.len() >= head_end + 4 + n)
                    {
                        break;
                    }
                }
            }
            Err(e) => panic!("{method} {path} at {addr}: reading: {e}"),
        }
    }
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let mut lines = head.lines();
    let status_line = lines.next().unwrap_or_default();
    let status = status_line
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("{method} {path}: no status line in {text:?}"));
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_owned()))
        .collect();
    Raw {
        status,
        headers,
        body: body.to_owned(),
    }
}

fn status(addr: SocketAddr) -> Value {
    let r = raw(addr, "GET", "/api/status", &[]);
    assert_eq!(r.status, 200, "{}", r.body);
    r.json()
}

/// Polls `addr`'s status until `pred`, or panics after [`WAIT`] naming `what`.
fn wait_status(addr: SocketAddr, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + WAIT;
    loop {
        let s = status(addr);
        if pred(&s) {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "{what}: not within {WAIT:?}: {s}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A slave (HTTP on a free port) and a master connected to it (HTTP on a free port, the
/// token from a file, `extra` flags for both); returns them with their HTTP addresses and the
/// slave's QUIC address, once linked.
fn start_pair(
    dir: &Path,
    extra: &[&str],
    duration_s: u32,
) -> (Process, SocketAddr, Process, SocketAddr, String) {
    keygen(&dir.join("certs")).unwrap();
    std::fs::write(dir.join("api-token"), TOKEN).unwrap();
    let _ = teleop_tests::master_exe();
    let d = duration_s.to_string();
    let mut args = vec![
        "--http",
        "127.0.0.1:0",
        "--api-token-file",
        "api-token",
        "--duration-s",
        &d,
    ];
    args.extend_from_slice(extra);
    let (slave, quic) = start_slave(dir, "127.0.0.1:0", &args, WAIT);
    let slave_http = http_addr(&slave, WAIT);
    let quic = quic.to_string();
    let master = start_master(dir, &quic, &args);
    let master_http = http_addr(&master, WAIT);
    wait_status(master_http, "the master linked and measured", |v| {
        v["link"]["connected"] == true && v["loop"]["period_p50_us"].is_number()
    });
    (slave, slave_http, master, master_http, quic)
}

/// Raises this process's `RLIMIT_NOFILE` soft limit to its hard limit; returns it.
fn raise_fd_limit() -> u64 {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit read and write the plain struct passed by pointer.
    unsafe {
        assert_eq!(libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim), 0);
        lim.rlim_cur = lim.rlim_max;
        assert_eq!(libc::setrlimit(libc::RLIMIT_NOFILE, &lim), 0);
    }
    lim.rlim_cur
}

/// Descriptors `pid` holds now.
fn fd_count(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count())
}

/// `POST /api/estop` with the token on a fresh connection: the status and the time from the
/// connect to the whole answer.
fn timed_estop(addr: SocketAddr) -> (u16, Duration, String) {
    let t0 = Instant::now();
    let r = raw(
        addr,
        "POST",
        "/api/estop",
        &[("Authorization", &format!("Bearer {TOKEN}"))],
    );
    (r.status, t0.elapsed(), r.body)
}

/// Taken by each test of this file for its whole run: they measure what load does to the
/// stations, so none runs while another loads the machine (the harness runs tests in
/// parallel).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// This file's turn (a test that failed while holding it does not poison the others).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner())
}

/// The variable that makes [`hold_idle_connections`] hold connections: `ADDR COUNT`.
const HOLD_ENV: &str = "TELEOP_TEST_HOLD_CONNECTIONS";

/// Not a test of its own: run by [`twenty_thousand_idle_connections_leave_the_estop_answering_and_the_master_running`]
/// in a child process (one process's descriptors do not reach 20,000 under a hard limit of
/// 20,000). Opens `COUNT` idle connections to `ADDR` (bounded: each connect within 1 s, all
/// within 120 s, at most 200 failures), prints `held N failed F: ERROR`, and keeps them until
/// its stdin closes.
#[test]
#[ignore = "a helper process of the 20,000-connection test"]
fn hold_idle_connections() {
    let Ok(spec) = std::env::var(HOLD_ENV) else {
        return;
    };
    let (addr, count) = spec.split_once(' ').unwrap();
    let addr: SocketAddr = addr.parse().unwrap();
    let count: usize = count.parse().unwrap();
    let limit = raise_fd_limit();
    let count = count.min(limit.saturating_sub(FD_MARGIN) as usize);
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut held = Vec::with_capacity(count);
    let (mut failed, mut error) = (0usize, String::new());
    while held.len() < count && failed < 200 && Instant::now() < deadline {
        match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
            Ok(s) => held.push(s),
            Err(e) => {
                failed += 1;
                error = e.to_string();
            }
        }
    }
    println!("held {} failed {failed}: {error}", held.len());
    let mut rest = Vec::new();
    let _ = std::io::stdin().read_to_end(&mut rest);
    drop(held);
}

/// Child processes of this test binary that hold `total` idle connections to `addr` between
/// them, until dropped.
struct Holders(Vec<std::process::Child>);

impl Holders {
    fn start(addr: SocketAddr, total: usize, processes: usize) -> (Holders, usize, String) {
        use std::io::BufRead;
        let exe = std::env::current_exe().unwrap();
        let mut children = Vec::new();
        for k in 0..processes {
            let n = total / processes + usize::from(k < total % processes);
            let child = std::process::Command::new(&exe)
                .args([
                    "--exact",
                    "hold_idle_connections",
                    "--ignored",
                    "--nocapture",
                ])
                .args(["--test-threads", "1"])
                .env(HOLD_ENV, format!("{addr} {n}"))
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            children.push(child);
        }
        let (mut held, mut notes) = (0, String::new());
        for c in &mut children {
            let out = std::io::BufReader::new(c.stdout.take().unwrap());
            // libtest writes `test NAME ... ` before the test's own output, on the same line.
            let line = out
                .lines()
                .map_while(Result::ok)
                .find_map(|l| l.find("held ").map(|at| l[at..].to_owned()))
                .expect("a holder reports what it holds");
            held += line["held ".len()..]
                .split_whitespace()
                .next()
                .and_then(|n| n.parse::<usize>().ok())
                .unwrap();
            notes.push_str(&line);
            notes.push_str("; ");
        }
        (Holders(children), held, notes)
    }
}

impl Drop for Holders {
    fn drop(&mut self) {
        for c in &mut self.0 {
            drop(c.stdin.take());
            let _ = c.wait();
        }
    }
}

#[test]
fn twenty_thousand_idle_connections_leave_the_estop_answering_and_the_master_running() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (slave, _, mut master, master_http, quic) = start_pair(dir.path(), &[], 300);
    let master_fds_before = fd_count(master.id());
    let t0 = Instant::now();
    let (holders, held, notes) = Holders::start(master_http, IDLE_CONNECTIONS, 2);
    let master_fds = fd_count(master.id());
    println!(
        "{held} idle connections opened in {:.1} s ({notes}); the master holds {master_fds} \
         descriptors ({master_fds_before} before)",
        t0.elapsed().as_secs_f64()
    );
    assert!(
        held >= IDLE_CONNECTIONS * 99 / 100,
        "only {held} of {IDLE_CONNECTIONS} connections opened: {notes}"
    );

    // The e-stop answers within the bound, three times in a row (each a fresh connection).
    let mut answers = Vec::new();
    for _ in 0..3 {
        let (code, took, body) = timed_estop(master_http);
        println!("POST /api/estop with {held} idle connections: {code} in {took:.1?}");
        assert_eq!(code, 200, "{body}");
        answers.push(took);
    }
    let worst = answers.iter().max().copied().unwrap();
    assert!(
        worst <= ESTOP_BOUND,
        "the e-stop answered in {worst:?} (> {ESTOP_BOUND:?}): {answers:?}"
    );
    let s = wait_status(master_http, "the e-stop latched", |v| {
        v["safety"]["estop_latched"] == true
    });
    let t1 = s["sample"]["t_s"].as_f64().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let t2 = status(master_http)["sample"]["t_s"].as_f64().unwrap();
    assert!(
        t2 > t1,
        "the master's loop stopped publishing: t_s {t1} then {t2}"
    );

    // A reconnect needs a new socket: the slave is killed and restarted on the same port,
    // with the connections still held.
    let mut slave = slave;
    slave.kill();
    let (slave2, _) = start_slave(
        dir.path(),
        &quic,
        &["--http", "off", "--duration-s", "120"],
        WAIT,
    );
    let back = master.stderr_line(WAIT, |l| {
        l.contains("connected to the slave") && log_field(l, "session") == Some("2")
    });
    let log = master.stderr().join("\n");
    assert!(back.is_some(), "no second session:\n{log}");
    assert!(!log.contains("Too many open files"), "{log}");
    let master_fds_after = fd_count(master.id());
    println!("after the reconnect the master holds {master_fds_after} descriptors");
    assert!(
        master_fds_after < 1_000,
        "the master holds {master_fds_after} descriptors with {held} idle connections open"
    );
    wait_status(master_http, "the master linked again", |v| {
        v["link"]["connected"] == true && v["session"]["number"] == 2
    });
    drop(holders);
    drop(slave2);
    master.kill();
}

/// One flooding client: while `on`, `GET /api/history?seconds=60` in a loop on one
/// keep-alive connection to each of `targets` in turn, reading and discarding each body;
/// until `until`. Returns the count of answers per status (0: the connection failed).
fn flood(
    targets: &[SocketAddr],
    on: &AtomicBool,
    until: Instant,
) -> std::collections::BTreeMap<u16, u64> {
    // The clients stand for other machines: on this one they must not take the CPU from the
    // stations, or the test would measure the load generator, not the server. SCHED_IDLE,
    // and raw reads of whole buffers: as little of the generator's own work as can be.
    run_as_idle_load();
    let mut conns: Vec<Option<KeptAlive>> = targets.iter().map(|_| None).collect();
    let mut counts = std::collections::BTreeMap::new();
    let mut i = 0usize;
    // Bounded in time and count.
    while Instant::now() < until && i < 1_000_000 {
        if !on.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(5));
            continue;
        }
        let k = i % targets.len();
        i += 1;
        let conn = &mut conns[k];
        if conn.is_none() {
            *conn = KeptAlive::connect(targets[k]);
        }
        let code = match conn.as_mut().map(|c| c.get("/api/history?seconds=60")) {
            Some(Some(code)) => code,
            _ => {
                *conn = None;
                0
            }
        };
        *counts.entry(code).or_insert(0) += 1;
    }
    counts
}

/// A kept-alive HTTP/1.1 connection that reads answers into one reused buffer and keeps
/// nothing of them but the status.
struct KeptAlive {
    stream: TcpStream,
    host: String,
    buf: Vec<u8>,
}

impl KeptAlive {
    fn connect(addr: SocketAddr) -> Option<KeptAlive> {
        let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).ok()?;
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .ok()?;
        Some(KeptAlive {
            stream,
            host: addr.to_string(),
            buf: vec![0; 256 * 1024],
        })
    }

    /// `GET path`: the answer's status, once its whole body was read; `None` if the
    /// connection failed or was closed.
    fn get(&mut self, path: &str) -> Option<u16> {
        let req = format!("GET {path} HTTP/1.1\r\nHost: {}\r\n\r\n", self.host);
        self.stream.write_all(req.as_bytes()).ok()?;
        let mut have = 0;
        let head_end = loop {
            let n = self.stream.read(&mut self.buf[have..]).ok()?;
            if n == 0 {
                return None;
            }
            have += n;
            if let Some(p) = self.buf[..have].windows(4).position(|w| w == b"\r\n\r\n") {
                break p + 4;
            }
            if have == self.buf.len() {
                return None;
            }
        };
        let head = String::from_utf8_lossy(&self.buf[..head_end]).to_ascii_lowercase();
        let status = head.split_whitespace().nth(1)?.parse().ok()?;
        let length: usize = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length:"))?
            .trim()
            .parse()
            .ok()?;
        let mut left = (head_end + length).saturating_sub(have);
        while left > 0 {
            let n = self.stream.read(&mut self.buf).ok()?;
            if n == 0 {
                return None;
            }
            left = left.saturating_sub(n);
        }
        Some(status)
    }
}

/// `SCHED_IDLE` for the calling thread: it runs only when nothing else wants the CPU and is
/// preempted at once by any other thread's wake-up (Linux; no privilege needed).
fn run_as_idle_load() {
    // SAFETY: sched_param is plain data; pid 0 is the calling thread.
    let rc = unsafe {
        let param = libc::sched_param { sched_priority: 0 };
        libc::sched_setscheduler(0, libc::SCHED_IDLE, &param)
    };
    assert_eq!(rc, 0, "SCHED_IDLE: {}", std::io::Error::last_os_error());
}

/// `(master overruns, slave watchdog trips)` now.
fn counters(master: SocketAddr, slave: SocketAddr) -> [u64; 2] {
    let m = status(master)["loop"]["overruns"].as_u64().unwrap();
    let s = status(slave)["safety"]["watchdog_trips"].as_u64().unwrap();
    [m, s]
}

#[test]
fn a_history_flood_trips_no_watchdog_and_raises_no_overruns() {
    let _turn = one_at_a_time();
    const CLIENTS: usize = 24;
    /// Quiet and flooded windows alternate (quiet first in even rounds, flooded first in odd
    /// ones), so that what the rest of a shared machine does weighs on both alike: 8 rounds
    /// of 2 s each way, 16 s of flood in all.
    const ROUNDS: usize = 8;
    const WINDOW: Duration = Duration::from_secs(2);
    /// After a flooded window, before the next is counted: the answers in flight end.
    const SETTLE: Duration = Duration::from_millis(1_200);
    let dir = tempfile::tempdir().unwrap();
    let (mut slave, slave_http, mut master, master_http, _) = start_pair(dir.path(), &[], 150);
    // Let start-up settle (the first seconds of a loop count their own overruns).
    std::thread::sleep(Duration::from_secs(3));

    let on = Arc::new(AtomicBool::new(false));
    let until = Instant::now() + (WINDOW * 2 + SETTLE) * ROUNDS as u32 + WINDOW * 4;
    let targets = [master_http, slave_http];
    let clients: Vec<_> = (0..CLIENTS)
        .map(|k| {
            // Half start at the master, half at the slave.
            let mut t = targets.to_vec();
            t.rotate_left(k % 2);
            let on = Arc::clone(&on);
            std::thread::spawn(move || flood(&t, &on, until))
        })
        .collect();
    // Per round: [quiet, flooded] overruns; summed: [quiet, flooded] watchdog trips.
    let mut rounds: Vec<[f64; 2]> = Vec::new();
    let mut trips = [0u64; 2];
    for r in 0..ROUNDS {
        let mut overruns = [0.0; 2];
        let order = if r % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for flooding in order {
            on.store(flooding, Ordering::Relaxed);
            let c0 = counters(master_http, slave_http);
            std::thread::sleep(WINDOW);
            let c1 = counters(master_http, slave_http);
            on.store(false, Ordering::Relaxed);
            if flooding {
                std::thread::sleep(SETTLE);
            }
            overruns[usize::from(flooding)] = (c1[0] - c0[0]) as f64;
            trips[usize::from(flooding)] += c1[1] - c0[1];
        }
        rounds.push(overruns);
    }
    let mut answers = std::collections::BTreeMap::new();
    for c in clients {
        for (code, n) in c.join().unwrap() {
            *answers.entry(code).or_insert(0u64) += n;
        }
    }
    let sum = |k: usize| rounds.iter().map(|r| r[k]).sum::<f64>();
    let diffs: Vec<f64> = rounds.iter().map(|r| r[1] - r[0]).collect();
    let n = diffs.len() as f64;
    let mean = diffs.iter().sum::<f64>() / n;
    let sd = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let bound = 3.0 * sd / n.sqrt() + 1.0;
    println!(
        "{CLIENTS} clients, {ROUNDS} rounds of {WINDOW:?} quiet and {WINDOW:?} flooded: answers \
         by status {answers:?}; master overruns {} quiet, {} flooded (per round {rounds:?}; \
         flooded minus quiet {mean:.1} ± {sd:.1}, bound {bound:.1}); slave watchdog trips {} \
         quiet, {} flooded",
        sum(0),
        sum(1),
        trips[0],
        trips[1]
    );
    assert!(
        answers.get(&200).copied().unwrap_or(0) > 0,
        "the flood got no history at all: {answers:?}"
    );
    // Zero trips from the flood: none while flooded, unless the machine trips the watchdog
    // as often without it.
    assert!(
        trips[1] <= trips[0],
        "the slave's watchdog tripped {} times flooded, {} quiet",
        trips[1],
        trips[0]
    );
    // "Not raised by it": a flooded window has no more overruns than the quiet window of its
    // round, beyond what the machine's own variation explains (three standard errors of the
    // rounds' differences) and one overrun.
    assert!(
        mean <= bound,
        "the flood raised the master's overruns by {mean:.1} a window (bound {bound:.1}): {rounds:?}"
    );
    // The stations still serve.
    let s = status(master_http);
    assert_eq!(s["link"]["connected"], true, "{s}");
    master.kill();
    slave.kill();
}

/// A WebSocket upgrade of `/api/live` with `headers`: the status of the answer.
fn upgrade(addr: SocketAddr, headers: &[(&str, &str)]) -> Raw {
    let mut h = vec![
        ("Upgrade", "websocket"),
        ("Connection", "Upgrade"),
        ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
        ("Sec-WebSocket-Version", "13"),
    ];
    h.extend_from_slice(headers);
    raw(addr, "GET", "/api/live", &h)
}

/// A refusal: the status and a JSON `{"error": …}` that names what was refused.
fn assert_refused(r: &Raw, what: &str, names: &str) {
    assert_eq!(r.status, 403, "{what}: {} {}", r.status, r.body);
    let e = r.json()["error"].as_str().unwrap_or_default().to_owned();
    assert!(e.contains(names), "{what}: {e}");
    assert_eq!(r.header("access-control-allow-origin"), None, "{what}");
}

#[test]
fn a_cross_origin_page_and_a_rebinding_host_are_refused_on_reads_writes_and_the_websocket() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let (mut slave, slave_http, mut master, master_http, _) = start_pair(dir.path(), &[], 60);
    let bearer = format!("Bearer {TOKEN}");
    for addr in [master_http, slave_http] {
        let evil = [("Origin", "http://evil.example")];
        let rebound_host = format!("evil.example:{}", addr.port());
        let rebound = [("Host", rebound_host.as_str())];
        // Reads.
        for path in ["/api/status", "/api/history?seconds=1", "/metrics", "/"] {
            assert_refused(&raw(addr, "GET", path, &evil), path, "http://evil.example");
            assert_refused(&raw(addr, "GET", path, &rebound), path, "evil.example");
        }
        // Writes, with the right token: refused, and nothing latched.
        let with_token = |extra: (&'static str, &str)| {
            raw(
                addr,
                "POST",
                "/api/estop",
                &[("Authorization", bearer.as_str()), extra],
            )
        };
        assert_refused(&with_token(evil[0]), "estop", "http://evil.example");
        assert_refused(
            &with_token(("Host", &rebound_host)),
            "estop",
            "evil.example",
        );
        // A preflight from the page is refused too.
        let r = raw(
            addr,
            "OPTIONS",
            "/api/estop",
            &[evil[0], ("Access-Control-Request-Method", "POST")],
        );
        assert_refused(&r, "preflight", "http://evil.example");
        // The WebSocket upgrade.
        assert_refused(&upgrade(addr, &evil), "live", "http://evil.example");
        assert_refused(&upgrade(addr, &rebound), "live", "evil.example");
        // Without an Origin (curl, scripts) and from the station's own page: answered.
        assert_eq!(raw(addr, "GET", "/api/status", &[]).status, 200);
        let own = format!("http://{addr}");
        let r = raw(addr, "GET", "/api/status", &[("Origin", &own)]);
        assert_eq!(r.status, 200, "{}", r.body);
        assert_eq!(upgrade(addr, &[("Origin", &own)]).status, 101);
        let localhost = format!("localhost:{}", addr.port());
        assert_eq!(
            raw(addr, "GET", "/api/status", &[("Host", &localhost)]).status,
            200
        );
    }
    for addr in [master_http, slave_http] {
        assert_eq!(status(addr)["safety"]["estop_latched"], false);
    }
    master.kill();
    slave.kill();
}

#[test]
fn a_configured_origin_gets_cors_for_itself_only() {
    let _turn = one_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let page = "http://127.0.0.1:7999";
    let (mut slave, slave_http, mut master, _, _) =
        start_pair(dir.path(), &["--http-allow-origin", page], 60);
    let r = raw(slave_http, "GET", "/api/status", &[("Origin", page)]);
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.header("access-control-allow-origin"), Some(page));
    assert!(
        r.header("vary")
            .is_some_and(|v| v.to_ascii_lowercase().contains("origin")),
        "{:?}",
        r.headers
    );
    let r = raw(
        slave_http,
        "OPTIONS",
        "/api/estop",
        &[
            ("Origin", page),
            ("Access-Control-Request-Method", "POST"),
            (
                "Access-Control-Request-Headers",
                "authorization,content-type",
            ),
        ],
    );
    assert!(
        r.status == 200 || r.status == 204,
        "{} {}",
        r.status,
        r.body
    );
    assert_eq!(r.header("access-control-allow-origin"), Some(page));
    let allowed = r
        .header("access-control-allow-headers")
        .unwrap_or_default()
        .to_ascii_lowercase();
    assert!(allowed.contains("authorization"), "{allowed}");
    let r = raw(
        slave_http,
        "POST",
        "/api/estop",
        &[
            ("Origin", page),
            ("Authorization", &format!("Bearer {TOKEN}")),
        ],
    );
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.header("access-control-allow-origin"), Some(page));
    assert_eq!(upgrade(slave_http, &[("Origin", page)]).status, 101);
    // Another port of the same host is another origin.
    let r = raw(
        slave_http,
        "GET",
        "/api/status",
        &[("Origin", "http://127.0.0.1:7998")],
    );
    assert_refused(&r, "another port", "http://127.0.0.1:7998");
    master.kill();
    slave.kill();
}
