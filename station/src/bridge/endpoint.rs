//! One end of the bridge: a non-blocking UDP socket bound to `bind` and connected to `peer`
//! (so the kernel drops datagrams from any other address), polled once per loop tick.
//!
//! [`Endpoint::poll`] reads every pending datagram without ever blocking, decodes each
//! ([`decode`](teleop_wire::bridge::decode)), refuses sequence numbers that are not after the newest
//! accepted one, counts the refused by [`Reason`](teleop_wire::bridge::Reason) with at most one log line a
//! second, and returns the newest valid packet of the tick (or none). [`Endpoint::is_silent`]
//! says whether no valid packet came for longer than `timeout_ms`; after such a silence any
//! sequence number is accepted again, so a restarted device process (which counts from 0
//! again) is heard. [`Endpoint::send`] numbers and sends one packet, never blocking either.
//! Time is an argument (µs on the caller's clock).

use serde::Serialize;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use teleop_wire::bridge::{
    decode, encode_into, BridgeError, Kind, Limits, Packet, Payload, ReasonCounts,
};
use tracing::warn;

/// At most this many datagrams are read per poll, so a flood cannot hold a loop tick.
pub const MAX_PER_POLL: usize = 4096;

/// At most one line about refused packets per this many µs.
const LOG_EVERY_US: u64 = 1_000_000;

/// Logs, at `$level`, the [`BridgeCounters`] `$c` as fields in this order: `received`,
/// `valid`, the counters named in the first list, `invalid`, one field per
/// [`Reason`](teleop_wire::bridge::Reason) (named by [`Reason::name`](teleop_wire::bridge::Reason::name)), the counters
/// named in the second list; then the message. The one list of reason fields for every line.
macro_rules! log_counters {
    ($level:ident, $c:expr, [$($before:ident),*], [$($after:ident),*], $($message:tt)+) => {{
        let c: &BridgeCounters = $c;
        let r = &c.by_reason;
        tracing::$level!(
            received = c.received,
            valid = c.valid,
            $($before = c.$before,)*
            invalid = c.invalid,
            oversize = r.oversize,
            truncated = r.truncated,
            magic = r.magic,
            version = r.version,
            kind = r.kind,
            reserved = r.reserved,
            non_finite = r.non_finite,
            out_of_range = r.out_of_range,
            stale = r.stale,
            $($after = c.$after,)*
            $($message)+
        )
    }};
}

/// Where an endpoint listens and whom it talks to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndpointConfig {
    /// Local address (port 0: any free port; [`Endpoint::local_addr`] tells which).
    pub bind: SocketAddr,
    /// The other process's address: the only source accepted, the only destination.
    pub peer: SocketAddr,
    /// Allow non-loopback addresses (the bridge is unauthenticated: off by default).
    pub allow_remote: bool,
    /// No valid packet for longer than this counts as a silent device, ms.
    pub timeout_ms: f64,
}

/// A bridge configuration that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EndpointConfigError {
    /// A non-loopback address without `allow_remote`.
    #[error(
        "{key} = {addr}: expected a loopback address (127.0.0.1 or ::1); the bridge is not \
         authenticated, set allow_remote = true to use another"
    )]
    NotLoopback {
        /// `bind` or `peer`.
        key: &'static str,
        /// The address given.
        addr: SocketAddr,
    },
    /// The peer's port is 0.
    #[error("peer = {addr}: expected the device's own port, not 0")]
    PeerPortZero {
        /// The address given.
        addr: SocketAddr,
    },
    /// A timeout that is not a positive number of milliseconds.
    #[error("timeout_ms = {value}: expected milliseconds in (0, 60000]")]
    Timeout {
        /// The value given.
        value: f64,
    },
}

impl EndpointConfig {
    /// Checks the addresses and the timeout; the error names the key.
    pub fn validate(&self) -> Result<(), EndpointConfigError> {
        for (key, addr) in [("bind", self.bind), ("peer", self.peer)] {
            if !self.allow_remote && !addr.ip().is_loopback() {
                return Err(EndpointConfigError::NotLoopback { key, addr });
            }
        }
        if self.peer.port() == 0 {
            return Err(EndpointConfigError::PeerPortZero { addr: self.peer });
        }
        if !(self.timeout_ms > 0.0 && self.timeout_ms <= 60_000.0) {
            return Err(EndpointConfigError::Timeout {
                value: self.timeout_ms,
            });
        }
        Ok(())
    }
}

/// What crossed one endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct BridgeCounters {
    /// Datagrams read.
    pub received: u64,
    /// Valid packets (each is newer than the one before it).
    pub valid: u64,
    /// Valid packets overtaken by a newer valid one in the same poll (never used).
    pub superseded: u64,
    /// Refused packets, all reasons.
    pub invalid: u64,
    /// Refused packets, by reason.
    pub by_reason: ReasonCounts,
    /// Packets sent.
    pub sent: u64,
    /// Sends that failed (the peer's port closed, or the socket buffer full): not retried.
    pub send_errors: u64,
    /// Times the peer fell silent for longer than the timeout.
    pub silences: u64,
}

/// A bridge endpoint. See the module docs.
#[derive(Debug)]
pub struct Endpoint {
    socket: UdpSocket,
    peer: SocketAddr,
    expect: Kind,
    limits: Limits,
    timeout_us: u64,
    /// For log lines: "haptic device", "robot controller", "station".
    name: &'static str,
    opened_us: u64,
    newest_seq: Option<u64>,
    last_valid_us: Option<u64>,
    was_silent: bool,
    next_seq: u64,
    counters: BridgeCounters,
    last_error: Option<BridgeError>,
    logged_invalid: u64,
    last_log_us: Option<u64>,
    rx: Vec<u8>,
    tx: Vec<u8>,
}

impl Endpoint {
    /// Binds `cfg.bind`, connects to `cfg.peer` and turns blocking off. Takes packets of kind
    /// `expect` within `limits`; `name` is the peer's, for log lines; `now_us` starts the
    /// silence clock. Does not validate `cfg` (see [`EndpointConfig::validate`]).
    pub fn open(
        cfg: &EndpointConfig,
        expect: Kind,
        limits: Limits,
        name: &'static str,
        now_us: u64,
    ) -> std::io::Result<Endpoint> {
        let socket = UdpSocket::bind(cfg.bind)?;
        socket.connect(cfg.peer)?;
        socket.set_nonblocking(true)?;
        Ok(Endpoint {
            socket,
            peer: cfg.peer,
            expect,
            limits,
            timeout_us: (cfg.timeout_ms * 1000.0).round() as u64,
            name,
            opened_us: now_us,
            newest_seq: None,
            last_valid_us: None,
            was_silent: false,
            next_seq: 0,
            counters: BridgeCounters::default(),
            last_error: None,
            logged_invalid: 0,
            last_log_us: None,
            // Larger than any UDP datagram, so that an oversized one is seen whole (a short
            // buffer would silently truncate it to a plausible length).
            rx: vec![0; 65_536],
            tx: Vec::with_capacity(teleop_wire::bridge::MAX_PACKET_LEN),
        })
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The peer's address.
    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    /// Reads every pending datagram (at most [`MAX_PER_POLL`]) and returns the newest valid
    /// packet among them, if any. Never blocks.
    pub fn poll(&mut self, now_us: u64) -> Option<Packet> {
        if self.is_silent(now_us) {
            // A restarted peer counts from 0 again.
            self.newest_seq = None;
        }
        let mut newest: Option<Packet> = None;
        for _ in 0..MAX_PER_POLL {
            let len = match self.socket.recv(&mut self.rx) {
                Ok(len) => len,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                // The ICMP answer to an earlier send to a closed port: nothing to read.
                Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
                Err(e) => {
                    warn!(error = %e, "bridge to the {}: receive failed", self.name);
                    break;
                }
            };
            self.counters.received += 1;
            match self.accept(len) {
                Ok(p) => {
                    self.counters.valid += 1;
                    if newest.replace(p).is_some() {
                        self.counters.superseded += 1;
                    }
                }
                Err(e) => {
                    self.counters.invalid += 1;
                    self.counters.by_reason.bump(e.reason());
                    self.last_error = Some(e);
                }
            }
        }
        if newest.is_some() {
            self.last_valid_us = Some(now_us);
        }
        let silent = self.is_silent(now_us);
        if silent && !self.was_silent {
            self.counters.silences += 1;
        }
        self.was_silent = silent;
        self.log_invalid(now_us);
        newest
    }

    fn accept(&mut self, len: usize) -> Result<Packet, BridgeError> {
        let p = decode(&self.rx[..len], self.expect, &self.limits)?;
        if let Some(newest) = self.newest_seq {
            if p.seq <= newest {
                return Err(BridgeError::StaleSequence { seq: p.seq, newest });
            }
        }
        self.newest_seq = Some(p.seq);
        Ok(p)
    }

    /// One line about refused packets, at most once a second, when there are new ones.
    fn log_invalid(&mut self, now_us: u64) {
        let c = &self.counters;
        if c.invalid == self.logged_invalid
            || self
                .last_log_us
                .is_some_and(|t| now_us.saturating_sub(t) < LOG_EVERY_US)
        {
            return;
        }
        log_counters!(
            warn,
            c,
            [],
            [],
            "bridge: dropped {} invalid packets from the {} since the last line; the last: {}",
            c.invalid - self.logged_invalid,
            self.name,
            self.last_error
                .as_ref()
                .map_or_else(String::new, ToString::to_string),
        );
        self.logged_invalid = c.invalid;
        self.last_log_us = Some(now_us);
    }

    /// Whether no valid packet arrived for longer than the timeout (counting from `open`
    /// until the first one).
    pub fn is_silent(&self, now_us: u64) -> bool {
        let since = self.last_valid_us.unwrap_or(self.opened_us);
        now_us.saturating_sub(since) > self.timeout_us
    }

    /// When the last valid packet arrived, µs (None: never).
    pub fn last_valid_us(&self) -> Option<u64> {
        self.last_valid_us
    }

    /// Numbers `payload` with the next sequence number, stamps it with `now_us` and sends
    /// it. Never blocks; a failure is counted, not retried.
    pub fn send(&mut self, now_us: u64, payload: Payload) {
        let packet = Packet {
            seq: self.next_seq,
            t_us: now_us,
            payload,
        };
        self.next_seq += 1;
        encode_into(&packet, &mut self.tx);
        match self.socket.send(&self.tx) {
            Ok(_) => self.counters.sent += 1,
            Err(_) => self.counters.send_errors += 1,
        }
    }

    /// The counters so far.
    pub fn counters(&self) -> BridgeCounters {
        self.counters
    }

    /// The last refusal, for logs.
    pub fn last_error(&self) -> Option<&BridgeError> {
        self.last_error.as_ref()
    }
}

impl Drop for Endpoint {
    /// The totals, once, when the station stops.
    fn drop(&mut self) {
        log_counters!(
            info,
            &self.counters,
            [superseded],
            [sent, send_errors, silences],
            "bridge to the {} closed",
            self.name
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};
    use teleop_wire::bridge::{encode, Force, Reason, Stylus};

    fn pair(timeout_ms: f64) -> (Endpoint, UdpSocket) {
        let device = UdpSocket::bind("127.0.0.1:0").unwrap();
        let cfg = EndpointConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: device.local_addr().unwrap(),
            allow_remote: false,
            timeout_ms,
        };
        cfg.validate().unwrap();
        let ep = Endpoint::open(&cfg, Kind::Stylus, Limits::WIRE, "test device", 0).unwrap();
        device.connect(ep.local_addr().unwrap()).unwrap();
        (ep, device)
    }

    fn stylus(seq: u64, x_mm: f64) -> Vec<u8> {
        encode(&Packet {
            seq,
            t_us: 0,
            payload: Payload::Stylus(Stylus { x_mm, v_mm_s: 0.0 }),
        })
    }

    /// Polls until `n` datagrams have been read (loopback delivery is quick but not
    /// synchronous); bounded at 5 s.
    fn poll_until(ep: &mut Endpoint, now_us: u64, n: u64) -> Option<Packet> {
        let deadline = Instant::now() + Duration::from_secs(5);
        let mut newest = None;
        while ep.counters().received < n && Instant::now() < deadline {
            if let Some(p) = ep.poll(now_us) {
                newest = Some(p);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(ep.counters().received, n, "datagrams lost on loopback");
        newest
    }

    #[test]
    fn newest_valid_wins_and_old_or_duplicate_sequence_numbers_are_refused() {
        let (mut ep, dev) = pair(50.0);
        assert_eq!(ep.poll(0), None, "nothing pending: no packet, no blocking");
        for (seq, x) in [(5, 1.0), (3, 2.0), (7, 3.0), (7, 4.0), (6, 5.0)] {
            dev.send(&stylus(seq, x)).unwrap();
        }
        dev.send(&stylus(8, f64::NAN)).unwrap();
        dev.send(b"garbage").unwrap();
        let p = poll_until(&mut ep, 1_000, 7).expect("a valid packet");
        assert_eq!(p.seq, 7);
        assert_eq!(
            p.payload,
            Payload::Stylus(Stylus {
                x_mm: 3.0,
                v_mm_s: 0.0
            })
        );
        let c = ep.counters();
        assert_eq!((c.valid, c.invalid), (2, 5));
        // Seq 5 was overtaken by 7 if both were read in one poll (loopback usually delivers
        // before `send` returns, but nothing promises it).
        assert!(c.superseded <= 1);
        assert_eq!(c.by_reason.get(Reason::Stale), 3);
        assert_eq!(c.by_reason.get(Reason::NonFinite), 1);
        assert_eq!(c.by_reason.get(Reason::Truncated), 1);
        assert_eq!(c.by_reason.total(), c.invalid);
        assert!(matches!(
            ep.last_error(),
            Some(BridgeError::Truncated { len: 7 })
        ));
    }

    #[test]
    fn oversized_datagrams_are_seen_whole_and_refused() {
        let (mut ep, dev) = pair(50.0);
        let mut big = stylus(1, 0.0);
        big.resize(2000, 0);
        dev.send(&big).unwrap();
        assert_eq!(poll_until(&mut ep, 0, 1), None);
        assert!(matches!(
            ep.last_error(),
            Some(BridgeError::Oversize { len: 2000, .. })
        ));
    }

    #[test]
    fn silence_is_timed_from_the_last_valid_packet_and_resets_the_sequence() {
        let (mut ep, dev) = pair(50.0);
        assert!(!ep.is_silent(50_000));
        assert!(
            ep.is_silent(50_001),
            "never heard: silent after the timeout"
        );
        dev.send(&stylus(100, 1.0)).unwrap();
        assert!(poll_until(&mut ep, 60_000, 1).is_some());
        assert!(!ep.is_silent(110_000) && ep.is_silent(110_001));
        assert_eq!(ep.counters().silences, 0, "silence is counted by poll");
        // Within the timeout a restart's low numbers are stale...
        dev.send(&stylus(0, 2.0)).unwrap();
        assert_eq!(poll_until(&mut ep, 70_000, 2), None);
        // ...after it, a restarted device counting from 0 is heard again.
        assert!(ep.poll(200_000).is_none());
        assert_eq!(ep.counters().silences, 1);
        dev.send(&stylus(0, 3.0)).unwrap();
        let p = poll_until(&mut ep, 200_100, 3).expect("accepted after the silence");
        assert_eq!(p.seq, 0);
        assert!(!ep.is_silent(200_100));
    }

    #[test]
    fn sends_are_numbered_and_datagrams_from_strangers_never_arrive() {
        let (mut ep, dev) = pair(50.0);
        ep.send(10, Payload::Force(Force { f_n: 1.5 }));
        ep.send(11, Payload::Force(Force { f_n: -0.5 }));
        dev.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut buf = [0u8; 64];
        for (seq, f) in [(0, 1.5), (1, -0.5)] {
            let n = dev.recv(&mut buf).unwrap();
            let p = decode(&buf[..n], Kind::Force, &Limits::WIRE).unwrap();
            assert_eq!(
                (p.seq, p.t_us - 10, p.payload),
                (seq, seq, Payload::Force(Force { f_n: f }))
            );
        }
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        stranger
            .send_to(&stylus(1, 0.0), ep.local_addr().unwrap())
            .unwrap();
        dev.send(&stylus(2, 0.0)).unwrap();
        poll_until(&mut ep, 0, 1);
        assert_eq!(ep.counters().valid, 1, "only the peer's packet was read");
        assert_eq!(ep.counters().sent, 2);
    }

    #[test]
    fn remote_addresses_need_allow_remote() {
        let mut cfg = EndpointConfig {
            bind: "0.0.0.0:7090".parse().unwrap(),
            peer: "127.0.0.1:7091".parse().unwrap(),
            allow_remote: false,
            timeout_ms: 50.0,
        };
        let e = cfg.validate().unwrap_err();
        assert!(
            e.to_string()
                .starts_with("bind = 0.0.0.0:7090: expected a loopback"),
            "{e}"
        );
        cfg.allow_remote = true;
        cfg.validate().unwrap();
        cfg.bind = "[::1]:0".parse().unwrap();
        cfg.allow_remote = false;
        cfg.validate().unwrap();
        cfg.peer = "10.0.0.2:7091".parse().unwrap();
        assert!(cfg
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("peer = 10.0.0.2"));
        cfg.peer = "127.0.0.1:0".parse().unwrap();
        assert!(matches!(
            cfg.validate(),
            Err(EndpointConfigError::PeerPortZero { .. })
        ));
        cfg.peer = "127.0.0.1:1".parse().unwrap();
        for t in [0.0, -1.0, f64::NAN, 1e9] {
            cfg.timeout_ms = t;
            assert!(cfg
                .validate()
                .unwrap_err()
                .to_string()
                .contains("timeout_ms"));
        }
    }
}
