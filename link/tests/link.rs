//! The QUIC link over real sockets on 127.0.0.1: handshake and ALPN, mutual-TLS refusals,
//! datagrams (newest wins), the control stream, keep-alive, reconnecting, and congestion
//! control through a lossy, delaying UDP proxy. Every test is bounded by a timeout.

mod common;
use common::command;

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::future::Future;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use teleop_link::control_stream::PREFACE;
use teleop_link::tls::pem_encode;
use teleop_link::{
    connect_with_retry, keygen, Backoff, BackoffConfig, CloseCode, CongestionControl, Connector,
    FrameError, KeygenOptions, Link, LinkConfig, LinkError, Pki, RetryLimit, TlsError, TlsIdentity,
    Validity, ALPN,
};
use teleop_wire::{
    EStop, EStopReason, Envelope, ForceSample, Heartbeat, HeartbeatEcho, Hello, Message, Mode,
    ModeSwitch, Role, SeqCounter, SessionId, PROTOCOL_VERSION,
};

const LOCALHOST: &str = "127.0.0.1:0";

/// Runs a test body on a 2-thread runtime, failing it after `limit`.
fn run<F: Future<Output = ()>>(limit: Duration, body: F) {
    logs(); // install the capturing subscriber first
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
        .block_on(async {
            tokio::time::timeout(limit, body)
                .await
                .expect("test timed out")
        });
}

/// Everything logged by any test in this binary (tests run in parallel, so search it for
/// lines that only one test can produce).
fn logs() -> String {
    static BUF: OnceLock<Arc<Mutex<Vec<u8>>>> = OnceLock::new();
    let buf = BUF.get_or_init(|| {
        let buf = Arc::new(Mutex::new(Vec::new()));
        let writer = Arc::clone(&buf);
        tracing_subscriber::fmt()
            .with_max_level(tracing::Level::INFO)
            .with_ansi(false)
            .with_writer(move || Capture(Arc::clone(&writer)))
            .try_init()
            .ok();
        buf
    });
    String::from_utf8_lossy(&buf.lock().unwrap()).into_owned()
}

struct Capture(Arc<Mutex<Vec<u8>>>);

impl Write for Capture {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(bytes);
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn pki() -> Pki {
    Pki::generate(&KeygenOptions::default()).unwrap()
}

fn localhost() -> SocketAddr {
    LOCALHOST.parse().unwrap()
}

/// A slave listening on loopback and a master connected to it.
async fn pair(master: &TlsIdentity, slave: &TlsIdentity, config: &LinkConfig) -> (Link, Link) {
    let listener = Link::listen_with(localhost(), slave, config).unwrap();
    let addr = listener.local_addr().unwrap();
    let (m, s) = tokio::join!(
        Link::connect_with(addr, master, "slave", config),
        listener.accept()
    );
    (m.unwrap(), s.unwrap())
}

/// Tries to connect `master` to a slave with identity `slave`: both sides' results.
async fn attempt(
    master: &TlsIdentity,
    slave: &TlsIdentity,
) -> (Result<Link, LinkError>, Result<Link, LinkError>) {
    let listener = Link::listen(localhost(), slave).unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::join!(Link::connect(addr, master, "slave"), listener.accept())
}

fn certs(pem: &str) -> Vec<CertificateDer<'static>> {
    CertificateDer::pem_slice_iter(pem.as_bytes())
        .collect::<Result<_, _>>()
        .unwrap()
}

#[test]
fn handshake_with_keygen_files_succeeds_and_negotiates_teleop_1() {
    let dir = tempfile::tempdir().unwrap();
    let paths = keygen(dir.path()).unwrap();
    for file in [
        "ca.pem",
        "master.pem",
        "master.key",
        "slave.pem",
        "slave.key",
    ] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&paths.master_key)
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
    }
    // A second keygen into the same directory refuses to replace the CA.
    match keygen(dir.path()) {
        Err(TlsError::Exists { path }) => assert!(path.ends_with("ca.pem")),
        other => panic!("expected Exists, got {other:?}"),
    }
    let master = TlsIdentity::load_dir(dir.path(), Role::Master).unwrap();
    let slave = TlsIdentity::load(&paths.slave_cert, &paths.slave_key, &paths.ca_cert).unwrap();
    run(Duration::from_secs(20), async {
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        // The slave's certificate answers to its role name, localhost and the loopback IP.
        for name in ["slave", "localhost", "127.0.0.1"] {
            let (m, s) = tokio::join!(Link::connect(addr, &master, name), listener.accept());
            let (m, s) = (m.unwrap(), s.unwrap());
            assert_eq!(m.alpn().as_deref(), Some(ALPN));
            assert_eq!(s.alpn().as_deref(), Some(b"teleop/1".as_slice()));
            assert_eq!((m.role(), s.role()), (Role::Master, Role::Slave));
            m.close();
            assert!(matches!(
                s.closed().await,
                quinn::ConnectionError::ApplicationClosed(_)
            ));
        }
        // But not to a name it does not carry.
        let (m, _) = tokio::join!(Link::connect(addr, &master, "elsewhere.example"), async {
            tokio::time::timeout(Duration::from_secs(3), listener.accept()).await
        });
        let err = m.unwrap_err();
        assert!(err.is_tls_refusal(), "{err}");
        assert!(err.to_string().contains("not valid for name"), "{err}");
    });
}

#[test]
fn load_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let paths = keygen(dir.path()).unwrap();
    let missing = dir.path().join("nope.pem");
    let err = TlsIdentity::load(&missing, &paths.master_key, &paths.ca_cert).unwrap_err();
    assert!(matches!(err, TlsError::Io { .. }));
    assert!(err.to_string().contains("nope.pem"), "{err}");
    // A key file given as the certificate.
    let err = TlsIdentity::load(&paths.master_key, &paths.master_key, &paths.ca_cert).unwrap_err();
    assert!(
        matches!(
            err,
            TlsError::Pem {
                what: "certificate",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("master.key"), "{err}");
    // A certificate given as the key.
    let err = TlsIdentity::load(&paths.master_cert, &paths.ca_cert, &paths.ca_cert).unwrap_err();
    assert!(
        matches!(
            err,
            TlsError::Pem {
                what: "private key",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("ca.pem"), "{err}");
}

#[test]
fn datagrams_round_trip_and_stale_or_duplicated_ones_are_dropped() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    run(Duration::from_secs(20), async {
        let (m, s) = pair(&master, &slave, &LinkConfig::default()).await;
        assert!(m.max_datagram_size().unwrap() >= 1000);
        for seq in 1..=10 {
            m.send_datagram(&command(seq)).unwrap();
            assert_eq!(s.recv_datagram().await.unwrap(), command(seq));
        }
        // A duplicate and an older one, then a new one: only the new one is delivered.
        m.send_datagram(&command(5)).unwrap();
        m.send_datagram(&command(3)).unwrap();
        m.send_datagram(&command(11)).unwrap();
        assert_eq!(s.recv_datagram().await.unwrap(), command(11));
        let stats = s.stats();
        assert_eq!(stats.datagrams_received, 11);
        assert_eq!(stats.datagrams_stale, 2);
        assert_eq!(stats.datagrams_invalid, 0);
        assert_eq!(m.stats().datagrams_sent, 13);
        assert!(m.stats().udp_tx_bytes > 13 * 70);
        assert!(m.stats().rtt > Duration::ZERO);

        // Upstream too, with its own sequence space.
        let mut seq = SeqCounter::default();
        let force = Message::ForceSample(ForceSample {
            force_n: 0.5,
            x_s_mm: 1.0,
            xdot_s_mm_s: 0.0,
        });
        let sent = seq.wrap(42, force);
        s.send_datagram(&sent).unwrap();
        assert_eq!(m.recv_datagram().await.unwrap(), sent);

        // The sender refuses what the receiver would drop.
        let mut nan = command(12);
        if let Message::PositionCommand(pc) = &mut nan.body {
            pc.x_mm[1] = f64::NAN;
        }
        assert!(matches!(
            m.send_datagram(&nan),
            Err(LinkError::InvalidOutgoing(_))
        ));
        assert!(matches!(
            m.send_datagram(&Envelope::new(13, 0, Message::Reset)),
            Err(LinkError::WrongChannel { kind: "Reset", .. })
        ));
        m.close();
        assert!(matches!(
            s.recv_datagram().await,
            Err(LinkError::ConnectionLost(_))
        ));
    });
}

#[test]
fn control_frames_round_trip_in_order() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    run(Duration::from_secs(20), async {
        let (m, s) = pair(&master, &slave, &LinkConfig::default()).await;
        let mut seq = SeqCounter::default();
        let hello = seq.wrap(
            0,
            Message::Hello(Hello {
                protocol_version: PROTOCOL_VERSION,
                session_id: SessionId(0xfeed),
                role: Role::Master,
            }),
        );
        let switch = seq.wrap(
            1,
            Message::ModeSwitch(ModeSwitch {
                mode: Mode::Wave,
                at_seq: 100,
            }),
        );
        let mut sent = vec![hello, switch];
        for i in 0..200u64 {
            sent.push(seq.wrap(
                10 + i,
                Message::Heartbeat(Heartbeat {
                    t_send_us: 10 + i,
                    echo: Some(HeartbeatEcho {
                        t_echo_us: i,
                        t_recv_us: 5 + i,
                    }),
                }),
            ));
        }
        let sender = {
            let m = m.clone();
            let sent = sent.clone();
            tokio::spawn(async move {
                for e in &sent {
                    m.send_control(e).await.unwrap();
                }
            })
        };
        for expected in &sent {
            assert_eq!(&s.recv_control().await.unwrap(), expected);
        }
        sender.await.unwrap();
        // And back.
        let estop = Envelope::new(
            0,
            7,
            Message::EStop(EStop {
                reason: EStopReason::Operator,
            }),
        );
        s.send_control(&estop).await.unwrap();
        assert_eq!(m.recv_control().await.unwrap(), estop);
        assert_eq!(s.stats().control_received, sent.len() as u64);
        assert_eq!(m.stats().control_sent, sent.len() as u64);
        // Real-time messages are refused on the stream.
        assert!(matches!(
            m.send_control(&command(1)).await,
            Err(LinkError::WrongChannel { .. })
        ));
        // An orderly shutdown delivers the last message before closing.
        let last = Envelope::new(
            999,
            9,
            Message::EStop(EStop {
                reason: EStopReason::Watchdog,
            }),
        );
        m.send_control(&last).await.unwrap();
        let (_, got) = tokio::join!(m.shutdown(Duration::from_secs(2)), s.recv_control());
        assert_eq!(got.unwrap(), last);
        assert!(s.recv_control().await.is_err());
        assert!(matches!(
            m.close_reason(),
            Some(quinn::ConnectionError::LocallyClosed)
        ));
    });
}

#[test]
fn bad_datagrams_are_dropped_and_garbage_on_the_control_stream_closes_the_connection() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    run(Duration::from_secs(20), async {
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        // A raw quinn client with the master's credentials, to write what `Link` never would.
        let tls =
            quinn::crypto::rustls::QuicClientConfig::try_from(master.client_config().unwrap())
                .unwrap();
        let mut endpoint = quinn::Endpoint::client(localhost()).unwrap();
        endpoint.set_default_client_config(quinn::ClientConfig::new(Arc::new(tls)));
        let raw = async {
            let conn = endpoint.connect(addr, "slave").unwrap().await.unwrap();
            let (mut send, mut recv) = conn.open_bi().await.unwrap();
            send.write_all(b"teleop/1").await.unwrap();
            let mut preface = [0u8; 8];
            recv.read_exact(&mut preface).await.unwrap();
            assert_eq!(&preface, b"teleop/1");
            // Bad datagrams are dropped and counted, and the connection stays up.
            let mut truncated = teleop_wire::PROTOCOL_VERSION.to_le_bytes().to_vec();
            truncated.push(9); // the version, then nothing
            conn.send_datagram(truncated.into()).unwrap();
            let reset = teleop_wire::encode(&Envelope::new(0, 0, Message::Reset));
            conn.send_datagram(reset.into()).unwrap();
            conn.send_datagram(teleop_wire::encode(&command(1)).into())
                .unwrap();
            // A frame announcing 65535 bytes: over the 1024-byte limit.
            send.write_all(&[0xff, 0xff, 1, 2, 3]).await.unwrap();
            conn.closed().await
        };
        let slave_side = async {
            let s = listener.accept().await.unwrap();
            assert_eq!(s.recv_datagram().await.unwrap(), command(1));
            assert_eq!(s.stats().datagrams_invalid, 2);
            let err = s.recv_control().await.unwrap_err();
            (s, err)
        };
        let (closed, (s, err)) = tokio::join!(raw, slave_side);
        assert!(
            matches!(
                err,
                LinkError::ControlProtocol(FrameError::Oversize { len: 65535, .. })
            ),
            "{err}"
        );
        assert_eq!(s.stats().control_invalid, 1);
        match closed {
            quinn::ConnectionError::ApplicationClosed(close) => {
                assert_eq!(
                    close.error_code,
                    quinn::VarInt::from_u32(CloseCode::ProtocolViolation.code())
                );
            }
            other => panic!("expected an application close, got {other}"),
        }
        let logs = logs();
        assert!(logs.contains("garbage on the control stream"));
        assert!(logs.contains("Reset arrived as a datagram"));
        assert!(
            logs.contains("dropped datagram: invalid datagram: message truncated"),
            "{logs}"
        );
    });
}

#[test]
fn a_master_from_another_ca_is_refused_by_the_slave() {
    let (ours, theirs) = (pki(), pki());
    // The intruder trusts our CA (so it would accept our slave), but its certificate is
    // signed by another CA.
    let intruder = TlsIdentity::from_pem(
        &theirs.master.cert_pem,
        &theirs.master.key_pem,
        &ours.ca_pem,
    )
    .unwrap();
    let slave = ours.identity(Role::Slave).unwrap();
    run(Duration::from_secs(20), async {
        let (m, s) = attempt(&intruder, &slave).await;
        let (m, s) = (m.unwrap_err(), s.unwrap_err());
        assert!(m.is_tls_refusal() && s.is_tls_refusal(), "{m} / {s}");
        // Retried all the same: the close that says so is not authenticated.
        assert!(m.is_transient() && !m.is_config_error());
        assert!(s.to_string().contains("UnknownIssuer"), "{s}");
        let logs = logs();
        assert!(
            logs.lines()
                .any(|l| l.contains("refused the master's TLS handshake")
                    && l.contains("UnknownIssuer")),
            "no refusal line in the log"
        );
        assert!(logs.contains("the slave refused our TLS handshake"));
    });
}

#[test]
fn a_slave_from_another_ca_is_refused_by_the_master() {
    let (ours, theirs) = (pki(), pki());
    let master = ours.identity(Role::Master).unwrap();
    let impostor =
        TlsIdentity::from_pem(&theirs.slave.cert_pem, &theirs.slave.key_pem, &ours.ca_pem).unwrap();
    run(Duration::from_secs(20), async {
        let (m, s) = attempt(&master, &impostor).await;
        let (m, s) = (m.unwrap_err(), s.unwrap_err());
        assert!(m.is_tls_refusal() && s.is_tls_refusal(), "{m} / {s}");
        assert!(m.to_string().contains("UnknownIssuer"), "{m}");
        assert!(logs().lines().any(
            |l| l.contains("refused the slave's TLS handshake") && l.contains("UnknownIssuer")
        ));
    });
}

#[test]
fn a_self_signed_master_certificate_is_refused() {
    let ours = pki();
    let key = rcgen::KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).unwrap();
    let mut params =
        rcgen::CertificateParams::new(vec!["master".to_owned(), "localhost".to_owned()]).unwrap();
    params.extended_key_usages = vec![rcgen::ExtendedKeyUsagePurpose::ClientAuth];
    let cert = params.self_signed(&key).unwrap();
    let self_signed = TlsIdentity::from_der(
        vec![cert.der().clone()],
        PrivateKeyDer::Pkcs8(key.serialize_der().into()),
        &certs(&ours.ca_pem),
    )
    .unwrap();
    let slave = ours.identity(Role::Slave).unwrap();
    run(Duration::from_secs(20), async {
        let (m, s) = attempt(&self_signed, &slave).await;
        let (m, s) = (m.unwrap_err(), s.unwrap_err());
        assert!(m.is_tls_refusal(), "{m}");
        assert!(s.is_tls_refusal(), "{s}");
        assert!(s.to_string().contains("UnknownIssuer"), "{s}");
    });
}

#[test]
fn expired_certificates_are_refused_both_ways() {
    let expired_master = Pki::generate(&KeygenOptions {
        master_validity: Validity::expired(),
        ..KeygenOptions::default()
    })
    .unwrap();
    let expired_slave = Pki::generate(&KeygenOptions {
        slave_validity: Validity::expired(),
        ..KeygenOptions::default()
    })
    .unwrap();
    run(Duration::from_secs(20), async {
        let (m, s) = attempt(
            &expired_master.identity(Role::Master).unwrap(),
            &expired_master.identity(Role::Slave).unwrap(),
        )
        .await;
        let (m, s) = (m.unwrap_err(), s.unwrap_err());
        assert!(m.is_tls_refusal(), "{m}");
        assert!(
            s.to_string().contains("certificate expired"),
            "slave's reason: {s}"
        );

        let (m, s) = attempt(
            &expired_slave.identity(Role::Master).unwrap(),
            &expired_slave.identity(Role::Slave).unwrap(),
        )
        .await;
        let (m, s) = (m.unwrap_err(), s.unwrap_err());
        assert!(s.is_tls_refusal(), "{s}");
        assert!(
            m.to_string().contains("certificate expired"),
            "master's reason: {m}"
        );
    });
}

#[test]
fn a_master_certificate_cannot_serve_as_the_slave() {
    // The master's leaf is for clientAuth only: a stolen master key cannot impersonate the
    // slave. Our own slave will not even start with it…
    let pki = pki();
    let master = pki.identity(Role::Master).unwrap();
    let err = Link::listen(localhost(), &master).unwrap_err();
    assert!(err.is_config_error(), "{err}");
    assert!(err.to_string().contains("is not for serverAuth"), "{err}");
    // …and a server of the thief's own making, presenting it, is refused by the master.
    run(Duration::from_secs(20), async {
        let leaf = &pki.master;
        let impostor = RawSlave::start(&leaf.cert_pem, &leaf.key_pem);
        let m = Link::connect(impostor.addr, &master, "slave")
            .await
            .unwrap_err();
        assert!(m.is_tls_refusal(), "{m}");
    });
}

#[test]
fn keep_alive_holds_an_idle_connection_open() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    // Shortened timers: idle timeout 1 s. With keep-alive every 250 ms the link survives
    // 2.5 s of application silence; with keep-alive slower than the idle timeout it dies.
    let kept = LinkConfig {
        keep_alive_interval: Duration::from_millis(250),
        idle_timeout: Duration::from_secs(1),
        ..LinkConfig::default()
    };
    let not_kept = LinkConfig {
        keep_alive_interval: Duration::from_secs(30),
        ..kept.clone()
    };
    run(Duration::from_secs(20), async {
        let ((m, s), (m2, s2)) = tokio::join!(
            pair(&master, &slave, &kept),
            pair(&master, &slave, &not_kept)
        );
        tokio::time::sleep(Duration::from_millis(2_500)).await;
        assert!(m.close_reason().is_none() && s.close_reason().is_none());
        m.send_datagram(&command(1)).unwrap();
        assert_eq!(s.recv_datagram().await.unwrap(), command(1));
        assert!(matches!(
            m2.close_reason(),
            Some(quinn::ConnectionError::TimedOut)
        ));
        assert!(s2.close_reason().is_some());
    });
}

#[test]
fn connect_with_retry_waits_for_a_late_slave_and_retries_a_refusal() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    let quick = LinkConfig {
        handshake_timeout: Duration::from_millis(300),
        ..LinkConfig::default()
    };
    run(Duration::from_secs(20), async {
        // Reserve a port, free it, and start the slave there only after a while.
        let addr = UdpSocket::bind(LOCALHOST).unwrap().local_addr().unwrap();
        let late_slave = {
            let slave = slave.clone();
            tokio::spawn(async move {
                tokio::time::sleep(Duration::from_millis(700)).await;
                let listener = Link::listen(addr, &slave).unwrap();
                let link = listener.accept().await.unwrap();
                (listener, link)
            })
        };
        let mut backoff = Backoff::new(BackoffConfig::default(), 1);
        let connector = Connector::new(addr, &master, "slave", &quick).unwrap();
        let link = connect_with_retry(
            &connector,
            quick.handshake_timeout,
            &mut backoff,
            RetryLimit::Within(Duration::from_secs(8)),
        )
        .await
        .unwrap();
        let stats = connector.stats();
        assert!(
            stats.attempts >= 2 && stats.failures == stats.attempts - 1,
            "{stats:?}"
        );
        assert_eq!(stats.established, 1);
        assert_eq!(backoff.failures(), 0, "reset on success");
        let (_listener, s) = late_slave.await.unwrap();
        link.send_datagram(&command(1)).unwrap();
        assert_eq!(s.recv_datagram().await.unwrap(), command(1));

        // Nobody there: gives up after the given number of attempts.
        let nobody = UdpSocket::bind(LOCALHOST).unwrap().local_addr().unwrap();
        let err = connect_with_retry(
            &Connector::new(nobody, &master, "slave", &quick).unwrap(),
            quick.handshake_timeout,
            &mut backoff,
            RetryLimit::Attempts(2),
        )
        .await
        .unwrap_err();
        assert_eq!(err.attempts, 2);
        assert!(err.last.is_transient(), "{}", err.last);

        // A refused certificate is retried like any failure of an attempt (its close is not
        // authenticated), and counted as a refusal each time.
        // (Default timeouts here, so that a slow machine cannot turn it into a timeout.)
        let stranger = pki_stranger_master(&pki);
        let patient = LinkConfig::default();
        let listener = Link::listen(localhost(), &slave).unwrap();
        let connector =
            Connector::new(listener.local_addr().unwrap(), &stranger, "slave", &patient).unwrap();
        let err = connect_with_retry(
            &connector,
            patient.handshake_timeout,
            &mut backoff,
            RetryLimit::Attempts(3),
        )
        .await
        .unwrap_err();
        assert_eq!(err.attempts, 3);
        assert!(err.last.is_tls_refusal(), "{}", err.last);
        assert_eq!(connector.stats().tls_refusals, 3);
        eventually(|| listener.stats().failed == 3).await;

        // A configuration error is found before connecting, and not retried.
        let bad = Connector::new(addr, &master, "not a name!", &quick).unwrap_err();
        assert!(bad.is_config_error(), "{bad}");
        assert!(bad.to_string().contains("expected a DNS name"), "{bad}");
    });
}

fn pki_stranger_master(ours: &Pki) -> TlsIdentity {
    let theirs = pki();
    TlsIdentity::from_pem(
        &theirs.master.cert_pem,
        &theirs.master.key_pem,
        &ours.ca_pem,
    )
    .unwrap()
}

/// Packets in flight in the proxy, earliest first: (due, arrival number, to_server, bytes).
type DelayQueue = BinaryHeap<Reverse<(Instant, u64, bool, Vec<u8>)>>;

/// A UDP relay between one client and one server that, once `impair` is set, drops each
/// packet with probability `loss` (each direction independently) and delays every packet by
/// `delay` throughout. Runs until stopped, or for `max_run` at most.
struct LossyProxy {
    addr: SocketAddr,
    impair: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl LossyProxy {
    fn start(server: SocketAddr, loss: f64, delay: Duration, seed: u64) -> LossyProxy {
        let max_run = Duration::from_secs(30);
        let front = UdpSocket::bind(LOCALHOST).unwrap();
        let back = UdpSocket::bind(LOCALHOST).unwrap();
        front.set_nonblocking(true).unwrap();
        back.set_nonblocking(true).unwrap();
        let addr = front.local_addr().unwrap();
        let impair = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let (impair2, stop2) = (Arc::clone(&impair), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            let started = Instant::now();
            let mut rng = seed;
            let mut client: Option<SocketAddr> = None;
            let mut queue = DelayQueue::new();
            let mut n = 0u64;
            let mut buf = [0u8; 2048];
            while !stop2.load(Ordering::Relaxed) && started.elapsed() < max_run {
                let now = Instant::now();
                let keep = |rng: &mut u64| {
                    !impair2.load(Ordering::Relaxed)
                        || (splitmix(rng) as f64 / u64::MAX as f64) >= loss
                };
                while let Ok((len, from)) = front.recv_from(&mut buf) {
                    client = Some(from);
                    if keep(&mut rng) {
                        n += 1;
                        queue.push(Reverse((now + delay, n, true, buf[..len].to_vec())));
                    }
                }
                while let Ok((len, _)) = back.recv_from(&mut buf) {
                    if keep(&mut rng) {
                        n += 1;
                        queue.push(Reverse((now + delay, n, false, buf[..len].to_vec())));
                    }
                }
                while queue.peek().is_some_and(|Reverse((due, ..))| *due <= now) {
                    let Reverse((_, _, to_server, bytes)) = queue.pop().unwrap();
                    if to_server {
                        let _ = back.send_to(&bytes, server);
                    } else if let Some(client) = client {
                        let _ = front.send_to(&bytes, client);
                    }
                }
                std::thread::sleep(Duration::from_micros(200));
            }
        });
        LossyProxy {
            addr,
            impair,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for LossyProxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[derive(Debug)]
#[allow(dead_code)] // printed, not all asserted on
struct Throughput {
    offered: u64,
    on_wire: u64,
    displaced: u64,
    delivered: u64,
    cwnd_bytes: u64,
    congestion_events: u64,
    lost_packets: u64,
}

/// Offers 2000 position commands at 1 kHz through a 10 %-loss, 100 ms-each-way proxy.
async fn offer_through_lossy_path(congestion: CongestionControl, seed: u64) -> Throughput {
    const OFFERED: u64 = 2_000;
    let pki = pki();
    let config = LinkConfig {
        congestion,
        ..LinkConfig::default()
    };
    let listener =
        Link::listen_with(localhost(), &pki.identity(Role::Slave).unwrap(), &config).unwrap();
    let proxy = LossyProxy::start(
        listener.local_addr().unwrap(),
        0.10,
        Duration::from_millis(100),
        seed,
    );
    let master_id = pki.identity(Role::Master).unwrap();
    let (m, s) = tokio::join!(
        Link::connect_with(proxy.addr, &master_id, "slave", &config),
        listener.accept()
    );
    let (m, s) = (m.unwrap(), s.unwrap());
    proxy.impair.store(true, Ordering::Relaxed);
    let receiver = tokio::spawn(async move {
        while s.recv_datagram().await.is_ok() {}
        s.stats().datagrams_received
    });
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    for seq in 0..OFFERED {
        tick.tick().await;
        m.send_datagram(&command(seq)).unwrap();
    }
    // Let the last ones arrive (one-way 100 ms), then close.
    tokio::time::sleep(Duration::from_millis(400)).await;
    let stats = m.stats();
    m.close();
    let delivered = receiver.await.unwrap();
    drop(proxy);
    Throughput {
        offered: OFFERED,
        on_wire: stats.datagram_frames_tx,
        displaced: stats.datagrams_displaced,
        delivered,
        cwnd_bytes: stats.cwnd_bytes,
        congestion_events: stats.congestion_events,
        lost_packets: stats.lost_packets,
    }
}

/// The measurement behind `CongestionControl::Fixed` being the default: quinn's CUBIC
/// against the fixed window, side by side, on the same impaired path. Prints both
/// (`cargo test -p teleop-link --test link congestion -- --nocapture`).
#[test]
fn congestion_window_does_not_throttle_1khz_datagrams_under_loss() {
    run(Duration::from_secs(40), async {
        let (fixed, cubic) = tokio::join!(
            offer_through_lossy_path(CongestionControl::Fixed, 11),
            offer_through_lossy_path(CongestionControl::Cubic, 11)
        );
        println!("fixed window: {fixed:?}");
        println!("cubic:        {cubic:?}");
        // Not throttled: (nearly) everything offered went on the wire, and ≈ 90 % arrived.
        assert!(fixed.on_wire * 100 >= fixed.offered * 95, "{fixed:?}");
        assert!(fixed.displaced * 100 <= fixed.offered * 5, "{fixed:?}");
        assert!(fixed.delivered * 100 >= fixed.offered * 80, "{fixed:?}");
        // Why the fixed window is the default: CUBIC throttles this traffic (≈ 1/3 on the wire
        // when measured). Should this fail, quinn's default no longer throttles: revisit.
        assert!(cubic.on_wire * 100 < cubic.offered * 90, "{cubic:?}");
    });
}

#[test]
fn a_peer_without_alpn_teleop_1_is_refused() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    run(Duration::from_secs(20), async {
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        // The master's credentials, but another application protocol.
        let mut tls = master.client_config().unwrap();
        tls.alpn_protocols = vec![b"teleop/0".to_vec()];
        let tls = quinn::crypto::rustls::QuicClientConfig::try_from(tls).unwrap();
        let endpoint = quinn::Endpoint::client(localhost()).unwrap();
        let config = quinn::ClientConfig::new(Arc::new(tls));
        let (client, accepted) = tokio::join!(
            async { endpoint.connect_with(config, addr, "slave").unwrap().await },
            listener.accept()
        );
        assert!(client.is_err());
        let err = accepted.unwrap_err();
        assert!(err.is_tls_refusal(), "{err}");
        assert!(err.to_string().contains("any known protocol"), "{err}");
    });
}

/// Waits up to 5 s for `cond` (another task's counter catching up).
async fn eventually(cond: impl Fn() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(5);
    while !cond() {
        assert!(Instant::now() < deadline, "condition not met within 5 s");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// ring, TLS 1.3: the protocol the link speaks, for the raw peers below (ring is deprecated
/// for want of post-quantum key exchange; the link chooses it: link/src/tls.rs `provider`).
#[allow(deprecated)]
fn ring() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

fn roots_of(ca_pem: &str) -> Arc<rustls::RootCertStore> {
    let mut roots = rustls::RootCertStore::empty();
    for ca in certs(ca_pem) {
        roots.add(ca).unwrap();
    }
    Arc::new(roots)
}

/// A slave of someone else's making on loopback: rustls and quinn directly, presenting
/// `cert_pem`, asking no client certificate, and answering the control-stream preface — so
/// that only the master's check of the certificate can stop a link.
struct RawSlave {
    addr: SocketAddr,
    _endpoint: quinn::Endpoint,
}

impl RawSlave {
    fn start(cert_pem: &str, key_pem: &str) -> RawSlave {
        let mut tls = rustls::ServerConfig::builder_with_provider(ring())
            .with_protocol_versions(&[&rustls::version::TLS13])
            .unwrap()
            .with_no_client_auth()
            .with_single_cert(
                certs(cert_pem),
                PrivateKeyDer::from_pem_slice(key_pem.as_bytes()).unwrap(),
            )
            .unwrap();
        tls.alpn_protocols = vec![ALPN.to_vec()];
        let tls = quinn::crypto::rustls::QuicServerConfig::try_from(tls).unwrap();
        let config = quinn::ServerConfig::with_crypto(Arc::new(tls));
        let endpoint = quinn::Endpoint::server(config, localhost()).unwrap();
        let accepting = endpoint.clone();
        tokio::spawn(async move {
            while let Some(incoming) = accepting.accept().await {
                tokio::spawn(async move {
                    let conn = incoming.await?;
                    let (mut send, mut recv) = conn.accept_bi().await?;
                    let mut preface = [0u8; PREFACE.len()];
                    recv.read_exact(&mut preface).await?;
                    send.write_all(PREFACE).await?;
                    conn.closed().await;
                    Ok::<_, Box<dyn std::error::Error + Send + Sync>>(())
                });
            }
        });
        RawSlave {
            addr: endpoint.local_addr().unwrap(),
            _endpoint: endpoint,
        }
    }
}

/// A master of someone else's making: rustls and quinn directly, presenting `cert_pem`,
/// trusting `ca_pem`; it completes the handshake and sends the control-stream preface, so
/// that only the slave's check of the certificate can stop a link. Returns the slave's
/// preface (or the error that prevented it).
async fn raw_master(
    addr: SocketAddr,
    cert_pem: &str,
    key_pem: &str,
    ca_pem: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut tls = rustls::ClientConfig::builder_with_provider(ring())
        .with_protocol_versions(&[&rustls::version::TLS13])?
        .with_root_certificates(roots_of(ca_pem))
        .with_client_auth_cert(
            certs(cert_pem),
            PrivateKeyDer::from_pem_slice(key_pem.as_bytes())?,
        )?;
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let tls = quinn::crypto::rustls::QuicClientConfig::try_from(tls)?;
    let endpoint = quinn::Endpoint::client(localhost())?;
    let conn = endpoint
        .connect_with(quinn::ClientConfig::new(Arc::new(tls)), addr, "slave")?
        .await?;
    let (mut send, mut recv) = conn.open_bi().await?;
    send.write_all(PREFACE).await?;
    let mut preface = [0u8; PREFACE.len()];
    recv.read_exact(&mut preface).await?;
    Ok(())
}

/// A CA of the test's own (its key kept, unlike keygen's) and leaves it signs with exactly
/// the given extended key usages.
struct TestCa {
    ca_pem: String,
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
}

impl TestCa {
    fn new() -> TestCa {
        let key = rcgen::KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).unwrap();
        let mut params = rcgen::CertificateParams::default();
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Constrained(0));
        params.key_usages = vec![
            rcgen::KeyUsagePurpose::KeyCertSign,
            rcgen::KeyUsagePurpose::DigitalSignature,
        ];
        let cert = params.self_signed(&key).unwrap();
        TestCa {
            ca_pem: pem_encode("CERTIFICATE", cert.der()),
            issuer: rcgen::Issuer::new(params, key),
        }
    }

    /// A leaf for `name` (and localhost) with `ekus`: (certificate PEM, key PEM).
    fn leaf(&self, name: &str, ekus: Vec<rcgen::ExtendedKeyUsagePurpose>) -> (String, String) {
        let key = rcgen::KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).unwrap();
        let mut params =
            rcgen::CertificateParams::new(vec![name.to_owned(), "localhost".to_owned()]).unwrap();
        params.extended_key_usages = ekus;
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        (
            pem_encode("CERTIFICATE", cert.der()),
            pem_encode("PRIVATE KEY", &key.serialize_der()),
        )
    }
}

#[test]
fn a_leaf_without_the_roles_extended_key_usage_is_refused_for_that_role() {
    use rcgen::ExtendedKeyUsagePurpose::{ClientAuth, ServerAuth};
    let ca = TestCa::new();
    let (master_pem, master_key) = ca.leaf("master", vec![ClientAuth]);
    let (slave_pem, slave_key) = ca.leaf("slave", vec![ServerAuth]);
    let master = TlsIdentity::from_pem(&master_pem, &master_key, &ca.ca_pem).unwrap();
    let slave = TlsIdentity::from_pem(&slave_pem, &slave_key, &ca.ca_pem).unwrap();
    let (bare_master_pem, bare_master_key) = ca.leaf("master", vec![]);
    let (bare_slave_pem, bare_slave_key) = ca.leaf("slave", vec![]);

    // A station whose own leaf has no EKU does not start, and says what is missing.
    let bare = TlsIdentity::from_pem(&bare_master_pem, &bare_master_key, &ca.ca_pem).unwrap();
    let err = Connector::new(
        "127.0.0.1:4433".parse().unwrap(),
        &bare,
        "slave",
        &LinkConfig::default(),
    )
    .unwrap_err();
    assert!(err.is_config_error(), "{err}");
    assert_eq!(
        err.to_string(),
        "<memory>: the master's certificate carries no extended key usage; a master \
         certificate must carry clientAuth (1.3.6.1.5.5.7.3.2)"
    );
    let bare = TlsIdentity::from_pem(&bare_slave_pem, &bare_slave_key, &ca.ca_pem).unwrap();
    let err = Link::listen(localhost(), &bare).unwrap_err();
    assert!(err.to_string().contains("must carry serverAuth"), "{err}");

    run(Duration::from_secs(20), async {
        // The CA's control: the proper leaves make a link.
        let (m, s) = attempt(&master, &slave).await;
        m.unwrap();
        s.unwrap();

        // The slave refuses a master whose leaf has no EKU (webpki alone lets it pass).
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        let (client, accepted) = tokio::join!(
            raw_master(addr, &bare_master_pem, &bare_master_key, &ca.ca_pem),
            listener.accept()
        );
        let err = accepted.unwrap_err();
        assert!(err.is_tls_refusal(), "{err}");
        assert!(
            err.to_string().contains(
                "the master's certificate carries no extended key usage; a master certificate \
                 must carry clientAuth"
            ),
            "{err}"
        );
        assert!(client.is_err(), "the bare master got a link");
        // A server-only leaf cannot be a master either (webpki's own check, kept).
        let (client, accepted) = tokio::join!(
            raw_master(addr, &slave_pem, &slave_key, &ca.ca_pem),
            listener.accept()
        );
        assert!(accepted.unwrap_err().is_tls_refusal());
        assert!(client.is_err());

        // The master refuses a slave whose leaf has no EKU.
        let impostor = RawSlave::start(&bare_slave_pem, &bare_slave_key);
        let err = Link::connect(impostor.addr, &master, "slave")
            .await
            .unwrap_err();
        assert!(err.is_tls_refusal(), "{err}");
        assert!(
            err.to_string()
                .contains("the slave's certificate carries no extended key usage"),
            "{err}"
        );
    });
}

/// A relay that carries packets from clients to `server` and nothing back: every client
/// behind it sends its ClientHello and then falls silent, as a stalled (or address-spoofing)
/// client does. Runs until dropped.
struct OneWayRelay {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl OneWayRelay {
    fn start(server: SocketAddr) -> OneWayRelay {
        let front = UdpSocket::bind(LOCALHOST).unwrap();
        front
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        let back = UdpSocket::bind(LOCALHOST).unwrap();
        let addr = front.local_addr().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            let end = Instant::now() + Duration::from_secs(60);
            while !stopped.load(Ordering::Relaxed) && Instant::now() < end {
                if let Ok((n, _)) = front.recv_from(&mut buf) {
                    let _ = back.send_to(&buf[..n], server);
                }
            }
        });
        OneWayRelay {
            addr,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for OneWayRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `n` clients that each send a ClientHello to `server` through a [`OneWayRelay`] and never
/// answer; kept alive (a dropped quinn connection would send a close) until the endpoint is
/// dropped.
fn stalled_clients(
    server: SocketAddr,
    n: usize,
    ca_pem: &str,
) -> (OneWayRelay, quinn::Endpoint, Vec<quinn::Connecting>) {
    let relay = OneWayRelay::start(server);
    let mut tls = rustls::ClientConfig::builder_with_provider(ring())
        .with_protocol_versions(&[&rustls::version::TLS13])
        .unwrap()
        .with_root_certificates(roots_of(ca_pem))
        .with_no_client_auth();
    tls.alpn_protocols = vec![ALPN.to_vec()];
    let tls = quinn::crypto::rustls::QuicClientConfig::try_from(tls).unwrap();
    let config = quinn::ClientConfig::new(Arc::new(tls));
    let endpoint = quinn::Endpoint::client(localhost()).unwrap();
    let stalled = (0..n)
        .map(|_| {
            endpoint
                .connect_with(config.clone(), relay.addr, "slave")
                .unwrap()
        })
        .collect();
    (relay, endpoint, stalled)
}

#[test]
fn silent_clients_hold_up_no_master() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    run(Duration::from_secs(30), async {
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        // 20 ClientHellos that will never be answered, then a master. (One handshake at a
        // time, each allowed 5 s, kept this master out for 100 s.)
        let (_relay, _endpoint, _stalled) = stalled_clients(addr, 20, &pki.ca_pem);
        eventually(|| listener.stats().admitted + listener.stats().retried >= 20).await;
        let started = Instant::now();
        let (m, s) = tokio::join!(Link::connect(addr, &master, "slave"), listener.accept());
        let took = started.elapsed();
        m.unwrap();
        s.unwrap();
        let stats = listener.stats();
        eprintln!("master connected {took:?} after 20 stalled ClientHellos: {stats:?}");
        assert!(took < Duration::from_secs(1), "took {took:?}");
        // The first silent client was admitted; under that load, every later one (and the
        // master) was asked for a Retry, which only the master answered.
        assert!(stats.retried >= 20, "{stats:?}");
        assert_eq!(stats.established, 1);
        assert!(stats.in_flight <= 1, "{stats:?}");
    });
}

#[test]
fn handshakes_in_flight_are_bounded_and_a_silent_one_frees_its_slot() {
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    // No Retry (an attacker that answers it from its own address): the bound alone.
    let config = LinkConfig {
        max_handshakes_in_flight: 3,
        validate_address_from: usize::MAX,
        accept_timeout: Duration::from_millis(1500),
        ..LinkConfig::default()
    };
    run(Duration::from_secs(30), async {
        let listener = Link::listen_with(localhost(), &slave, &config).unwrap();
        let addr = listener.local_addr().unwrap();
        let (_relay, _endpoint, _stalled) = stalled_clients(addr, 3, &pki.ca_pem);
        eventually(|| listener.stats().in_flight == 3).await;
        // Full: the master is refused at once (a QUIC CONNECTION_REFUSED, transient).
        let quick = LinkConfig {
            handshake_timeout: Duration::from_millis(500),
            ..LinkConfig::default()
        };
        let err = Link::connect_with(addr, &master, "slave", &quick)
            .await
            .unwrap_err();
        assert!(err.is_transient(), "{err}");
        assert!(
            err.to_string().contains("refused"),
            "{err}: {:?}",
            listener.stats()
        );
        eventually(|| listener.stats().refused_full >= 1).await;
        // The silent ones time out, and the master gets in.
        let connector = Connector::new(addr, &master, "slave", &quick).unwrap();
        let mut backoff = Backoff::new(BackoffConfig::default(), 3);
        let within = RetryLimit::Within(Duration::from_secs(10));
        let (m, s) = tokio::join!(
            connect_with_retry(&connector, quick.handshake_timeout, &mut backoff, within),
            listener.accept()
        );
        // The first attempt to finish may be a silent one's timeout.
        let s = match s {
            Ok(link) => link,
            Err(e) => {
                assert!(matches!(e, LinkError::HandshakeTimeout { .. }), "{e}");
                loop {
                    match listener.accept().await {
                        Ok(link) => break link,
                        Err(e) => assert!(matches!(e, LinkError::HandshakeTimeout { .. }), "{e}"),
                    }
                }
            }
        };
        let m = m.unwrap();
        assert!(m.same_peer(&m) && s.peer_certificate().is_some());
        let stats = listener.stats();
        // The master got in once a slot was free: at least one silent handshake had timed
        // out by then (the others may still be running on a loaded machine).
        assert!((1..=3).contains(&stats.timed_out), "{stats:?}");
        assert_eq!(stats.retried, 0, "{stats:?}");
    });
}

/// Set in the child process that [`out_of_file_descriptors_…`] runs itself in.
const CHILD_ENV: &str = "TELEOP_LINK_TEST_CHILD";

/// This process's open-file limit lowered so that no new descriptor can be opened (the
/// soft limit at the lowest free descriptor number), and put back.
struct NoDescriptorsLeft {
    before: libc::rlimit,
}

impl NoDescriptorsLeft {
    fn now() -> NoDescriptorsLeft {
        let mut before = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: plain syscalls on this process with valid pointers.
        unsafe {
            assert_eq!(libc::getrlimit(libc::RLIMIT_NOFILE, &mut before), 0);
            let lowest_free = libc::dup(0);
            assert!(lowest_free >= 0);
            libc::close(lowest_free);
            let low = libc::rlimit {
                rlim_cur: lowest_free as libc::rlim_t,
                rlim_max: before.rlim_max,
            };
            assert_eq!(libc::setrlimit(libc::RLIMIT_NOFILE, &low), 0);
        }
        let e = UdpSocket::bind(LOCALHOST).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::EMFILE), "{e}");
        NoDescriptorsLeft { before }
    }

    fn restore(&self) {
        // SAFETY: as above.
        unsafe {
            assert_eq!(libc::setrlimit(libc::RLIMIT_NOFILE, &self.before), 0);
        }
    }
}

#[test]
fn out_of_file_descriptors_a_master_reconnects_and_a_bind_is_retried_and_counted() {
    const NAME: &str =
        "out_of_file_descriptors_a_master_reconnects_and_a_bind_is_retried_and_counted";
    if std::env::var_os(CHILD_ENV).is_none() {
        // RLIMIT_NOFILE is per process: the test runs in a child of its own.
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", NAME, "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, "1")
            .output()
            .unwrap();
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert!(
            out.status.success(),
            "the child failed:\n{stdout}\n{stderr}"
        );
        assert!(stderr.contains("child: done"), "{stdout}\n{stderr}");
        eprintln!("{}", stderr.lines().find(|l| l.contains("child:")).unwrap());
        return;
    }
    let pki = pki();
    let (master, slave) = (
        pki.identity(Role::Master).unwrap(),
        pki.identity(Role::Slave).unwrap(),
    );
    let quick = LinkConfig {
        handshake_timeout: Duration::from_secs(2),
        ..LinkConfig::default()
    };
    run(Duration::from_secs(30), async {
        let listener = Link::listen(localhost(), &slave).unwrap();
        let addr = listener.local_addr().unwrap();
        let connector = Connector::new(addr, &master, "slave", &quick).unwrap();
        let (m, s) = tokio::join!(
            connector.connect(quick.handshake_timeout),
            listener.accept()
        );
        let (m, s) = (m.unwrap(), s.unwrap());
        m.close();
        s.closed().await;

        // No descriptor left: the reconnect needs none (the connector keeps its endpoint).
        let exhausted = NoDescriptorsLeft::now();
        let (m, s) = tokio::join!(
            connector.connect(quick.handshake_timeout),
            listener.accept()
        );
        m.unwrap();
        s.unwrap();
        assert_eq!(connector.stats().resource_errors, 0);

        // A connector that has no endpoint yet cannot bind one: EMFILE, a transient error,
        // retried with backoff, logged and counted, until descriptors are back.
        let fresh = Connector::new(addr, &master, "slave", &quick).unwrap();
        let err = fresh.connect(quick.handshake_timeout).await.unwrap_err();
        assert!(err.is_resource_exhaustion() && err.is_transient(), "{err}");
        let restore = async {
            tokio::time::sleep(Duration::from_millis(300)).await;
            exhausted.restore();
        };
        let mut backoff = Backoff::new(BackoffConfig::default(), 5);
        let within = RetryLimit::Within(Duration::from_secs(10));
        let (m, (), s) = tokio::join!(
            connect_with_retry(&fresh, quick.handshake_timeout, &mut backoff, within),
            restore,
            listener.accept()
        );
        m.unwrap();
        s.unwrap();
        let stats = fresh.stats();
        assert!(stats.resource_errors >= 2, "{stats:?}");
        assert_eq!(stats.failures, stats.resource_errors, "{stats:?}");
        assert_eq!(stats.established, 1, "{stats:?}");
        assert!(
            logs().contains("the OS is out of a resource, retrying"),
            "{}",
            logs()
        );
        eprintln!("child: done: {stats:?}");
    });
}
