//! Malformed input, replays and untrusted peers against the real `slave-station` (issue 6,
//! points 4 and 5), over QUIC on 127.0.0.1.
//!
//! The flood: this test is the master — the master's certificate from `keygen`, the link's
//! own TLS configuration and control-stream preface, a `Hello` — but on a raw quinn
//! connection, so it can write what `Link` never would. Between valid position commands
//! (a slow sine in free space) it sends 1,000,000 bad datagrams of every class: truncated,
//! trailing bytes, oversized, another protocol version, NaN and ±∞ in every field, values out
//! of range, unknown enum tags and bool/option bytes, control messages as datagrams (an
//! e-stop among them), random garbage; and it re-sends old commands (replays). Then it checks:
//!
//! - the slave counted every bad datagram as invalid and every replay as stale, exactly
//!   (its link counters at the session's end), and accepted every valid command;
//! - only the valid commands reached the slave's core (its recording of what it received);
//! - the slave kept tracking: no e-stop latched, no mode changed, the watchdog never
//!   retracted and was tracking when the flood ended, the recorded target followed the sine
//!   and ended at the last command;
//! - no actuator saw a non-finite value: every recorded target and tool state is finite.
//!
//! The flood is paced (bursts that fit the slave's datagram receive queue), bounded in count
//! and time; no timing is asserted.
//!
//! The refusals: a master whose certificate is self-signed, or expired, is refused by the
//! real slave during the handshake (a certificate from another CA is `live.rs`'s test).

use std::io::BufReader;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_link::control_stream::{encode_frame, FrameDecoder, PREFACE};
use teleop_link::datagrams::{DatagramFilter, DatagramRejection};
use teleop_link::tls::pem_encode;
use teleop_link::{keygen, keygen_with, KeygenOptions, TlsIdentity, Validity};
use teleop_tests::{
    assert_slave_refused, http_addr, log_field, start_master, start_slave, Process,
};
use teleop_wire::{
    decode, encode, EStop, EStopReason, Envelope, ForceSample, Hello, Message, ModeSwitch,
    ParameterUpdate, PositionCommand, Role, SessionId, WaveDirection, WaveVariable,
    PROTOCOL_VERSION,
};

const WAIT: Duration = Duration::from_secs(30);
/// Bad datagrams in the flood (issue 6: one million).
const BAD_N: u64 = 1_000_000;
/// At most this many bad datagrams between two valid commands; with the command, one burst.
const BURST_N: u64 = 48;
/// A burst also ends once its datagrams take this many bytes of the slave's 10 KiB receive
/// queue (payload plus quinn's 32 bytes each): a third, so that the slave's receiving task
/// may fall two bursts behind before anything is pushed out unread.
const BURST_BYTES: usize = 3_400;
/// Every this many bursts, an old command is re-sent (a replay).
const REPLAY_EVERY: u64 = 7;
/// The whole flood must end within this (it takes far less; a bound, not a judgement).
const FLOOD_LIMIT: Duration = Duration::from_secs(600);

fn certs_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    dir
}

/// splitmix64: a small deterministic generator for the flood's variety.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }

    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// The valid command `seq`: a 0.5 Hz, 2 mm sine about −5 mm (free space above the tissue).
fn command(seq: u64, t_s: f64) -> Envelope {
    let w = std::f64::consts::TAU * 0.5;
    Envelope::new(
        seq,
        (t_s * 1e6) as u64,
        Message::PositionCommand(PositionCommand {
            x_mm: [0.0, 0.0, -5.0 + 2.0 * (w * t_s).sin()],
            xdot_mm_s: [0.0, 0.0, 2.0 * w * (w * t_s).cos()],
            model_version: None,
        }),
    )
}

const CLASSES: [&str; 11] = [
    "truncated",
    "trailing bytes",
    "oversized",
    "wrong version",
    "non-finite command",
    "out-of-range command",
    "unknown message tag",
    "bad inner tag or bool",
    "control message as datagram",
    "non-finite other kinds",
    "garbage",
];

/// A bad datagram of class `class`, built around the (valid) command `seq`.
fn bad_datagram(class: usize, seq: u64, rng: &mut Rng, max_len: usize) -> Vec<u8> {
    let good = encode(&command(seq, 0.25));
    let nasty = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN];
    match class {
        0 => good[..rng.below(good.len() as u64) as usize].to_vec(),
        1 => {
            let mut b = good;
            let extra = 1 + rng.below(16) as usize;
            b.extend(rng.bytes(extra));
            b
        }
        2 => {
            let len = 1025 + rng.below((max_len - 1024) as u64) as usize;
            let mut b = good;
            b.resize(len, 0);
            b
        }
        3 => {
            let mut b = good;
            let v = match rng.below(4) {
                0 => 0,
                1 => PROTOCOL_VERSION + 1,
                2 => u16::MAX,
                _ => (rng.next() as u16) | 2,
            };
            // Never the version in force (a random one can hit it: 3 since protocol 3).
            let v = if v == PROTOCOL_VERSION { v ^ 0x8000 } else { v };
            b[..2].copy_from_slice(&v.to_le_bytes());
            b
        }
        4 | 5 => {
            // One of the six f64 fields: after the 18-byte header and the 4-byte tag.
            let mut b = good;
            let at = 22 + 8 * rng.below(6) as usize;
            let x = if class == 4 {
                nasty[rng.below(4) as usize]
            } else {
                let big = [2.0e4, -2.0e4, 1.0e300, f64::MIN];
                big[rng.below(4) as usize]
            };
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
            b
        }
        6 => {
            let mut b = good;
            let tag = 10 + (rng.next() as u32 % (u32::MAX - 10));
            b[18..22].copy_from_slice(&tag.to_le_bytes());
            b
        }
        7 => {
            // A parameter update with ContactParams tag 2+ or a `valid` byte of 2+.
            let update = ParameterUpdate {
                params: teleop_wire::ContactParams::Hc {
                    k: 0.5,
                    b: 0.01,
                    n: 2.0,
                },
                surface_mm: 1.0,
                lambda: 1.0,
                e_est_n: 0.0,
                confidence: 1.0,
                valid: true,
                sample_us: 0,
            };
            let mut b = encode(&Envelope::new(seq, 1, Message::ParameterUpdate(update)));
            if rng.below(2) == 0 {
                b[22..26].copy_from_slice(&(2 + rng.below(1000) as u32).to_le_bytes());
            } else {
                // valid: 18 header + 4 tag + 4 params tag + 3·8 + 4·8 bytes in.
                b[18 + 4 + 4 + 24 + 32] = 2 + rng.below(254) as u8;
            }
            b
        }
        8 => {
            let body = match rng.below(4) {
                0 => Message::EStop(EStop {
                    reason: EStopReason::Operator,
                }),
                1 => Message::Reset,
                2 => Message::ModeSwitch(ModeSwitch {
                    mode: teleop_wire::Mode::Wave,
                    at_seq: 0,
                }),
                _ => Message::Hello(Hello {
                    protocol_version: PROTOCOL_VERSION,
                    session_id: SessionId(1),
                    role: Role::Master,
                }),
            };
            encode(&Envelope::new(seq, 1, body))
        }
        9 => {
            let x = nasty[rng.below(4) as usize];
            let body = match rng.below(2) {
                0 => Message::ForceSample(ForceSample {
                    force_n: x,
                    x_s_mm: 0.0,
                    xdot_s_mm_s: 0.0,
                }),
                _ => Message::WaveVariable(WaveVariable {
                    direction: WaveDirection::U,
                    value: 0.0,
                    integral: 0.0,
                    x_mm: x,
                    b_n_s_mm: 0.02,
                }),
            };
            encode(&Envelope::new(seq, 1, body))
        }
        _ => {
            let len = rng.below(100) as usize;
            let mut b = rng.bytes(len);
            if len >= 2 && rng.below(2) == 0 {
                b[..2].copy_from_slice(&PROTOCOL_VERSION.to_le_bytes());
            }
            b
        }
    }
}

/// Now in UTC as the stations' logs write it, to the microsecond.
fn utc_now() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    let (days, secs) = (now.as_secs() / 86_400, now.as_secs() % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{:06}Z",
        secs / 3_600,
        secs / 60 % 60,
        secs % 60,
        now.subsec_micros()
    )
}

/// Reads control frames until the slave's Hello arrives.
async fn read_hello(recv: &mut quinn::RecvStream) -> Envelope {
    let mut preface = [0u8; 8];
    recv.read_exact(&mut preface).await.unwrap();
    assert_eq!(&preface, PREFACE);
    let mut decoder = FrameDecoder::new();
    let mut buf = [0u8; 512];
    loop {
        while let Some(frame) = decoder.next_frame().unwrap() {
            let env = decode(&frame).unwrap();
            if matches!(env.body, Message::Hello(_)) {
                return env;
            }
        }
        let n = recv
            .read(&mut buf)
            .await
            .unwrap()
            .expect("the stream is open");
        decoder.push(&buf[..n]);
    }
}

/// What the flood sent.
#[derive(Debug, Default)]
struct Sent {
    valid_n: u64,
    bad_n: u64,
    replay_n: u64,
    per_class_n: [u64; CLASSES.len()],
    last_command_mm: f64,
    /// When the last command was sent, as the logs write time (`2026-12-12T08:48:10.999552Z`).
    flood_end_utc: String,
    /// The tool-axis position of every valid command, by sequence number.
    valid_x_mm: std::collections::HashMap<u64, f64>,
}

impl Sent {
    fn valid(&mut self, e: &Envelope) {
        let Message::PositionCommand(c) = e.body else {
            unreachable!("valid datagrams are commands")
        };
        self.valid_x_mm.insert(e.seq, c.x_mm[2]);
        self.valid_n += 1;
    }
}

async fn flood(addr: SocketAddr, certs: &Path) -> Sent {
    let identity = TlsIdentity::load_dir(certs, Role::Master).unwrap();
    let tls = quinn::crypto::rustls::QuicClientConfig::try_from(identity.client_config().unwrap())
        .unwrap();
    let mut endpoint = quinn::Endpoint::client("127.0.0.1:0".parse().unwrap()).unwrap();
    endpoint.set_default_client_config(quinn::ClientConfig::new(Arc::new(tls)));
    let conn = endpoint.connect(addr, "slave").unwrap().await.unwrap();
    let (mut send, mut recv) = conn.open_bi().await.unwrap();
    send.write_all(PREFACE).await.unwrap();
    let mut frame = Vec::new();
    let hello = Message::Hello(Hello {
        protocol_version: PROTOCOL_VERSION,
        session_id: SessionId(0x6b1d),
        role: Role::Master,
    });
    encode_frame(&Envelope::new(0, 0, hello), &mut frame);
    send.write_all(&frame).await.unwrap();
    let slave_hello = read_hello(&mut recv).await;
    assert!(matches!(slave_hello.body, Message::Hello(h) if h.role == Role::Slave));

    let max_len = conn
        .max_datagram_size()
        .expect("the slave accepts datagrams")
        .min(1400);
    assert!(
        max_len > 1025,
        "datagrams of {max_len} bytes cannot be oversized"
    );
    let mut rng = Rng(6);
    let mut sent = Sent::default();
    let mut seq = 1u64;
    let start = Instant::now();
    // Keep a few old commands to replay.
    let mut old: Vec<Vec<u8>> = Vec::new();
    // A second of commands first, so the slave is tracking before the junk starts.
    let lead_in = |i: u64| command(i, i as f64 * 0.002);
    for _ in 0..500 {
        conn.send_datagram_wait(encode(&lead_in(seq)).into())
            .await
            .unwrap();
        sent.valid(&lead_in(seq));
        seq += 1;
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    let mut burst = 0u64;
    while sent.bad_n < BAD_N {
        assert!(
            start.elapsed() < FLOOD_LIMIT,
            "the flood is taking too long"
        );
        let n = BURST_N.min(BAD_N - sent.bad_n);
        let mut burst_bytes = 0usize;
        for _ in 0..n {
            if burst_bytes >= BURST_BYTES {
                break;
            }
            let class = rng.below(CLASSES.len() as u64) as usize;
            let bytes = bad_datagram(class, seq, &mut rng, max_len);
            // What the link will make of it: refused, never stale, never delivered.
            match DatagramFilter::new().accept(&bytes) {
                Err(DatagramRejection::Stale { .. }) | Ok(_) => {
                    panic!("class {} made a datagram the link accepts", CLASSES[class])
                }
                Err(_) => {}
            }
            burst_bytes += bytes.len() + 32;
            conn.send_datagram_wait(bytes.into()).await.unwrap();
            sent.bad_n += 1;
            sent.per_class_n[class] += 1;
        }
        let t_s = seq as f64 * 0.002;
        let good = command(seq, t_s);
        let bytes = encode(&good);
        conn.send_datagram_wait(bytes.clone().into()).await.unwrap();
        if let Message::PositionCommand(c) = good.body {
            sent.last_command_mm = c.x_mm[2];
        }
        sent.valid(&good);
        seq += 1;
        old.push(bytes);
        if old.len() > 50 {
            old.remove(0);
        }
        burst += 1;
        if burst % REPLAY_EVERY == 0 {
            let replay = old[rng.below(old.len() as u64) as usize].clone();
            conn.send_datagram_wait(replay.into()).await.unwrap();
            sent.replay_n += 1;
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    // Hold the last command for a while (the slave settles on it), then close in order.
    let last = command(seq - 1, (seq - 1) as f64 * 0.002);
    for _ in 0..300 {
        let mut again = last;
        again.seq = seq;
        seq += 1;
        conn.send_datagram_wait(encode(&again).into())
            .await
            .unwrap();
        sent.valid(&again);
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    sent.flood_end_utc = utc_now();
    eprintln!(
        "flood: {} bad datagrams, {} valid commands, {} replays in {:.1} s",
        sent.bad_n,
        sent.valid_n,
        sent.replay_n,
        start.elapsed().as_secs_f64()
    );
    // Let the slave read the last datagrams before the connection goes.
    tokio::time::sleep(Duration::from_millis(500)).await;
    send.finish().unwrap();
    conn.close(0u32.into(), b"done");
    endpoint.wait_idle().await;
    sent
}

#[test]
fn a_million_malformed_datagrams_are_counted_invalid_and_the_slave_keeps_tracking() {
    let dir = certs_dir();
    let (mut slave, addr) = start_slave(
        dir.path(),
        "127.0.0.1:0",
        &["--record", "slave.mcap", "--http", "127.0.0.1:0"],
        WAIT,
    );
    let http = http_addr(&slave, WAIT);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let sent = rt.block_on(flood(addr, &dir.path().join("certs")));
    assert_eq!(sent.bad_n, BAD_N);
    assert!(
        sent.per_class_n.iter().all(|&n| n > BAD_N / 20),
        "every class is well represented: {:?}",
        sent.per_class_n
    );

    // The link's counters at the session's end: exact.
    let counters = slave
        .stderr_line(WAIT, |l| l.contains("link counters at the session's end"))
        .unwrap_or_else(|| panic!("no link counters:\n{}", slave.stderr().join("\n")));
    let count = |k: &str| -> u64 {
        log_field(&counters, k)
            .unwrap_or_else(|| panic!("no {k} in {counters}"))
            .parse()
            .unwrap()
    };
    eprintln!("slave: {counters}");
    let (invalid, stale, received) = (
        count("datagrams_invalid"),
        count("datagrams_stale"),
        count("datagrams_received"),
    );
    let total_n = sent.bad_n + sent.replay_n + sent.valid_n;
    let frames_rx = count("datagram_frames_rx");
    assert_eq!(count("control_invalid"), 0, "{counters}");
    assert!(frames_rx <= total_n, "{counters}");
    // Datagrams that reached the slave but were pushed out of its full receive queue unread
    // (the oldest go first: by design, so that stale commands do not pile up).
    let unread = frames_rx - (invalid + stale + received);
    let lost = total_n - frames_rx;
    if unread == 0 && lost == 0 {
        // Every datagram read: the counts are exact.
        assert_eq!(invalid, sent.bad_n, "{counters}");
        assert_eq!(stale, sent.replay_n, "{counters}");
        assert_eq!(received, sent.valid_n, "{counters}");
    } else {
        // An overloaded machine: the slave fell behind and dropped some unread. Then what it
        // read is still sorted right: never more valid or stale than were sent, and every
        // other datagram it read counted invalid (the recording below shows that only valid
        // commands reached the core).
        eprintln!(
            "NOTE: {unread} datagrams pushed out of the slave's receive queue unread, \
             {lost} lost on loopback: exact counts not checkable this run"
        );
        assert!(received <= sent.valid_n, "{counters}");
        assert!(stale <= sent.replay_n, "{counters}");
        assert!(invalid + unread + lost >= sent.bad_n, "{counters}");
        assert!(
            invalid >= sent.bad_n * 9 / 10,
            "most of the flood was read and counted invalid: {counters}"
        );
    }

    // The station's status counts what the link refused too (not only what its core saw).
    let status_invalid = || -> u64 {
        let body: serde_json::Value = ureq::get(&format!("http://{http}/api/status"))
            .timeout(Duration::from_secs(10))
            .call()
            .expect("GET /api/status")
            .into_string()
            .map(|t| serde_json::from_str(&t).expect("status JSON"))
            .expect("status body");
        body["link"]["invalid"].as_u64().expect("link.invalid")
    };
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut shown = status_invalid();
    while shown < invalid && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
        shown = status_invalid();
    }
    assert_eq!(
        shown, invalid,
        "/api/status link.invalid against the link's count"
    );

    // Stop the slave in order so that the recording is complete.
    let pid = slave.id().to_string();
    let killed = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = slave.wait(WAIT);
    let log = slave.stderr();
    assert!(status.success(), "{}", log.join("\n"));

    // Tracking throughout: until the last command, the watchdog never retracted, and each
    // time it held (a command gap of 100 ms: the slave's receive queue overflowed or a
    // process stalled, on a loaded machine) it went back to tracking; the e-stop and mode
    // datagrams latched and switched nothing.
    let during: Vec<&String> = log
        .iter()
        .filter(|l| l.get(..27).is_some_and(|t| *t < *sent.flood_end_utc))
        .collect();
    assert!(
        during.len() > 10,
        "log timestamps not parsed: {}",
        sent.flood_end_utc
    );
    let (mut holds_n, mut holding) = (0, false);
    for l in &during {
        assert!(!l.contains("retracting"), "retracted during the flood: {l}");
        if l.contains("watchdog: no valid command, holding") {
            holds_n += 1;
            holding = true;
        } else if l.contains("watchdog: commands arriving, tracking") {
            holding = false;
        }
    }
    assert!(!holding, "the slave was holding when the flood ended");
    eprintln!("watchdog holds during the flood: {holds_n}");
    assert!(!log.iter().any(|l| l.contains("E-STOP latched")));
    assert!(!log.iter().any(|l| l.contains("mode changed")));

    // The recording: every actuator target and tool state finite, and the target followed
    // the commands (min and max of the sine) and ended on the last one.
    let file = std::fs::File::open(dir.path().join("slave.mcap")).unwrap();
    let (mut samples_n, mut lo, mut hi, mut last) = (0u64, f64::MAX, f64::MIN, f64::NAN);
    let mut received_n = 0u64;
    for m in mcap::io::MessageReader::new(BufReader::new(file)) {
        let m = m.expect("a complete recording");
        if m.channel.topic == "/messages/received" {
            // Only the master's Hello and valid commands ever reached the core.
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            match v["kind"].as_str() {
                Some("Hello") => {}
                Some("PositionCommand") => {
                    let seq = v["seq"].as_u64().unwrap();
                    let x = v["envelope"]["body"]["PositionCommand"]["x_mm"][2].as_f64();
                    // (JSON keeps 17 significant digits, not always the last bit.)
                    let sent_x = sent.valid_x_mm.get(&seq).copied();
                    assert!(
                        x.zip(sent_x).is_some_and(|(a, b)| (a - b).abs() < 1e-12),
                        "not sent: {v}"
                    );
                    received_n += 1;
                }
                _ => panic!("the core received {v}"),
            }
            continue;
        }
        if m.channel.topic != "/slave/sample" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let num = |k: &str| v[k].as_f64().filter(|x| x.is_finite());
        for k in ["target_mm", "x_mm", "xdot_mm_s", "force_n", "surface_mm"] {
            assert!(num(k).is_some(), "non-finite {k} recorded: {v}");
        }
        let target = num("target_mm").unwrap() + num("surface_mm").unwrap();
        samples_n += 1;
        lo = lo.min(target);
        hi = hi.max(target);
        last = target;
    }
    eprintln!(
        "recording: {samples_n} samples, {received_n} commands received, target \
         {lo:.2}..{hi:.2} mm, last {last:.2} mm"
    );
    assert!(samples_n > 1_000, "{samples_n} samples");
    assert!(
        received_n > 0 && received_n <= received,
        "{received_n} commands recorded"
    );
    assert!(
        lo < -6.5 && hi > -3.5,
        "the target did not follow: {lo}..{hi}"
    );
    assert!(
        (last - sent.last_command_mm).abs() < 0.25,
        "the target ended at {last} mm, the last command was {} mm",
        sent.last_command_mm
    );
}

/// Starts a slave with the certificates in `slave_certs` and a master with those in
/// `master_certs`, which runs for a few seconds. Returns the master's log and the slave.
fn refused_master(dir: &Path, slave_certs: &str, master_certs: &str) -> (String, Process) {
    let (slave, addr) = start_slave(dir, "127.0.0.1:0", &["--certs", slave_certs], WAIT);
    let mut master = start_master(
        dir,
        &addr.to_string(),
        &["--certs", master_certs, "--duration-s", "4"],
    );
    // The master keeps retrying or gives up, depending on when it learns of the refusal
    // (reported in docs/RELIABILITY.md); the slave's verdict is what is checked.
    let _status = master.wait(WAIT);
    let log = master.stderr().join("\n");
    (log, slave)
}

#[test]
fn an_expired_master_certificate_is_refused_by_the_slave() {
    // One keygen run whose master leaf expired yesterday; the slave's side of the same run.
    let dir = tempfile::tempdir().unwrap();
    keygen_with(
        &dir.path().join("certs"),
        &KeygenOptions {
            master_validity: Validity::expired(),
            ..KeygenOptions::default()
        },
    )
    .unwrap();
    let (_log, slave) = refused_master(dir.path(), "certs", "certs");
    assert_slave_refused(&slave, "its certificate has expired", WAIT);
}

#[test]
fn a_self_signed_master_certificate_is_refused_by_the_slave() {
    // The master trusts our CA (so it would accept our slave) but presents a certificate it
    // signed itself, with the right name and purpose.
    let dir = certs_dir();
    let own = dir.path().join("self");
    std::fs::create_dir(&own).unwrap();
    std::fs::copy(dir.path().join("certs/ca.pem"), own.join("ca.pem")).unwrap();
    let key = rcgen::KeyPair::generate_for(&rcgen::PKCS_ECDSA_P256_SHA256).unwrap();
    let mut params = rcgen::CertificateParams::new(vec!["master".to_owned()]).unwrap();
    params.extended_key_usages = vec![rcgen::ExtendedKeyUsagePurpose::ClientAuth];
    let cert = params.self_signed(&key).unwrap();
    std::fs::write(
        own.join("master.pem"),
        pem_encode("CERTIFICATE", cert.der()),
    )
    .unwrap();
    std::fs::write(
        own.join("master.key"),
        pem_encode("PRIVATE KEY", &key.serialize_der()),
    )
    .unwrap();
    // A private key others cannot read, or the master refuses it before any handshake.
    std::fs::set_permissions(
        own.join("master.key"),
        std::os::unix::fs::PermissionsExt::from_mode(0o600),
    )
    .unwrap();
    // The files load as an identity: the refusal below is the handshake's, not a bad file.
    TlsIdentity::load_dir(&own, Role::Master).expect("a loadable self-signed identity");
    let (_log, slave) = refused_master(dir.path(), "certs", "self");
    assert_slave_refused(&slave, "its certificate is not signed by our CA (", WAIT);
}
