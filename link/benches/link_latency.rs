//! One-way command latency through the live link, beside raw UDP in the same run.
//!
//! A sender thread paced like the master's haptic loop (1 kHz, absolute deadlines, sleep and
//! then spin the last 150 µs) sends one position-command envelope per tick; a receiver in the
//! same process notes when it has it. Both ends read one clock (`Instant`, ns), through side
//! tables indexed by sequence number, so no clock offset enters. Five transports, each
//! given the same number of commands of the same encoded size:
//!
//! 1. **raw UDP** (baseline): `std::net::UdpSocket`, encode + `send`; a blocking receiver
//!    thread `recv`s and decodes (which validates).
//! 2. **tokio UDP** (diagnostic): the same datagrams, received by a task on a 2-worker tokio
//!    runtime, as the stations' network tasks are: what the runtime's wake-up alone costs.
//! 3. **QUIC link**: `Link::send_datagram` from the sender thread (it encodes and validates);
//!    `Link::recv_datagram` in a task on the slave's own 2-worker runtime (decodes,
//!    validates, drops stale). QUIC with mutual TLS over 127.0.0.1, DATAGRAM frames.
//! 4. **QUIC link, 1-thread runtimes**: the same `Link`, but each station's endpoint driver,
//!    connection driver and receiving task share one current-thread tokio runtime on one
//!    dedicated thread (no wake-up crosses between runtime workers).
//! 5. **sans-IO link** (`teleop_link::sansio::DirectLink`): quinn-proto driven from one
//!    network thread per station that owns the socket; the sender thread builds, encrypts
//!    and sends the packet itself; the slave's network thread decrypts, filters and records
//!    the arrival (its sink). Same TLS configurations and transport parameters.
//!
//! Runs are interleaved — every round runs each transport once, in a rotating order — so
//! that the machine's load falls on all of them alike. Printed: p50/p99/p99.9/max per
//! transport over all rounds, the link/raw ratios against the targets (p50 ≤ 1.5 ×,
//! p99 ≤ 2 ×), the per-round p50 ratio, the CPU share of the sender thread (the loop's
//! cost of sending) and of the whole process during each transport's runs, and the process's
//! CPU per command (both sides) beyond raw UDP's (target ≤ 25 µs).
//!
//! ```text
//! cargo bench -p teleop-link --bench link_latency              # 10 rounds × 1000 each
//! cargo bench -p teleop-link --bench link_latency -- --quick   # 2 rounds × 500 each
//! cargo bench -p teleop-link --bench link_latency -- --rounds 20 --per-round 1000
//! cargo bench -p teleop-link --bench link_latency -- --workers 1   # 1-worker runtimes
//! ```
//!
//! Loopback only; nothing is asserted (docs/ARCHITECTURE.md#testing): it prints figures.

#[path = "../../tools/bench/host.rs"]
mod host;
use host::{loadavg, machine, process_cpu_ns, thread_cpu_ns};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use teleop_link::sansio::DirectLink;
use teleop_link::{KeygenOptions, Link, LinkConfig, Pki, TlsIdentity};
use teleop_wire::{decode, encode, Envelope, Message, PositionCommand, Role};

const RATE_HZ: u64 = 1_000;
/// The master's loop spins this long before each deadline (`teleop_station::SPIN_MARGIN`).
const SPIN_MARGIN: Duration = Duration::from_micros(150);
/// Commands per transport sent before measuring (connection warm, caches hot), not counted.
const WARM_UP_N: u64 = 200;
/// How long a run waits for its last datagrams after the last send.
const DRAIN: Duration = Duration::from_millis(100);
const TARGET_P50_RATIO: f64 = 1.5;
const TARGET_P99_RATIO: f64 = 2.0;
/// CPU per command, both sides, beyond raw UDP's, µs.
const TARGET_CPU_PER_COMMAND_US: f64 = 25.0;

/// The transports, in table order.
const TRANSPORTS: [&str; 5] = [
    "raw UDP (baseline)",
    "tokio UDP (diagnostic)",
    "QUIC link",
    "QUIC link, 1-thread rt",
    "sans-IO link",
];
/// The QUIC transports (indices into `TRANSPORTS`).
const LINKS: [usize; 3] = [2, 3, 4];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let number = |flag: &str, default: u64| -> u64 {
        match args.iter().position(|a| a == flag) {
            None => default,
            Some(i) => {
                let value = args.get(i + 1).map(String::as_str).unwrap_or("");
                value.parse().unwrap_or_else(|_| {
                    eprintln!("{flag} {value:?}: expected a whole number > 0");
                    std::process::exit(2)
                })
            }
        }
    };
    let rounds = number("--rounds", if quick { 2 } else { 10 }).max(1);
    let per_round = number("--per-round", if quick { 500 } else { 1_000 }).max(1);

    let workers = number("--workers", 2).max(1) as usize;
    let bench = Bench::new(WARM_UP_N + rounds * per_round, workers);
    let size = encode(&command(0, 0)).len();
    println!(
        "link latency: {rounds} rounds × {per_round} commands per transport at {RATE_HZ} Hz, \
         {size}-byte envelopes (PositionCommand), loopback, tokio runtimes of {workers} \
         worker(s) ({}; load {})",
        machine(),
        loadavg()
    );

    let mut results: Vec<Samples> = TRANSPORTS.iter().map(|_| Samples::default()).collect();
    let mut round_p50_ratio: Vec<Vec<f64>> = LINKS.iter().map(|_| Vec::new()).collect();
    for (t, result) in results.iter_mut().enumerate() {
        bench.run(t, WARM_UP_N, result, false);
    }
    for round in 0..rounds {
        let mut p50 = [0.0; TRANSPORTS.len()];
        for k in 0..TRANSPORTS.len() {
            let t = (k + round as usize) % TRANSPORTS.len();
            let mut this_round = Samples::default();
            bench.run(t, per_round, &mut this_round, true);
            p50[t] = this_round.percentile_us(0.50);
            results[t].absorb(this_round);
        }
        for (l, &t) in LINKS.iter().enumerate() {
            round_p50_ratio[l].push(p50[t] / p50[0]);
        }
    }
    println!("load after: {}", loadavg());

    println!(
        "\n{:<24} {:>6} {:>5} {:>8} {:>8} {:>9} {:>8} {:>8} {:>11} {:>12} {:>12} {:>8}",
        "transport",
        "n",
        "lost",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "mean µs",
        "sender CPU",
        "process CPU",
        "µs CPU/cmd",
        "send µs"
    );
    for (name, r) in TRANSPORTS.iter().zip(&results) {
        println!(
            "{name:<24} {:>6} {:>5} {:>8.1} {:>8.1} {:>9.1} {:>8.1} {:>8.1} {:>10.1}% {:>11.1}% {:>12.1} {:>8.1}",
            r.latency_ns.len(),
            r.lost,
            r.percentile_us(0.50),
            r.percentile_us(0.99),
            r.percentile_us(0.999),
            r.percentile_us(1.0),
            r.mean_us(),
            100.0 * r.sender_cpu_share(),
            100.0 * r.process_cpu_share(),
            r.cpu_per_command_us(),
            r.send_us(),
        );
    }
    let raw = &results[0];
    let verdict = |ratio: f64, target: f64| if ratio <= target { "met" } else { "MISSED" };
    let tokio = &results[1];
    for (l, &t) in LINKS.iter().enumerate() {
        let link = &results[t];
        let p50 = link.percentile_us(0.50) / raw.percentile_us(0.50);
        let p99 = link.percentile_us(0.99) / raw.percentile_us(0.99);
        let p999 = link.percentile_us(0.999) / raw.percentile_us(0.999);
        let cpu = link.cpu_per_command_us() - raw.cpu_per_command_us();
        println!("\n{} / raw UDP:", TRANSPORTS[t]);
        println!(
            "  p50   {p50:.2} ×  (target ≤ {TARGET_P50_RATIO} ×: {})",
            verdict(p50, TARGET_P50_RATIO)
        );
        println!(
            "  p99   {p99:.2} ×  (target ≤ {TARGET_P99_RATIO} ×: {})",
            verdict(p99, TARGET_P99_RATIO)
        );
        println!("  p99.9 {p999:.2} ×");
        println!(
            "  CPU per command beyond raw UDP (both sides) {cpu:.1} µs  (target ≤ \
             {TARGET_CPU_PER_COMMAND_US} µs: {})",
            verdict(cpu, TARGET_CPU_PER_COMMAND_US)
        );
        println!(
            "  of the p50 excess over raw UDP, the tokio wake-up alone (tokio UDP − raw) is \
             {:.1} µs of {:.1} µs",
            tokio.percentile_us(0.50) - raw.percentile_us(0.50),
            link.percentile_us(0.50) - raw.percentile_us(0.50)
        );
        let rounds_text: Vec<String> = round_p50_ratio[l]
            .iter()
            .map(|r| format!("{r:.2}"))
            .collect();
        println!("  p50 ratio per round: {}", rounds_text.join(" "));
    }
    println!("  link counters: {}", bench.link_counters());
    bench.stop();
}

/// The envelope the master sends every tick.
fn command(seq: u64, sent_us: u64) -> Envelope {
    Envelope::new(
        seq,
        sent_us,
        Message::PositionCommand(PositionCommand {
            x_mm: [0.25 * (seq % 40) as f64, -3.0, 12.5],
            xdot_mm_s: [1.5, 0.0, -20.0],
            model_version: None,
        }),
    )
}

/// Send and arrival times by sequence number, ns since the epoch (0: not yet).
struct Table {
    sent_ns: Vec<AtomicU64>,
    arrived_ns: Vec<AtomicU64>,
}

impl Table {
    fn new(len: u64) -> Table {
        let slots = || (0..len).map(|_| AtomicU64::new(0)).collect();
        Table {
            sent_ns: slots(),
            arrived_ns: slots(),
        }
    }

    fn arrived(&self, epoch: Instant, seq: u64) {
        if let Some(slot) = self.arrived_ns.get(seq as usize) {
            slot.store(ns_since(epoch), Ordering::Release);
        }
    }
}

fn ns_since(epoch: Instant) -> u64 {
    u64::try_from(epoch.elapsed().as_nanos())
        .unwrap_or(u64::MAX)
        .max(1)
}

/// One transport's sender half, used from the paced sender thread.
enum Sender {
    Udp(UdpSocket),
    Link(Link),
    Direct(DirectLink),
}

impl Sender {
    fn send(&self, envelope: &Envelope) {
        match self {
            Sender::Udp(socket) => {
                // A full socket buffer or ICMP error shows up as a lost sample.
                let _ = socket.send(&encode(envelope));
            }
            Sender::Link(link) => {
                // Err only when the connection is gone; the samples then count as lost.
                let _ = link.send_datagram(envelope);
            }
            Sender::Direct(link) => {
                // Err only when the connection is gone; the samples then count as lost.
                let _ = link.send_datagram(envelope);
            }
        }
    }
}

/// Everything the runs share: the epoch, one table and one sender per transport, the
/// receivers, and the runtimes that must outlive the link.
struct Bench {
    epoch: Instant,
    tables: Vec<Arc<Table>>,
    senders: Vec<Arc<Sender>>,
    next_seq: Vec<AtomicU64>,
    stop: Arc<AtomicBool>,
    receivers: Vec<thread::JoinHandle<()>>,
    /// The slave's end of the link (its counters).
    slave_link: Link,
    /// The slave's end of the link on 1-thread runtimes.
    slave_link_1rt: Link,
    /// The slave's end of the sans-IO link.
    slave_direct: DirectLink,
    _runtimes: Vec<tokio::runtime::Runtime>,
}

/// The stations' network runtime: tokio, multi-threaded, two workers (`--workers N` to try
/// another count).
fn station_runtime(name: &str, workers: usize) -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers)
        .thread_name(name)
        .enable_all()
        .build()
        .expect("a tokio runtime")
}

impl Bench {
    fn new(commands_n: u64, workers: usize) -> Bench {
        let epoch = Instant::now();
        let stop = Arc::new(AtomicBool::new(false));
        let tables: Vec<Arc<Table>> = TRANSPORTS
            .iter()
            .map(|_| Arc::new(Table::new(commands_n)))
            .collect();
        let loopback: SocketAddr = "127.0.0.1:0".parse().unwrap();

        // 1. Raw UDP: a blocking receiver thread.
        let raw_rx = UdpSocket::bind(loopback).expect("bind a UDP socket");
        raw_rx
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let raw_tx = UdpSocket::bind(loopback).expect("bind a UDP socket");
        raw_tx.connect(raw_rx.local_addr().unwrap()).unwrap();
        let raw_receiver = {
            let (table, stop) = (Arc::clone(&tables[0]), Arc::clone(&stop));
            thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) {
                    if let Ok(n) = raw_rx.recv(&mut buf) {
                        if let Ok(e) = decode(&buf[..n]) {
                            table.arrived(epoch, e.seq);
                        }
                    }
                }
            })
        };

        // 2. tokio UDP: the receiver is a task on its own runtime.
        let tokio_rt = station_runtime("bench-udp", workers);
        let tokio_tx = UdpSocket::bind(loopback).expect("bind a UDP socket");
        let tokio_rx = {
            let socket = UdpSocket::bind(loopback).expect("bind a UDP socket");
            socket.set_nonblocking(true).unwrap();
            let _guard = tokio_rt.enter();
            tokio::net::UdpSocket::from_std(socket).expect("a tokio socket")
        };
        tokio_tx.connect(tokio_rx.local_addr().unwrap()).unwrap();
        {
            let table = Arc::clone(&tables[1]);
            tokio_rt.spawn(async move {
                let mut buf = [0u8; 2048];
                while let Ok(n) = tokio_rx.recv(&mut buf).await {
                    if let Ok(e) = decode(&buf[..n]) {
                        table.arrived(epoch, e.seq);
                    }
                }
            });
        }

        // 3. The QUIC link: the slave's runtime accepts and receives, the master's connects.
        let pki = Pki::generate(&KeygenOptions::default()).expect("certificates");
        let slave_rt = station_runtime("bench-slave", workers);
        let master_rt = station_runtime("bench-master", workers);
        let listener = {
            let _guard = slave_rt.enter();
            Link::listen(loopback, &pki.identity(Role::Slave).unwrap()).expect("listen")
        };
        let slave_addr = listener.local_addr().unwrap();
        let accepted = slave_rt.spawn(async move {
            let link = listener
                .accept()
                .await
                .expect("the slave accepts the master");
            (listener, link)
        });
        let master = master_rt
            .block_on(Link::connect(
                slave_addr,
                &pki.identity(Role::Master).unwrap(),
                "slave",
            ))
            .expect("the master connects");
        let (listener, slave) = slave_rt.block_on(accepted).expect("the accept task");
        let (master_1rt, slave_link_1rt) = one_thread_links(&pki, Arc::clone(&tables[3]), epoch);
        let (master_direct, slave_direct) = direct_links(&pki, Arc::clone(&tables[4]), epoch);
        let slave_link = slave.clone();
        {
            let table = Arc::clone(&tables[2]);
            slave_rt.spawn(async move {
                let _listener = listener;
                while let Ok(e) = slave.recv_datagram().await {
                    table.arrived(epoch, e.seq);
                }
            });
        }

        Bench {
            epoch,
            tables,
            senders: vec![
                Arc::new(Sender::Udp(raw_tx)),
                Arc::new(Sender::Udp(tokio_tx)),
                Arc::new(Sender::Link(master)),
                Arc::new(Sender::Link(master_1rt)),
                Arc::new(Sender::Direct(master_direct)),
            ],
            next_seq: TRANSPORTS.iter().map(|_| AtomicU64::new(0)).collect(),
            stop,
            receivers: vec![raw_receiver],
            slave_link,
            slave_link_1rt,
            slave_direct,
            _runtimes: vec![tokio_rt, slave_rt, master_rt],
        }
    }

    /// Sends `count` commands at 1 kHz over transport `t` from a fresh paced thread, waits
    /// for the stragglers, and adds the latencies (if `keep`) to `out`.
    fn run(&self, t: usize, count: u64, out: &mut Samples, keep: bool) {
        let first = self.next_seq[t].fetch_add(count, Ordering::Relaxed);
        let (sender, table, epoch) = (
            Arc::clone(&self.senders[t]),
            Arc::clone(&self.tables[t]),
            self.epoch,
        );
        let process_cpu_before = process_cpu_ns();
        let wall = Instant::now();
        let (sender_cpu_ns, send_ns) = thread::Builder::new()
            .name("bench-sender".into())
            .spawn(move || {
                let cpu_before = thread_cpu_ns();
                let mut send_ns = 0u64;
                let period = Duration::from_nanos(1_000_000_000 / RATE_HZ);
                let start = Instant::now() + period;
                for k in 0..count {
                    sleep_then_spin_until(start + period * k as u32);
                    let seq = first + k;
                    let sent = ns_since(epoch);
                    table.sent_ns[seq as usize].store(sent, Ordering::Release);
                    sender.send(&command(seq, sent / 1_000));
                    send_ns += ns_since(epoch).saturating_sub(sent);
                }
                (thread_cpu_ns().saturating_sub(cpu_before), send_ns)
            })
            .expect("spawn the sender")
            .join()
            .expect("the sender thread");
        thread::sleep(DRAIN);
        let wall_ns = wall.elapsed().as_nanos() as u64;
        // The sender thread has exited: its time is no longer among the process's tasks.
        let process_cpu_ns = process_cpu_ns().saturating_sub(process_cpu_before) + sender_cpu_ns;
        if !keep {
            return;
        }
        let table = &self.tables[t];
        for seq in first..first + count {
            let sent = table.sent_ns[seq as usize].load(Ordering::Acquire);
            let arrived = table.arrived_ns[seq as usize].load(Ordering::Acquire);
            if arrived == 0 || sent == 0 {
                out.lost += 1;
            } else {
                out.latency_ns.push(arrived.saturating_sub(sent));
            }
        }
        // The sender's share is over its sending time (count periods), the process's over
        // the whole run including the drain.
        out.sender_cpu_ns += sender_cpu_ns;
        out.sender_wall_ns += count * 1_000_000_000 / RATE_HZ;
        out.process_cpu_ns += process_cpu_ns;
        out.process_wall_ns += wall_ns;
        out.commands += count;
        out.send_ns += send_ns;
    }

    /// Where the links' missing commands went: the master's send queue displaced them, or
    /// the slave dropped them as stale (reordered), or neither (lost on the way).
    fn link_counters(&self) -> String {
        let mut out = Vec::new();
        for (t, slave) in [(2, &self.slave_link), (3, &self.slave_link_1rt)] {
            let Sender::Link(master) = &*self.senders[t] else {
                continue;
            };
            let (m, s) = (master.stats(), slave.stats());
            out.push(format!(
                "{}: sent {} (displaced from the send queue {}), received {} (stale {}, \
                 invalid {}), QUIC packets sent {} lost {}",
                TRANSPORTS[t],
                m.datagrams_sent,
                m.datagrams_displaced,
                s.datagrams_received,
                s.datagrams_stale,
                s.datagrams_invalid,
                m.sent_packets,
                m.lost_packets
            ));
        }
        if let Sender::Direct(master) = &*self.senders[4] {
            let (m, s) = (master.stats(), self.slave_direct.stats());
            out.push(format!(
                "{}: sent {} (by the sender thread itself {}, displaced {}), received {} \
                 (stale {}, invalid {}), QUIC packets sent {} lost {}; slave sent {} packets; \
                 network-thread wake-ups master {} (asked for {}), slave {}\n  sans-IO \
                 per packet, µs: master inline send {:.1} (of it send_to {:.1}); slave from \
                 recv to handled {:.1}",
                TRANSPORTS[4],
                m.datagrams_sent,
                m.datagrams_sent_inline,
                m.datagrams_displaced,
                s.datagrams_received,
                s.datagrams_stale,
                s.datagrams_invalid,
                m.sent_packets,
                m.lost_packets,
                s.sent_packets,
                m.network_wakeups,
                m.wake_requests,
                s.network_wakeups,
                per_us(m.inline_send_ns, m.datagrams_sent_inline),
                per_us(m.send_syscall_ns, m.udp_sent),
                per_us(s.receive_work_ns, s.udp_received),
            ));
        }
        out.join("\n  ")
    }

    fn stop(self) {
        self.stop.store(true, Ordering::Relaxed);
        for r in self.receivers {
            let _ = r.join();
        }
        for sender in &self.senders {
            if let Sender::Link(link) = &**sender {
                link.close();
            }
        }
    }
}

/// The link on two current-thread runtimes, one dedicated thread per station: the master's
/// thread connects and then drives its connection; the slave's accepts and receives,
/// recording arrivals in `table`. Returns (master, slave).
fn one_thread_links(pki: &Pki, table: Arc<Table>, epoch: Instant) -> (Link, Link) {
    let one_thread = || {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a current-thread runtime")
    };
    let identity = |role| pki.identity(role).expect("an identity");
    let (slave_id, master_id) = (identity(Role::Slave), identity(Role::Master));
    let (slave_tx, slave_rx) = std::sync::mpsc::channel();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let rt = one_thread();
    thread::Builder::new()
        .name("bench-slave-1rt".into())
        .spawn(move || {
            rt.block_on(async move {
                let listener =
                    Link::listen("127.0.0.1:0".parse().unwrap(), &slave_id).expect("listen");
                addr_tx.send(listener.local_addr().unwrap()).unwrap();
                let slave = listener.accept().await.expect("accept");
                slave_tx.send(slave.clone()).unwrap();
                while let Ok(e) = slave.recv_datagram().await {
                    table.arrived(epoch, e.seq);
                }
            })
        })
        .expect("spawn the slave's thread");
    let slave_addr = addr_rx.recv().expect("the slave's address");
    let (master_tx, master_rx) = std::sync::mpsc::channel();
    let rt = one_thread();
    thread::Builder::new()
        .name("bench-master-1rt".into())
        .spawn(move || {
            rt.block_on(async move {
                let master = Link::connect(slave_addr, &master_id, "slave")
                    .await
                    .expect("connect");
                master_tx.send(master.clone()).unwrap();
                master.closed().await;
            })
        })
        .expect("spawn the master's thread");
    (
        master_rx.recv().expect("the master's link"),
        slave_rx.recv().expect("the slave's link"),
    )
}

/// The sans-IO link: the slave's network thread records arrivals in `table`. Returns
/// (master, slave).
fn direct_links(pki: &Pki, table: Arc<Table>, epoch: Instant) -> (DirectLink, DirectLink) {
    let identity = |role| -> TlsIdentity { pki.identity(role).expect("an identity") };
    let config = LinkConfig::default();
    let slave = DirectLink::listen(
        "127.0.0.1:0".parse().unwrap(),
        &identity(Role::Slave),
        &config,
        Box::new(move |e| table.arrived(epoch, e.seq)),
    )
    .expect("the sans-IO slave listens");
    let master = DirectLink::connect(
        slave.local_addr().unwrap(),
        &identity(Role::Master),
        "slave",
        &config,
        Box::new(|_| {}),
    )
    .expect("the sans-IO master connects");
    slave
        .wait_established(config.handshake_timeout)
        .expect("the sans-IO slave accepts");
    (master, slave)
}

/// `ns / n` in µs.
fn per_us(ns: u64, n: u64) -> f64 {
    ns as f64 / n.max(1) as f64 / 1_000.0
}

/// Sleeps until `SPIN_MARGIN` before `deadline`, then spins to it (the master loop's way).
fn sleep_then_spin_until(deadline: Instant) {
    let now = Instant::now();
    if let Some(coarse) = deadline.checked_sub(SPIN_MARGIN) {
        if coarse > now {
            thread::sleep(coarse - now);
        }
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Latencies and CPU time of one transport.
#[derive(Debug, Default)]
struct Samples {
    latency_ns: Vec<u64>,
    lost: u64,
    sender_cpu_ns: u64,
    sender_wall_ns: u64,
    process_cpu_ns: u64,
    process_wall_ns: u64,
    /// Commands sent (counted or not).
    commands: u64,
    /// Wall time inside the sender's `send` calls, ns.
    send_ns: u64,
}

impl Samples {
    fn absorb(&mut self, other: Samples) {
        self.latency_ns.extend(other.latency_ns);
        self.lost += other.lost;
        self.sender_cpu_ns += other.sender_cpu_ns;
        self.sender_wall_ns += other.sender_wall_ns;
        self.process_cpu_ns += other.process_cpu_ns;
        self.process_wall_ns += other.process_wall_ns;
        self.commands += other.commands;
        self.send_ns += other.send_ns;
    }

    /// The `q` quantile (nearest rank), µs; NaN without samples.
    fn percentile_us(&self, q: f64) -> f64 {
        let mut v = self.latency_ns.clone();
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_unstable();
        let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1] as f64 / 1_000.0
    }

    fn mean_us(&self) -> f64 {
        let n = self.latency_ns.len().max(1) as f64;
        self.latency_ns.iter().sum::<u64>() as f64 / n / 1_000.0
    }

    fn sender_cpu_share(&self) -> f64 {
        self.sender_cpu_ns as f64 / self.sender_wall_ns.max(1) as f64
    }

    /// The whole process's CPU time per command sent, µs (both sides, the sender's spin
    /// included: subtract raw UDP's for the transport's own).
    fn cpu_per_command_us(&self) -> f64 {
        self.process_cpu_ns as f64 / self.commands.max(1) as f64 / 1_000.0
    }

    /// Mean wall time of one `send` call on the sender thread, µs.
    fn send_us(&self) -> f64 {
        self.send_ns as f64 / self.commands.max(1) as f64 / 1_000.0
    }

    fn process_cpu_share(&self) -> f64 {
        self.process_cpu_ns as f64 / self.process_wall_ns.max(1) as f64
    }
}
