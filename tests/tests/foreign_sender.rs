//! A foreign sender at the relay's listen port (issue 11, point 1): slave-station, the netem
//! relay and master-station on 127.0.0.1 over QUIC, and another socket flooding the relay's
//! listen port — 1-byte datagrams, datagrams that look like a client's QUIC Initial (version
//! 1, padded to 1200 bytes, random connection IDs) and datagrams that look like 1-RTT packets —
//! from before the master connects until 3 s into the session, at 3 kHz (bounded in count).
//!
//! The relay used to take the source of the latest datagram for its client: a 1-byte flood
//! stole the slave's datagrams meant for the master and the master went stale. Now:
//!
//! - not one datagram from the slave reaches the foreign socket;
//! - the master connects through the flood, the session carries on, and the master never
//!   goes stale (no `no word from the slave` line, no `session ended`);
//! - the relay binds its client once, and counts the flood's datagrams as `foreign` (all but
//!   the look-alike Initials it forwarded before cutting off a peer the slave never answers).
//!
//! The figures are printed for docs/RELIABILITY.md.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{http_addr, interrupt, log_field, start_master, start_netem, start_slave};

const WAIT: Duration = Duration::from_secs(40);
/// A token of 128 bits, as the relay requires.
const TOKEN: &str = "5f0c2a9e7d41b3c86e0f9a1d2b7c4e38";
/// The flood: batches of this many datagrams...
const BATCH: u64 = 3;
/// ...one every this long (3 kHz: faster than the master's 1 kHz)...
const PACE: Duration = Duration::from_millis(1);
/// ...from the relay's start until this long into the session...
const INTO_SESSION: Duration = Duration::from_secs(3);
/// ...and never more than this many datagrams.
const MAX_FLOOD: u64 = 200_000;
/// The relay forwards at most this many datagrams of a peer the slave never answers
/// (`teleop_netem_relay::client::MAX_UNANSWERED`), here the look-alike Initials.
const MAX_UNANSWERED: u64 = 64;

/// A cheap deterministic byte stream (xorshift), for the look-alikes' random parts.
struct Noise(u64);

impl Noise {
    fn fill(&mut self, out: &mut [u8]) {
        for b in out {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            *b = self.0 as u8;
        }
    }
}

/// The `i`-th datagram of the flood: a 1-byte datagram, an Initial look-alike or a 1-RTT
/// look-alike, in turn.
fn flood_datagram(i: u64, noise: &mut Noise) -> Vec<u8> {
    match i % 3 {
        0 => vec![0x40],
        1 => {
            let mut d = vec![0u8; 1200];
            noise.fill(&mut d);
            d[0] = 0xc0 | (d[0] & 0x0f); // long header, Initial
            d[1..5].copy_from_slice(&1u32.to_be_bytes()); // QUIC version 1
            d[5] = 8; // DCID length, then 8 random bytes
            d[14] = 8; // SCID length, then 8 random bytes
            d
        }
        _ => {
            let mut d = vec![0u8; 120];
            noise.fill(&mut d);
            d[0] = 0x40 | (d[0] & 0x3f); // short header
            d
        }
    }
}

#[test]
fn a_flood_at_the_relay_steals_nothing_and_the_master_never_goes_stale() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    std::fs::write(d.join("token"), format!("{TOKEN}\n")).unwrap();

    let (slave, slave_addr) = start_slave(d, "127.0.0.1:0", &[], WAIT);
    let (netem, listen) = start_netem(
        d,
        slave_addr,
        &[
            "--delay-ms",
            "5",
            "--http",
            "127.0.0.1:0",
            "--api-token-file",
            "token",
        ],
        WAIT,
    );
    let http = http_addr(&netem, WAIT);

    // The foreign socket: one thread floods, another counts what comes back.
    let foreign = UdpSocket::bind("127.0.0.1:0").unwrap();
    let foreign_addr = foreign.local_addr().unwrap();
    foreign
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let stop_flood = Arc::new(AtomicBool::new(false));
    let stolen = Arc::new(AtomicU64::new(0));
    let reader = std::thread::spawn({
        let (socket, stop, stolen) = (
            foreign.try_clone().unwrap(),
            Arc::clone(&stop),
            Arc::clone(&stolen),
        );
        move || {
            let mut buf = [0u8; 2048];
            while !stop.load(Ordering::Relaxed) {
                if socket.recv(&mut buf).is_ok() {
                    stolen.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    });
    let flooder = std::thread::spawn({
        let stop_flood = Arc::clone(&stop_flood);
        move || {
            let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
            let (mut i, mut sent) = (0u64, 0u64);
            let mut next = Instant::now();
            while i < MAX_FLOOD && !stop_flood.load(Ordering::Relaxed) {
                for _ in 0..BATCH {
                    if foreign
                        .send_to(&flood_datagram(i, &mut noise), listen)
                        .is_ok()
                    {
                        sent += 1;
                    }
                    i += 1;
                }
                next += PACE;
                std::thread::sleep(next.saturating_duration_since(Instant::now()));
            }
            sent
        }
    });

    // The master connects while the flood runs, and the session goes on under it.
    std::thread::sleep(Duration::from_millis(500));
    let mut master = start_master(d, &listen.to_string(), &["--duration-s", "30"]);
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", master.stderr().join("\n"));
    std::thread::sleep(INTO_SESSION);
    stop_flood.store(true, Ordering::Relaxed);
    let sent = flooder.join().unwrap();
    std::thread::sleep(Duration::from_secs(1));
    stop.store(true, Ordering::Relaxed);
    reader.join().unwrap();
    let stolen = stolen.load(Ordering::Relaxed);

    let body = ureq::get(&format!("http://{http}/api/netem/stats"))
        .call()
        .unwrap()
        .into_string()
        .unwrap();
    let stats: serde_json::Value = serde_json::from_str(&body).unwrap();
    interrupt(&master);
    let status = master.wait(WAIT);
    let mlog = master.stderr();
    assert!(status.success(), "{}", mlog.join("\n"));
    drop(slave);
    let nlog = netem.stderr();

    let foreign_dropped = stats["down"]["foreign"].as_u64().unwrap();
    let stale = mlog
        .iter()
        .filter(|l| l.contains("no word from the slave"))
        .count();
    let binds: Vec<&String> = nlog
        .iter()
        .filter(|l| l.contains("netem client bound"))
        .collect();
    eprintln!(
        "foreign flood: {sent} datagrams sent (1-byte, Initial and 1-RTT look-alikes), \
         {foreign_dropped} counted foreign, {stolen} stolen; the master went stale {stale} \
         times; client bound {} time(s); slave → master sent {}",
        binds.len(),
        stats["up"]["sent"]
    );
    assert_eq!(stolen, 0, "the foreign socket got the slave's datagrams");
    assert_eq!(stale, 0, "{}", mlog.join("\n"));
    assert!(!mlog.iter().any(|l| l.contains("session ended")));
    assert_eq!(binds.len(), 1, "{binds:?}");
    // The one client is the master: what the relay reports, and not the flood's socket.
    let client = stats["client"].as_str().unwrap_or_default();
    assert_eq!(log_field(binds[0], "client"), Some(client), "{stats}");
    assert_ne!(client, foreign_addr.to_string());
    // Every flood datagram the relay took in was dropped, bar the look-alike Initials it
    // forwarded before cutting the peer off; the kernel may drop a few on a loaded machine.
    assert!(foreign_dropped <= sent, "{foreign_dropped} > {sent}");
    assert!(
        foreign_dropped + MAX_UNANSWERED >= sent * 95 / 100,
        "{foreign_dropped} of {sent} counted"
    );
    // The session flowed under the flood (200 Hz upstream for over 3 s; a margin for load).
    assert!(stats["up"]["sent"].as_u64().unwrap() > 300, "{stats}");
}

#[test]
fn a_new_master_from_a_new_socket_takes_over_once_the_old_one_is_gone() {
    // The relay binds its client, but a master that restarts (or reconnects: every attempt
    // opens a new socket) must still get through: it completes its own handshake, and the
    // old client has gone silent.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    let (_slave, slave_addr) = start_slave(d, "127.0.0.1:0", &[], WAIT);
    let (netem, listen) = start_netem(d, slave_addr, &["--delay-ms", "5", "--http", "off"], WAIT);
    let mut first = start_master(d, &listen.to_string(), &["--duration-s", "60"]);
    let hello = first.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", first.stderr().join("\n"));
    std::thread::sleep(Duration::from_secs(1));
    first.kill();
    // The slave takes a new master once it has given up the old one (its idle timeout).
    let mut second = start_master(d, &listen.to_string(), &["--duration-s", "60"]);
    let hello = second.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(
        hello.is_some(),
        "the new master never got through:\n{}\nrelay:\n{}",
        second.stderr().join("\n"),
        netem.stderr().join("\n")
    );
    std::thread::sleep(Duration::from_secs(1));
    interrupt(&second);
    assert!(
        second.wait(WAIT).success(),
        "{}",
        second.stderr().join("\n")
    );
    let stale = second
        .stderr()
        .iter()
        .filter(|l| l.contains("no word from the slave"))
        .count();
    assert_eq!(stale, 0, "{}", second.stderr().join("\n"));
    // The relay's client moved from the first master to the second (through the second's
    // earlier attempts, which the slave refused while it still held the first session).
    let binds: Vec<String> = netem
        .stderr()
        .into_iter()
        .filter(|l| l.contains("netem client bound"))
        .collect();
    assert!(binds.len() >= 2, "{binds:?}");
    assert_ne!(
        log_field(&binds[0], "client"),
        log_field(binds.last().unwrap(), "client")
    );
}
