//! An outsider against the link (issue 11), with the real stations over QUIC on 127.0.0.1:
//!
//! - **stalled handshakes**: a client sends a ClientHello every second and never answers (a
//!   relay carries its packets to the slave and nothing back). Before, the slave ran one
//!   handshake at a time, each allowed 5 s, and no master got in; now handshakes run side by
//!   side, the silent ones are asked for a QUIC Retry under load, and three masters in a row
//!   must each connect within 1 s of starting (their own log: `connecting to the slave` to
//!   `connected to the slave`, and the slave's hello after it);
//! - **a forged close**: an on-path relay between master and slave reads the master's first
//!   Initial packet (its connection IDs are in the clear, and the Initial keys follow from
//!   the destination ID, RFC 9001 §5.2) and answers it with an Initial CONNECTION_CLOSE of
//!   its own making, claiming a TLS `bad_certificate` refusal. Before, the master took it for
//!   a certificate refusal and exited; now it retries, connects through the same relay and
//!   runs to its end;
//! - **out of file descriptors**: the master's open-file limit is lowered (prlimit) to 3, so
//!   that it can open no descriptor, and the slave is killed and restarted. Before, the master's
//!   reconnect bound a new UDP socket, failed with `EMFILE` and exited; now it reconnects on
//!   the endpoint it keeps.
//!
//! Each figure is printed; docs/RELIABILITY.md (Security/Link) has them.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{
    log_field, log_time_s, restart_slave_and_time_reconnect, start_master, start_slave, Process,
};

const WAIT: Duration = Duration::from_secs(30);
/// The bound on a legitimate master's connect, ms.
const CONNECT_BOUND_MS: f64 = 1_000.0;

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

/// A UDP relay thread pair between one client and `server`, bounded to a minute. Packets
/// from the client go to `to_server` first, which may inject packets back to the client
/// (through `front`) and says whether to forward the packet; packets from the server go
/// back unless `one_way`.
struct Relay {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Relay {
    fn start(
        server: SocketAddr,
        one_way: bool,
        mut to_server: impl FnMut(&[u8], &UdpSocket, SocketAddr) -> bool + Send + 'static,
    ) -> Relay {
        let front = UdpSocket::bind("127.0.0.1:0").unwrap();
        let back = UdpSocket::bind("127.0.0.1:0").unwrap();
        back.connect(server).unwrap();
        for s in [&front, &back] {
            s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        }
        let addr = front.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let client = Arc::new(std::sync::Mutex::new(None::<SocketAddr>));
        let end = Instant::now() + Duration::from_secs(60);
        let mut threads = Vec::new();
        {
            let (front, back) = (front.try_clone().unwrap(), back.try_clone().unwrap());
            let (stop, client) = (Arc::clone(&stop), Arc::clone(&client));
            threads.push(std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                    if let Ok((n, from)) = front.recv_from(&mut buf) {
                        *client.lock().unwrap() = Some(from);
                        if to_server(&buf[..n], &front, from) {
                            let _ = back.send(&buf[..n]);
                        }
                    }
                }
            }));
        }
        {
            let stop = Arc::clone(&stop);
            threads.push(std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                    if let Ok(n) = back.recv(&mut buf) {
                        let to = *client.lock().unwrap();
                        if let (Some(to), false) = (to, one_way) {
                            let _ = front.send_to(&buf[..n], to);
                        }
                    }
                }
            }));
        }
        Relay {
            addr,
            stop,
            threads,
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The ms from a master's `connecting to the slave` line to its `connected to the slave`
/// line of `session`, once the slave has said hello on it; panics with its log otherwise.
fn connect_ms(master: &Process, session: &str) -> f64 {
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    let log = || master.stderr().join("\n");
    assert!(hello.is_some(), "no session:\n{}", log());
    let lines = master.stderr();
    let start = lines
        .iter()
        .find(|l| l.contains("connecting to the slave"))
        .unwrap_or_else(|| panic!("no start line:\n{}", log()));
    let connected = lines
        .iter()
        .find(|l| l.contains("connected to the slave") && log_field(l, "session") == Some(session))
        .unwrap_or_else(|| panic!("not connected:\n{}", log()));
    (log_time_s(connected) - log_time_s(start)) * 1000.0
}

/// Stalled handshakes: a quinn client behind a one-way relay, one new connection attempt a
/// second, each kept open (a dropped one would send a close) and never answered.
struct Staller {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<usize>>,
}

impl Staller {
    fn start(slave: SocketAddr, every: Duration, at_most: usize) -> Staller {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let relay = Relay::start(slave, true, |_, _, _| true);
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .unwrap();
            runtime.block_on(async {
                let endpoint = quinn::Endpoint::client("127.0.0.1:0".parse().unwrap()).unwrap();
                let mut stalled = Vec::new();
                while !stopped.load(Ordering::Relaxed) && stalled.len() < at_most {
                    let c = endpoint
                        .connect_with(client_config(), relay.addr, "slave")
                        .unwrap();
                    stalled.push(c);
                    tokio::time::sleep(every).await;
                }
                let n = stalled.len();
                while !stopped.load(Ordering::Relaxed) {
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                n
            })
        });
        Staller {
            stop,
            thread: Some(thread),
        }
    }

    /// Stops; returns how many ClientHellos were sent.
    fn stop(mut self) -> usize {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

/// A TLS client config with ALPN `teleop/1` and no certificate: enough for a ClientHello.
#[allow(deprecated)] // ring: the link's own choice (link/src/tls.rs)
fn client_config() -> quinn::ClientConfig {
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut tls = rustls::ClientConfig::builder_with_provider(provider)
        .with_protocol_versions(&[&rustls::version::TLS13])
        .unwrap()
        .with_root_certificates(rustls::RootCertStore::empty())
        .with_no_client_auth();
    tls.alpn_protocols = vec![b"teleop/1".to_vec()];
    let tls = quinn::crypto::rustls::QuicClientConfig::try_from(tls).unwrap();
    quinn::ClientConfig::new(Arc::new(tls))
}

#[test]
fn masters_connect_within_a_second_while_a_client_stalls_a_handshake_every_second() {
    let dir = certs_dir();
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let staller = Staller::start(addr, Duration::from_secs(1), 40);
    // Let stalled handshakes pile up first (five of them: before, 25 s of queue).
    std::thread::sleep(Duration::from_millis(4_500));
    let mut figures = Vec::new();
    for _ in 0..3 {
        let mut master = start_master(dir.path(), &addr.to_string(), &["--duration-s", "1.5"]);
        let ms = connect_ms(&master, "1");
        let status = master.wait(WAIT);
        assert!(status.success(), "{}", master.stderr().join("\n"));
        figures.push(ms);
    }
    let sent = staller.stop();
    let slave_log = slave.stderr().join("\n");
    eprintln!("{sent} stalled ClientHellos at 1/s; three masters connected after {figures:.0?} ms");
    // The silent clients were asked to prove their address under load.
    assert!(slave_log.contains("QUIC Retry"), "{slave_log}");
    for ms in figures {
        assert!(
            ms <= CONNECT_BOUND_MS,
            "a master connected after {ms:.0} ms"
        );
    }
}

/// A QUIC variable-length integer (RFC 9000 §16), in its 2-byte form or shorter.
fn varint(v: u64) -> Vec<u8> {
    match v {
        0..=63 => vec![v as u8],
        64..=16383 => vec![0x40 | (v >> 8) as u8, v as u8],
        _ => panic!("{v} needs a longer varint"),
    }
}

/// What an on-path host can make of a client's Initial packet: an Initial from "the server"
/// carrying CONNECTION_CLOSE with CRYPTO_ERROR 0x12a (TLS alert 42, bad_certificate). The
/// client's connection IDs are in the packet's clear header, and the server's Initial keys
/// derive from the destination ID alone (RFC 9001 §5.2), so anyone who sees the packet can
/// protect one the client accepts. `None` if `packet` is not a QUIC v1 Initial.
fn forged_close(packet: &[u8]) -> Option<Vec<u8>> {
    let first = *packet.first()?;
    if first & 0xf0 != 0xc0 || packet.get(1..5)? != [0, 0, 0, 1] {
        return None; // not a long-header v1 Initial
    }
    let dcid_len = usize::from(*packet.get(5)?);
    let dcid = packet.get(6..6 + dcid_len)?;
    let scid_len = usize::from(*packet.get(6 + dcid_len)?);
    let scid = packet.get(7 + dcid_len..7 + dcid_len + scid_len)?;
    let suite = rustls::crypto::ring::cipher_suite::TLS13_AES_128_GCM_SHA256
        .tls13()?
        .quic_suite()?;
    let keys = suite.keys(dcid, rustls::Side::Server, rustls::quic::Version::V1);

    const PN_LEN: usize = 4;
    const TAG_LEN: usize = 16;
    const DATAGRAM: usize = 1200;
    let mut header = vec![0xc0 | (PN_LEN as u8 - 1), 0, 0, 0, 1];
    header.push(scid.len() as u8);
    header.extend_from_slice(scid); // to the client's connection ID
    header.push(8);
    header.extend_from_slice(&[0x5a; 8]); // "the server's" ID: anything
    header.push(0); // no token
    let length_at = header.len();
    let pn_at = length_at + 2;
    let payload_len = DATAGRAM - pn_at - PN_LEN - TAG_LEN;
    // The length, in the 2-byte varint form.
    let len = (PN_LEN + payload_len + TAG_LEN) as u16;
    header.extend_from_slice(&(0x4000 | len).to_be_bytes());
    header.extend_from_slice(&[0; PN_LEN]); // packet number 0

    let reason = b"forged by an on-path host";
    let mut payload = vec![0x1c]; // CONNECTION_CLOSE, QUIC layer
    payload.extend(varint(0x12a)); // CRYPTO_ERROR: TLS alert bad_certificate
    payload.extend(varint(0x06)); // in a CRYPTO frame
    payload.extend(varint(reason.len() as u64));
    payload.extend_from_slice(reason);
    payload.resize(payload_len, 0); // PADDING
    let tag = keys
        .local
        .packet
        .encrypt_in_place(0, &header, &mut payload)
        .ok()?;
    let mut out = header;
    out.extend_from_slice(&payload);
    out.extend_from_slice(tag.as_ref());
    let sample_at = pn_at + 4;
    let sample = out[sample_at..sample_at + keys.local.header.sample_len()].to_vec();
    let (first, rest) = out.split_at_mut(1);
    keys.local
        .header
        .encrypt_in_place(
            &sample,
            &mut first[0],
            &mut rest[pn_at - 1..pn_at - 1 + PN_LEN],
        )
        .ok()?;
    Some(out)
}

#[test]
fn a_forged_initial_close_makes_the_master_reconnect_not_exit() {
    let dir = certs_dir();
    let (slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let forged = Arc::new(AtomicBool::new(false));
    let done = Arc::clone(&forged);
    let relay = Relay::start(addr, false, move |packet, front, client| {
        if !done.load(Ordering::Relaxed) {
            if let Some(close) = forged_close(packet) {
                front.send_to(&close, client).unwrap();
                done.store(true, Ordering::Relaxed);
            }
        }
        true
    });
    let mut master = start_master(dir.path(), &relay.addr.to_string(), &["--duration-s", "4"]);
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    let log = master.stderr().join("\n");
    assert!(
        forged.load(Ordering::Relaxed),
        "no Initial to forge a close for"
    );
    assert!(hello.is_some(), "no session after the forged close:\n{log}");
    let lines = master.stderr();
    let refused = lines
        .iter()
        .find(|l| l.contains("forged by an on-path host"))
        .unwrap_or_else(|| panic!("the master never saw the forged close:\n{log}"));
    let connected = lines
        .iter()
        .find(|l| l.contains("connected to the slave"))
        .expect("connected");
    eprintln!(
        "forged Initial CONNECTION_CLOSE (CRYPTO_ERROR 0x12a): the master connected {:.0} ms \
         after it",
        (log_time_s(connected) - log_time_s(refused)) * 1000.0
    );
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(
        status.success(),
        "the master exited on the forged close:\n{log}"
    );
    assert!(!log.contains("panicked"), "{log}");
    drop(relay);
    drop(slave);
}

/// Sets the soft RLIMIT_NOFILE of `pid` (a child of ours, same user).
fn set_open_file_limit(pid: u32, soft: u64) {
    let mut old = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: valid pointers; prlimit on our own child.
    unsafe {
        assert_eq!(
            libc::prlimit(
                pid as libc::pid_t,
                libc::RLIMIT_NOFILE,
                std::ptr::null(),
                &mut old
            ),
            0
        );
        let new = libc::rlimit {
            rlim_cur: soft as libc::rlim_t,
            rlim_max: old.rlim_max,
        };
        assert_eq!(
            libc::prlimit(
                pid as libc::pid_t,
                libc::RLIMIT_NOFILE,
                &new,
                std::ptr::null_mut()
            ),
            0,
            "prlimit: {}",
            std::io::Error::last_os_error()
        );
    }
}

#[test]
fn a_master_out_of_file_descriptors_reconnects_and_stays_up() {
    let dir = certs_dir();
    let (mut slave, addr) = start_slave(dir.path(), "127.0.0.1:0", &[], WAIT);
    let addr = addr.to_string();
    let mut master = start_master(dir.path(), &addr, &["--duration-s", "12"]);
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", master.stderr().join("\n"));
    // Commanding; then no descriptor left for it, and the slave gone and back.
    std::thread::sleep(Duration::from_millis(500));
    // 3: stdin, stdout and stderr. Every other descriptor it holds stays usable, but it
    // can open none, not even in place of one it closes (a freed socket's number is not
    // below the limit).
    let pid = master.id();
    let open = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .unwrap()
        .count();
    let limit = 3;
    set_open_file_limit(pid, limit);
    slave.kill();
    let (_slave2, ms) = restart_slave_and_time_reconnect(dir.path(), &addr, &master, "2", WAIT);
    eprintln!(
        "open-file limit {limit} with {open} open: reconnected {ms:.0} ms after the slave was back"
    );
    let status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    assert!(status.success(), "the master failed:\n{log}");
    assert!(!log.contains("Too many open files"), "{log}");
    assert!(!log.contains("panicked"), "{log}");
}
