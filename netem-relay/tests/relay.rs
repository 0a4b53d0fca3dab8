//! The relay in-process, over loopback: a client socket, the relay, a server socket.
//!
//! Timing assertions are one-sided where they can be (a packet is never early: its delay is at
//! least the configured one) and generous where they cannot; every loop is bounded in count
//! and time.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use teleop_netem::{LinkConfig, Loss, PathConfig};
use teleop_netem_relay::{ClientPolicy, Relay, RelayConfig, RelayError, RelayHandle, RelayStats};

const LOCALHOST: &str = "127.0.0.1:0";
/// Longest any test waits for a condition.
const PATIENCE: Duration = Duration::from_secs(5);

/// What a server received: arrival time and payload, in arrival order.
type Log = Arc<Mutex<Vec<(Instant, Vec<u8>)>>>;

/// A server behind the relay: records what arrives, echoes it back if asked.
struct Server {
    addr: SocketAddr,
    socket: UdpSocket,
    received: Log,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Server {
    fn start(echo: bool) -> Self {
        let socket = UdpSocket::bind(LOCALHOST).unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(10)))
            .unwrap();
        let addr = socket.local_addr().unwrap();
        let received: Log = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = thread::spawn({
            let (socket, received, stop) = (
                socket.try_clone().unwrap(),
                Arc::clone(&received),
                Arc::clone(&stop),
            );
            move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) {
                    if let Ok((n, from)) = socket.recv_from(&mut buf) {
                        received
                            .lock()
                            .unwrap()
                            .push((Instant::now(), buf[..n].to_vec()));
                        if echo {
                            socket.send_to(&buf[..n], from).unwrap();
                        }
                    }
                }
            }
        });
        Self {
            addr,
            socket,
            received,
            stop,
            thread: Some(thread),
        }
    }

    fn count(&self) -> usize {
        self.received.lock().unwrap().len()
    }

    fn payloads(&self) -> Vec<Vec<u8>> {
        let received = self.received.lock().unwrap();
        received.iter().map(|(_, p)| p.clone()).collect()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            thread.join().unwrap();
        }
    }
}

/// A relay in front of `server` for plain UDP: the first socket to send is its client.
fn relay(server: &Server, path: PathConfig, seed: u64) -> RelayHandle {
    Relay::start(RelayConfig {
        listen: LOCALHOST.parse().unwrap(),
        forward: server.addr,
        client: ClientPolicy::FirstSender,
        path,
        seed,
    })
    .unwrap()
}

fn client(relay: &RelayHandle) -> UdpSocket {
    let socket = UdpSocket::bind(LOCALHOST).unwrap();
    socket.connect(relay.local_addr()).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    socket
}

fn both(link: LinkConfig) -> PathConfig {
    PathConfig::symmetric(link)
}

fn down_only(link: LinkConfig) -> PathConfig {
    PathConfig {
        down: link,
        up: LinkConfig::default(),
    }
}

/// Poll `cond` until it holds; panics with `what` after [`PATIENCE`].
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + PATIENCE;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        thread::sleep(Duration::from_millis(2));
    }
}

/// Wait until the relay has taken in `n` client packets and released or dropped them all.
fn wait_settled(relay: &RelayHandle, n: u64) -> RelayStats {
    let mut stats = relay.stats();
    wait_for("the relay to take in and release every packet", || {
        stats = relay.stats();
        stats.down.model.received == n && stats.down.model.in_queue == 0
    });
    stats
}

/// Send `n` packets `make(i)` as fast as the relay and the server keep up: at most
/// [`WINDOW`] waiting in either one's socket buffer, so that the kernel never drops one even
/// when a thread is descheduled for a while (the test would then wait for a packet that is
/// gone).
fn send_windowed(
    client: &UdpSocket,
    relay: &RelayHandle,
    server: &Server,
    n: u32,
    make: impl Fn(u32) -> Vec<u8>,
) {
    const WINDOW: u64 = 32;
    for i in 0..n {
        let deadline = Instant::now() + PATIENCE;
        loop {
            let stats = relay.stats();
            let at_relay = u64::from(i) - stats.down.model.received;
            let at_server = stats.down.sent.saturating_sub(server.count() as u64);
            if at_relay < WINDOW && at_server < WINDOW {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "the relay or the server stalled at packet {i}: {at_relay} at the relay, \
                 {at_server} at the server, {stats:?}"
            );
            thread::sleep(Duration::from_micros(100));
        }
        client.send(&make(i)).unwrap();
    }
}

fn seq_payload(i: u32) -> Vec<u8> {
    i.to_le_bytes().to_vec()
}

/// One ping through the relay: the round-trip time.
fn ping(client: &UdpSocket, seq: u32) -> Duration {
    let sent = Instant::now();
    client.send(&seq.to_le_bytes()).unwrap();
    let mut buf = [0u8; 16];
    loop {
        let n = client.recv(&mut buf).expect("echo reply");
        if buf[..n] == seq.to_le_bytes() {
            return sent.elapsed();
        }
    }
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn seqs(payloads: &[Vec<u8>]) -> Vec<u32> {
    payloads
        .iter()
        .map(|p| u32::from_le_bytes(p[..4].try_into().unwrap()))
        .collect()
}

#[test]
fn round_trip_is_twice_the_one_way_delay() {
    let server = Server::start(true);
    let relay = relay(&server, both(LinkConfig::with_delay_ms(20.0)), 1);
    let client = client(&relay);
    let rtts: Vec<Duration> = (0..15).map(|i| ping(&client, i)).collect();
    for rtt in &rtts {
        assert!(*rtt >= Duration::from_millis(40), "early: {rtt:?}");
    }
    let med = median(rtts);
    assert!(
        med <= Duration::from_millis(60),
        "median round trip {med:?}"
    );

    let stats = relay.stop().unwrap();
    assert_eq!(stats.down.model.delivered, 15);
    assert_eq!((stats.down.sent, stats.up.sent), (15, 15));
    assert_eq!(stats.client, Some(client.local_addr().unwrap()));
}

#[test]
fn full_loss_drops_everything_and_counts_it() {
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            loss: Loss::random(1.0),
            ..LinkConfig::default()
        }),
        2,
    );
    let client = client(&relay);
    send_windowed(&client, &relay, &server, 200, seq_payload);
    let stats = wait_settled(&relay, 200);
    assert_eq!(stats.down.model.dropped_loss, 200);
    assert_eq!((stats.down.model.delivered, stats.down.sent), (0, 0));
    thread::sleep(Duration::from_millis(50));
    assert_eq!(server.count(), 0);
}

#[test]
fn partial_loss_drops_about_that_fraction() {
    const N: u32 = 2_000;
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            loss: Loss::random(0.3),
            ..LinkConfig::default()
        }),
        3,
    );
    let client = client(&relay);
    send_windowed(&client, &relay, &server, N, seq_payload);
    let stats = wait_settled(&relay, N.into());
    let lost = stats.down.model.dropped_loss as f64 / f64::from(N);
    assert!((0.25..=0.35).contains(&lost), "lost fraction {lost}");
    assert_eq!(
        stats.down.model.delivered + stats.down.model.dropped_loss,
        u64::from(N)
    );
    wait_for("the server to see every delivered packet", || {
        server.count() as u64 == stats.down.sent
    });
    assert_eq!(stats.down.sent, stats.down.model.delivered);
}

#[test]
fn duplicates_arrive_twice() {
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            duplicate_probability: 1.0,
            ..LinkConfig::default()
        }),
        4,
    );
    let client = client(&relay);
    send_windowed(&client, &relay, &server, 100, seq_payload);
    let stats = wait_settled(&relay, 100);
    assert_eq!(stats.down.model.duplicated, 100);
    assert_eq!(stats.down.model.delivered, 200);
    wait_for("200 copies at the server", || server.count() == 200);
    let mut got = seqs(&server.payloads());
    got.sort_unstable();
    let expected: Vec<u32> = (0..100).flat_map(|i| [i, i]).collect();
    assert_eq!(got, expected);
}

#[test]
fn jitter_without_reorder_keeps_the_order() {
    const N: u32 = 300;
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            delay_ms: 5.0,
            jitter_ms: 4.0,
            ..LinkConfig::default()
        }),
        5,
    );
    let client = client(&relay);
    for i in 0..N {
        client.send(&i.to_le_bytes()).unwrap();
        thread::sleep(Duration::from_micros(300));
    }
    wait_settled(&relay, N.into());
    wait_for("every packet at the server", || {
        server.count() == N as usize
    });
    assert_eq!(seqs(&server.payloads()), (0..N).collect::<Vec<_>>());
}

#[test]
fn reorder_lets_packets_overtake() {
    const N: u32 = 100;
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            delay_ms: 20.0,
            reorder_probability: 0.5,
            ..LinkConfig::default()
        }),
        6,
    );
    let client = client(&relay);
    for i in 0..N {
        client.send(&i.to_le_bytes()).unwrap();
        thread::sleep(Duration::from_millis(1));
    }
    let stats = wait_settled(&relay, N.into());
    assert!(stats.down.model.reordered > 0);
    wait_for("every packet at the server", || {
        server.count() == N as usize
    });
    let got = seqs(&server.payloads());
    assert!(
        got.windows(2).any(|w| w[0] > w[1]),
        "no packet overtook: {got:?}"
    );
    let mut sorted = got.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..N).collect::<Vec<_>>());
}

#[test]
fn live_config_change_applies_to_new_packets() {
    let server = Server::start(true);
    let relay = relay(&server, PathConfig::default(), 7);
    let client = client(&relay);
    let fast = median((0..5).map(|i| ping(&client, i)).collect());
    assert!(
        fast < Duration::from_millis(20),
        "undelayed round trip {fast:?}"
    );

    let slow = both(LinkConfig::with_delay_ms(30.0));
    relay.set_config(slow.clone()).unwrap();
    assert_eq!(relay.config(), slow);
    for i in 10..15 {
        let rtt = ping(&client, i);
        assert!(
            rtt >= Duration::from_millis(60),
            "early after the change: {rtt:?}"
        );
    }

    let bad = both(LinkConfig::with_delay_ms(-1.0));
    assert_eq!(relay.set_config(bad).unwrap_err().field(), "delay_ms");
    assert_eq!(relay.config(), slow);
}

#[test]
fn rate_limit_serialises_packets() {
    // 100-byte payloads are 128 bytes on the wire (IPv4 + UDP headers): 1024 bit, 10.24 ms
    // each at 100 kbit/s.
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            rate_kbit: Some(100.0),
            ..LinkConfig::default()
        }),
        8,
    );
    let client = client(&relay);
    let start = Instant::now();
    for i in 0..10u32 {
        let mut payload = [0u8; 100];
        payload[..4].copy_from_slice(&i.to_le_bytes());
        client.send(&payload).unwrap();
    }
    wait_for("ten packets at the server", || server.count() == 10);
    let last = server.received.lock().unwrap()[9].0;
    let took = last - start;
    assert!(took >= Duration::from_micros(102_400), "took {took:?}");
}

#[test]
fn queue_limit_drops_the_excess() {
    let server = Server::start(false);
    let relay = relay(
        &server,
        down_only(LinkConfig {
            delay_ms: 1_000.0,
            queue_limit_packets: 10,
            ..LinkConfig::default()
        }),
        9,
    );
    let client = client(&relay);
    send_windowed(&client, &relay, &server, 50, seq_payload);
    wait_for("50 packets in", || relay.stats().down.model.received == 50);
    let stats = relay.stats();
    assert_eq!(stats.down.model.dropped_queue, 40);
    assert_eq!(stats.down.model.in_queue, 10);
    assert!(stats.down.model.is_balanced());
}

#[test]
fn replies_stay_with_the_client_and_other_senders_are_dropped_and_counted() {
    let server = Server::start(true);
    let relay = relay(&server, PathConfig::default(), 10);

    // Before any client has sent, the server's packets have nowhere to go.
    server
        .socket
        .send_to(b"early", relay.forward_local_addr())
        .unwrap();
    wait_for("the unroutable packet to be counted", || {
        relay.stats().up.no_peer == 1
    });

    let (a, b) = (client(&relay), client(&relay));
    assert!(ping(&a, 1) < PATIENCE);
    assert_eq!(relay.stats().client, Some(a.local_addr().unwrap()));
    // Another sender (issue 11: it used to take the replies over) gets nothing through
    // either way: its datagrams are dropped at the listen socket and counted.
    for i in 0..20u32 {
        b.send(&seq_payload(i)).unwrap();
    }
    wait_for("the foreign datagrams to be counted", || {
        relay.stats().down.foreign == 20
    });
    b.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    assert!(
        b.recv(&mut [0u8; 64]).is_err(),
        "the other sender got a reply"
    );
    assert!(ping(&a, 3) < PATIENCE);
    let stats = relay.stats();
    assert_eq!(stats.client, Some(a.local_addr().unwrap()));
    assert_eq!(stats.down.model.received, 2, "only the client's went in");
}

#[test]
fn a_tiny_rate_changed_back_leaves_nothing_wedged() {
    // Issue 11: `rate_kbit: 1e-300` wedged the queue for good, even after it was reverted.
    // Such a rate is now refused; at the least accepted, 1 kbit/s, 20 packets of 128 bytes
    // on the wire queue up for 20 s. Changed back to unlimited, they are all through at once
    // (PATIENCE is 5 s), and new packets flow.
    let server = Server::start(false);
    let relay = relay(&server, PathConfig::default(), 11);
    let tiny = down_only(LinkConfig {
        rate_kbit: Some(1e-300),
        ..LinkConfig::default()
    });
    assert_eq!(relay.set_config(tiny).unwrap_err().field(), "rate_kbit");
    relay
        .set_config(down_only(LinkConfig {
            rate_kbit: Some(1.0),
            ..LinkConfig::default()
        }))
        .unwrap();
    let client = client(&relay);
    for i in 0..20u32 {
        client.send(&[i as u8; 100]).unwrap();
    }
    wait_for("the backlog to build", || {
        relay.stats().down.model.received == 20
    });
    thread::sleep(Duration::from_millis(50));
    assert!(
        server.count() <= 1,
        "{} through at 1 kbit/s",
        server.count()
    );
    relay.set_config(PathConfig::default()).unwrap();
    // The change reaches the model with the next packet that arrives after it.
    client.send(&[99; 100]).unwrap();
    wait_for("the backlog and the new packet at the server", || {
        server.count() == 21
    });
    for i in 0..10u32 {
        client.send(&seq_payload(i)).unwrap();
    }
    wait_for("new packets to flow", || server.count() == 31);
    assert_eq!(relay.stats().down.model.in_queue, 0);
}

#[test]
fn stop_joins_the_threads_and_frees_the_port() {
    let server = Server::start(false);
    let relay = relay(&server, down_only(LinkConfig::with_delay_ms(10_000.0)), 11);
    let addr = relay.local_addr();
    let client = client(&relay);
    for i in 0..5u32 {
        client.send(&i.to_le_bytes()).unwrap();
    }
    wait_for("5 packets in", || relay.stats().down.model.received == 5);
    assert!(relay.is_running());

    let started = Instant::now();
    let stats = relay.stop().unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(1),
        "stop took {:?}",
        started.elapsed()
    );
    assert_eq!(stats.down.model.in_queue, 5);
    assert_eq!(server.count(), 0);
    UdpSocket::bind(addr).expect("the listen port is free again");
}

#[test]
fn bad_config_is_refused_at_start() {
    let server = Server::start(false);
    let err = Relay::start(RelayConfig {
        path: down_only(LinkConfig {
            duplicate_probability: 2.0,
            ..LinkConfig::default()
        }),
        ..RelayConfig::new(LOCALHOST.parse().unwrap(), server.addr)
    })
    .unwrap_err();
    assert!(err.to_string().contains("duplicate_probability"), "{err}");
}

#[test]
fn realtime_priority_is_range_checked() {
    let server = Server::start(true);
    let relay = relay(&server, PathConfig::default(), 12);
    let err = relay.set_realtime_priority(0).unwrap_err();
    assert!(err.to_string().contains("SCHED_FIFO priority 0"), "{err}");
    // Allowed or not (root or CAP_SYS_NICE), the relay keeps relaying.
    let _ = relay.set_realtime_priority(1);
    let client = client(&relay);
    assert!(ping(&client, 1) < PATIENCE);
}

#[test]
fn relays_over_ipv6() {
    let Ok(server) = UdpSocket::bind("[::1]:0") else {
        eprintln!("no IPv6 loopback here: skipped");
        return;
    };
    server
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let relay = Relay::start(RelayConfig {
        path: down_only(LinkConfig::with_delay_ms(5.0)),
        client: ClientPolicy::FirstSender,
        ..RelayConfig::new("[::1]:0".parse().unwrap(), server.local_addr().unwrap())
    })
    .unwrap();
    let client = UdpSocket::bind("[::1]:0").unwrap();
    let sent = Instant::now();
    client.send_to(b"v6", relay.local_addr()).unwrap();
    let mut buf = [0u8; 8];
    let n = server.recv(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"v6");
    assert!(sent.elapsed() >= Duration::from_millis(5));
}

#[test]
fn forwarding_to_itself_is_refused() {
    let port = UdpSocket::bind(LOCALHOST).unwrap().local_addr().unwrap();
    // `port` is free again once the probe socket is dropped; listen and forward both there.
    match Relay::start(RelayConfig::new(port, port)).unwrap_err() {
        RelayError::Bind { .. } => {} // another socket took the port meanwhile: nothing to see
        err => assert!(err.to_string().contains("loop"), "{err}"),
    }
}
