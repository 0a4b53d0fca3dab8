//! Relay benchmarks, each beside a baseline without the relay in the same run:
//!
//! 1. **Delay error** at 50 ms one-way, 1 kHz for 5 s: a sender paced by sleep-then-spin puts
//!    its send time in each payload; the receiver subtracts it from the arrival time. Reported
//!    as percentiles of (one-way delay − configured delay), beside the one-way latency of the
//!    same sender and receiver talking directly, and through the relay at 0 ms.
//!    A row with the HTTP API changing the impairment every 10 ms shows what live changes
//!    cost the forwarding threads.
//! 2. **Throughput**: 64-byte datagrams, as fast as a window of in-flight packets allows (so
//!    that no kernel buffer overflows), direct and through the relay at 0 ms.
//!
//! ```text
//! cargo bench -p teleop-netem-relay --bench relay              # full run, writes netem-relay/BENCH_RESULTS.md
//! cargo bench -p teleop-netem-relay --bench relay -- --quick   # 1 s per case, writes nothing
//! ```
//!
//! Loopback only. Timing is never asserted: this prints figures (docs/ARCHITECTURE.md#testing).

#[path = "../../tools/bench/host.rs"]
mod host;
use host::{loadavg, machine};
use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use teleop_api::{ApiToken, ThreadServer, TokenSource};
use teleop_deadline::{sleep_until, Clock};
use teleop_netem::{LinkConfig, PathConfig};
use teleop_netem_relay::http::{self, NetemApi};
use teleop_netem_relay::{ClientPolicy, Relay, RelayConfig, RelayError, RelayHandle, RelayStats};

const COMMAND: &str = "cargo bench -p teleop-netem-relay --bench relay";
const DELAY_MS: f64 = 50.0;
const RATE_HZ: u64 = 1_000;
const PAYLOAD: usize = 64;
const THROUGHPUT_WINDOW: u64 = 128;
/// Real-time priority of the SCHED_FIFO runs.
const RT_PRIORITY: u8 = 10;
/// How often the live-change row changes the impairment through the HTTP API.
const CHURN_PERIOD: Duration = Duration::from_millis(10);
/// The API token of the live-change row.
const TOKEN: &str = "bench-token-0123456789abcdef";

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let out_path = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1).cloned())
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/BENCH_RESULTS.md").to_owned());
    let seconds = if quick { 1 } else { 5 };
    let throughput_packets: u64 = if quick { 50_000 } else { 300_000 };

    let load_before = loadavg();
    println!("netem relay benchmarks ({}; load {load_before})", machine());

    // 1. Delay error.
    let count = seconds * RATE_HZ;
    println!("\ndelay error: {count} packets at {RATE_HZ} Hz, {PAYLOAD}-byte payloads");
    let rows = delay_rows(count);
    for (name, run) in &rows {
        println!("  {name:<48} {}", run.summary());
    }

    // 2. Throughput.
    println!(
        "\nthroughput: {throughput_packets} packets of {PAYLOAD} bytes, window {THROUGHPUT_WINDOW}"
    );
    let direct_tp = throughput_run(throughput_packets, false);
    let relay_tp = throughput_run(throughput_packets, true);
    println!("  {:<48} {}", "direct UDP (baseline)", direct_tp.summary());
    println!("  {:<48} {}", "relay at 0 ms", relay_tp.summary());

    if quick {
        println!("\n(--quick: {out_path} not written)");
        return;
    }
    let load = format!("{load_before} before, {} after", loadavg());
    let report = report(seconds, &load, &rows, &direct_tp, &relay_tp);
    std::fs::write(&out_path, report).expect("write the results file");
    println!("\nwritten to {out_path}");
}

/// The timer floor, the direct baseline, the relay at 0 and 50 ms, and (if permitted) the
/// relay at 50 ms with its threads under SCHED_FIFO.
fn delay_rows(count: u64) -> Vec<(&'static str, PacedRun)> {
    let mut rows = vec![
        (
            "sleep-then-spin thread alone: lateness",
            timer_floor(count).unwrap(),
        ),
        (
            "direct UDP (baseline): one-way latency",
            paced_run(count, None, None, None).unwrap(),
        ),
        (
            "relay at 0 ms: one-way latency",
            paced_run(count, Some(0.0), None, None).unwrap(),
        ),
        (
            "relay at 50 ms: one-way − 50 ms",
            paced_run(count, Some(DELAY_MS), None, None).unwrap(),
        ),
        (
            "relay at 50 ms, PUT every 10 ms: one-way − 50 ms",
            paced_run(count, Some(DELAY_MS), None, Some(CHURN_PERIOD)).unwrap(),
        ),
    ];
    match paced_run(count, Some(DELAY_MS), Some(RT_PRIORITY), None) {
        Ok(run) => rows.push(("relay at 50 ms, --rt-priority: one-way − 50 ms", run)),
        Err(err) => println!("  (--rt-priority row skipped: {err})"),
    }
    rows
}

/// One paced run's measured delays.
struct PacedRun {
    /// Measured one-way delay minus the configured one, ns, sorted.
    errors_ns: Vec<i64>,
    sent: u64,
    relay: Option<RelayStats>,
    /// Live impairment changes made during the run (the live-change row).
    changes: Option<u64>,
}

impl PacedRun {
    fn percentile_us(&self, q: f64) -> f64 {
        if self.errors_ns.is_empty() {
            return f64::NAN;
        }
        let i = ((q * self.errors_ns.len() as f64) as usize).min(self.errors_ns.len() - 1);
        self.errors_ns[i] as f64 / 1e3
    }

    fn min_us(&self) -> f64 {
        self.errors_ns.first().map_or(f64::NAN, |&v| v as f64 / 1e3)
    }

    fn max_us(&self) -> f64 {
        self.errors_ns.last().map_or(f64::NAN, |&v| v as f64 / 1e3)
    }

    /// Share of packets with an error above 200 µs, in %.
    fn over_200us_percent(&self) -> f64 {
        let over = self.errors_ns.iter().filter(|&&e| e > 200_000).count();
        100.0 * over as f64 / self.errors_ns.len().max(1) as f64
    }

    fn lost(&self) -> u64 {
        self.sent - self.errors_ns.len() as u64
    }

    fn summary(&self) -> String {
        let mut s = format!(
            "p50 {:6.1} µs  p99 {:7.1} µs  p99.9 {:7.1} µs  max {:8.1} µs  >200 µs {:4.1} %  lost {}",
            self.percentile_us(0.5),
            self.percentile_us(0.99),
            self.percentile_us(0.999),
            self.max_us(),
            self.over_200us_percent(),
            self.lost()
        );
        if let Some(stats) = &self.relay {
            let _ = write!(
                s,
                "  (relay timer: late max {} µs, {} over 200 µs)",
                stats.down.late_max_us, stats.down.late_over_200us
            );
        }
        if let Some(changes) = self.changes {
            let _ = write!(s, "  ({changes} live changes)");
        }
        s
    }
}

/// The machine's floor for any timer: a lone thread waking at [`RATE_HZ`] by
/// [`sleep_until`], its lateness after each deadline (the relay's timer does the same wait).
fn timer_floor(count: u64) -> std::io::Result<PacedRun> {
    thread::spawn(move || {
        let start = Instant::now() + Duration::from_millis(10);
        let mut late_ns: Vec<i64> = (0..count)
            .map(|i| {
                let deadline = start + Duration::from_micros(i * 1_000_000 / RATE_HZ);
                sleep_until(deadline);
                (Instant::now() - deadline).as_nanos() as i64
            })
            .collect();
        late_ns.sort_unstable();
        Ok(PacedRun {
            errors_ns: late_ns,
            sent: count,
            relay: None,
            changes: None,
        })
    })
    .join()
    .unwrap()
}

fn start_relay(forward: SocketAddr, delay_ms: f64) -> RelayHandle {
    Relay::start(RelayConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        forward,
        client: ClientPolicy::FirstSender,
        path: PathConfig::symmetric(LinkConfig::with_delay_ms(delay_ms)),
        seed: 1,
    })
    .expect("start the relay")
}

/// `count` packets at [`RATE_HZ`], directly (`delay_ms` = None) or through a relay, whose
/// threads run under SCHED_FIFO if `rt_priority` is given. With `churn`, the relay also
/// serves its HTTP API and a client changes the down direction's impairment through
/// `PUT /api/netem` every `churn` (its queue limit, between two values far above what the
/// run holds, so that every packet's delay stays the configured one).
fn paced_run(
    count: u64,
    delay_ms: Option<f64>,
    rt_priority: Option<u8>,
    churn: Option<Duration>,
) -> Result<PacedRun, RelayError> {
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let relay = delay_ms.map(|ms| start_relay(receiver.local_addr().unwrap(), ms));
    if let (Some(relay), Some(priority)) = (&relay, rt_priority) {
        relay.set_realtime_priority(priority)?;
    }
    let target = relay
        .as_ref()
        .map_or(receiver.local_addr().unwrap(), |h| h.local_addr());
    let offset_ns = (delay_ms.unwrap_or(0.0) * 1e6) as i64;

    let clock = Clock::start();
    let done = Arc::new(AtomicBool::new(false));
    let churner = match (&relay, churn) {
        (Some(relay), Some(period)) => Some(start_churn(relay, period, Arc::clone(&done))),
        _ => None,
    };
    let rx = thread::spawn({
        let done = Arc::clone(&done);
        move || {
            let mut errors = Vec::with_capacity(count as usize);
            let mut buf = [0u8; 2048];
            while !done.load(Ordering::Relaxed) || errors.len() < count as usize {
                match receiver.recv(&mut buf) {
                    Ok(n) if n >= 16 => {
                        let now_ns = clock.epoch().elapsed().as_nanos() as i64;
                        let sent_ns = i64::from_le_bytes(buf[8..16].try_into().unwrap());
                        errors.push(now_ns - sent_ns - offset_ns);
                    }
                    Ok(_) => {}
                    Err(_) if done.load(Ordering::Relaxed) => break,
                    Err(_) => {}
                }
            }
            errors
        }
    });

    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    sender.connect(target).unwrap();
    let mut payload = [0u8; PAYLOAD];
    let start = Instant::now() + Duration::from_millis(20);
    for seq in 0..count {
        sleep_until(start + Duration::from_micros(seq * 1_000_000 / RATE_HZ));
        payload[..8].copy_from_slice(&seq.to_le_bytes());
        let sent_ns = clock.epoch().elapsed().as_nanos() as i64;
        payload[8..16].copy_from_slice(&sent_ns.to_le_bytes());
        sender.send(&payload).unwrap();
    }
    // Let the last packets through (the delay plus a margin), then stop the receiver.
    thread::sleep(Duration::from_millis(delay_ms.unwrap_or(0.0) as u64 + 200));
    done.store(true, Ordering::Relaxed);
    let mut errors_ns = rx.join().unwrap();
    errors_ns.sort_unstable();
    let changes = churner.map(|(thread, _server)| thread.join().unwrap());
    Ok(PacedRun {
        errors_ns,
        sent: count,
        relay: relay.map(|r| r.stop().unwrap()),
        changes,
    })
}

/// Serve `relay`'s HTTP API and PUT a change every `period` until `done`; the thread returns
/// how many changes were accepted.
fn start_churn(
    relay: &RelayHandle,
    period: Duration,
    done: Arc<AtomicBool>,
) -> (thread::JoinHandle<u64>, ThreadServer) {
    let token = ApiToken::new(TOKEN, TokenSource::Env).unwrap();
    let server = http::serve(
        "127.0.0.1:0".parse().unwrap(),
        NetemApi::new(relay.control(), token),
    )
    .expect("serve the relay's API");
    let url = format!("http://{}/api/netem", server.addr);
    let thread = thread::spawn(move || {
        let mut changes = 0u64;
        let mut next = Instant::now();
        while !done.load(Ordering::Relaxed) {
            let limit = 10_000 - changes % 2;
            let body = format!(r#"{{"down": {{"queue_limit": {limit}}}}}"#);
            let reply = ureq::put(&url)
                .set("Authorization", &format!("Bearer {TOKEN}"))
                .timeout(Duration::from_secs(5))
                .send_string(&body);
            if reply.is_ok_and(|r| r.status() == 200) {
                changes += 1;
            }
            next += period;
            thread::sleep(next.saturating_duration_since(Instant::now()));
        }
        changes
    });
    (thread, server)
}

struct ThroughputRun {
    received: u64,
    sent: u64,
    elapsed: Duration,
}

impl ThroughputRun {
    fn pps(&self) -> f64 {
        self.received as f64 / self.elapsed.as_secs_f64()
    }

    fn summary(&self) -> String {
        format!(
            "{:9.0} packets/s  ({} of {} in {:.2} s, lost {})",
            self.pps(),
            self.received,
            self.sent,
            self.elapsed.as_secs_f64(),
            self.sent - self.received
        )
    }
}

/// `count` packets as fast as a window of [`THROUGHPUT_WINDOW`] in-flight packets allows.
fn throughput_run(count: u64, through_relay: bool) -> ThroughputRun {
    let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
    receiver
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let relay = through_relay.then(|| start_relay(receiver.local_addr().unwrap(), 0.0));
    let target = relay
        .as_ref()
        .map_or(receiver.local_addr().unwrap(), |h| h.local_addr());

    let received = Arc::new(AtomicU64::new(0));
    let done = Arc::new(AtomicBool::new(false));
    let rx = thread::spawn({
        let (received, done) = (Arc::clone(&received), Arc::clone(&done));
        move || {
            let mut buf = [0u8; 2048];
            let mut last = Instant::now();
            while !done.load(Ordering::Relaxed) {
                if receiver.recv(&mut buf).is_ok() {
                    last = Instant::now();
                    received.fetch_add(1, Ordering::Relaxed);
                }
            }
            last
        }
    });

    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    sender.connect(target).unwrap();
    let payload = [0u8; PAYLOAD];
    let start = Instant::now();
    let mut sent = 0u64;
    // A lost packet would hold the window forever: give up on it after a stall.
    let mut credit = 0u64;
    let mut stalled_since: Option<Instant> = None;
    while sent < count {
        let in_flight = sent.saturating_sub(received.load(Ordering::Relaxed) + credit);
        if in_flight < THROUGHPUT_WINDOW {
            sender.send(&payload).unwrap();
            sent += 1;
            stalled_since = None;
        } else {
            let since = *stalled_since.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_millis(50) {
                credit += in_flight;
                stalled_since = None;
            }
            thread::yield_now();
        }
    }
    let deadline = Instant::now() + Duration::from_millis(500);
    while received.load(Ordering::Relaxed) < count && Instant::now() < deadline {
        thread::sleep(Duration::from_millis(1));
    }
    done.store(true, Ordering::Relaxed);
    let last = rx.join().unwrap();
    if let Some(relay) = relay {
        relay.stop().unwrap();
    }
    ThroughputRun {
        received: received.load(Ordering::Relaxed),
        sent,
        elapsed: last - start,
    }
}

fn utc_now() -> String {
    std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|| "?".to_owned())
}

fn report(
    seconds: u64,
    load: &str,
    rows: &[(&str, PacedRun)],
    direct: &ThroughputRun,
    relay: &ThroughputRun,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# netem relay benchmarks\n");
    let _ = writeln!(s, "Command: `{COMMAND}` (release profile; loopback only)  ");
    let _ = writeln!(s, "Run: {}, {}  ", utc_now(), machine());
    let _ = writeln!(s, "Load average (1/5/15 min): {load}\n");
    let _ = writeln!(
        s,
        "## Delay error at {DELAY_MS} ms one-way, {RATE_HZ} Hz for {seconds} s\n\n\
         A sender paced by sleep-then-spin puts its send time in each {PAYLOAD}-byte payload; \
         the receiver (blocking `recv`) subtracts it from the arrival time. The first row \
         is the machine's floor for any timer: a lone thread waking every ms by the same \
         sleep-then-spin, its lateness. For the relay at \
         {DELAY_MS} ms the figure is the one-way delay minus {DELAY_MS} ms; the baselines are \
         the one-way latency of the same sender and receiver directly and through the relay \
         at 0 ms. The `--rt-priority` row runs the relay's threads (not the sender's or the \
         receiver's) under SCHED_FIFO {RT_PRIORITY}: it helps when other processes load \
         every core, not against late wake-ups from below the operating system (a virtual \
         machine's host). The `PUT every {} ms` row also serves the HTTP API, \
         and a client changes the down direction's impairment through it every {} ms (its \
         queue limit, so that the delay stays {DELAY_MS} ms; each change is re-applied by the \
         relay's receiver): what live changes cost the forwarding. The last column \
         is the relay's own timer error: when it took each packet out of the model, minus \
         the release time the model scheduled. Target: relay p99 ≤ 200 µs.\n",
        CHURN_PERIOD.as_millis(),
        CHURN_PERIOD.as_millis(),
    );
    let _ = writeln!(
        s,
        "| path | min µs | p50 µs | p99 µs | p99.9 µs | max µs | > 200 µs | lost | relay timer: late max µs / releases > 200 µs late |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---|");
    for (name, run) in rows {
        let timer = run.relay.as_ref().map_or("–".to_owned(), |r| {
            format!("{} / {}", r.down.late_max_us, r.down.late_over_200us)
        });
        let _ = writeln!(
            s,
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} % | {} | {timer} |",
            run.min_us(),
            run.percentile_us(0.5),
            run.percentile_us(0.99),
            run.percentile_us(0.999),
            run.max_us(),
            run.over_200us_percent(),
            run.lost()
        );
    }
    for (name, run) in rows {
        if let Some(changes) = run.changes {
            let _ = writeln!(s, "\n{name}: {changes} changes accepted during the run.");
        }
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Reading: the relay's error cannot be smaller than the machine's timer floor (the \
         first row) plus one receive wake-up (the direct baseline). Where the floor's p99 is \
         above 200 µs, the machine sets the figure (other load, or a virtual machine's host), \
         not the relay; compare the share of packets over 200 µs with the floor's, and the \
         relay's own timer error (the last column).\n"
    );
    let _ = writeln!(
        s,
        "## Throughput\n\n{PAYLOAD}-byte datagrams, at most {THROUGHPUT_WINDOW} in flight \
         (so that no socket buffer overflows), {} packets. Target: ≥ 50 000 packets/s through \
         the relay.\n",
        direct.sent
    );
    let _ = writeln!(s, "| path | packets/s | received | lost |");
    let _ = writeln!(s, "|---|---:|---:|---:|");
    for (name, run) in [("direct UDP (baseline)", direct), ("relay at 0 ms", relay)] {
        let _ = writeln!(
            s,
            "| {name} | {:.0} | {} | {} |",
            run.pps(),
            run.received,
            run.sent - run.received
        );
    }
    s
}
