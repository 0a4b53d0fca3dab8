//! The link itself: QUIC endpoints, the connection, its datagrams and its control stream.
//!
//! The slave [`Link::listen`]s and [`accept`](crate::accept::Listener::accept)s (handshakes
//! side by side, bounded, with address validation under load: [`accept`](crate::accept)); the
//! master [`Link::connect`]s, or keeps a [`Connector`](crate::connector::Connector) to
//! reconnect from one endpoint ([`connector`](crate::connector)). Both get a [`Link`], a
//! cheap-to-clone handle that
//! several tokio tasks can use at once (one receiving datagrams, one receiving control
//! messages, any number sending). A link is *established* only when both the QUIC/TLS
//! handshake and the control-stream preface exchange are done (see
//! [`control_stream`](crate::control_stream)), so a master whose certificate the slave
//! refuses gets the refusal from `connect` itself.
//!
//! Tokio is used for the network only (docs/ARCHITECTURE.md#threads-of-a-station): real-time loops exchange values with the
//! tasks that own the link through watch channels. [`Link::send_datagram`] does not block and
//! may be called from any thread.

use crate::congestion::CongestionControl;
use crate::control_stream::{encode_frame, FrameDecoder, FrameError, PREFACE};
use crate::datagrams::{buffer_bytes, DatagramFilter, ReceiveCounters};
use crate::tls::{TlsError, TlsIdentity, ALPN};
use quinn::crypto::rustls::{HandshakeData, QuicClientConfig, QuicServerConfig};
use quinn::{
    Connection, ConnectionError, Endpoint, IdleTimeout, RecvStream, SendStream, TransportConfig,
    VarInt,
};
use rustls::pki_types::CertificateDer;
use std::fmt;
use std::net::SocketAddr;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use teleop_wire::codec::{decode, encode};
use teleop_wire::envelope::Envelope;
use teleop_wire::error::ValidationError;
use teleop_wire::message::{Channel, Role};
use teleop_wire::validate::Validate;
use tracing::{debug, error, info, warn};

/// How a link's transport behaves. [`LinkConfig::default`] is what the stations use; tests
/// shorten the timers.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// How often an otherwise idle connection sends a PING, so that neither side's idle
    /// timer fires while the operator is not moving: default 1 s.
    pub keep_alive_interval: Duration,
    /// Silence after which the connection is declared dead, on either side (QUIC takes the
    /// smaller of the two): default 10 s. The slave's watchdog (100 ms, docs/ARCHITECTURE.md#safety-in-one-place-each) acts
    /// long before; this only bounds how long a dead peer holds the session.
    pub idle_timeout: Duration,
    /// Bound on the master's connecting: the QUIC/TLS handshake plus the control-stream
    /// preface exchange. Default 5 s.
    pub handshake_timeout: Duration,
    /// Bound on the slave's side of one handshake (the same two steps), default 3 s: a
    /// client that stops answering frees its slot after this long. Several handshakes run at
    /// once ([`accept`](crate::accept)), so a silent client delays nobody else.
    pub accept_timeout: Duration,
    /// Handshakes the slave runs at once, at most: default 16. Attempts beyond are refused
    /// (QUIC `CONNECTION_REFUSED`; a master retries).
    pub max_handshakes_in_flight: usize,
    /// From this many handshakes in flight ("under load"), a client whose address is not
    /// validated is first sent a QUIC Retry, which it must answer from its address: default
    /// 1, so a master arriving alone pays nothing and one arriving during a flood of spoofed
    /// or silent attempts pays one round trip.
    pub validate_address_from: usize,
    /// The round-trip time QUIC assumes before it has measured one: default 100 ms
    /// (quinn's own is 333 ms). It sets how soon an unanswered Initial packet is sent
    /// again, so a master retrying a slave that is just coming back gets in within a few
    /// hundred ms; on a longer path the extra early Initial is harmless.
    pub initial_rtt: Duration,
    /// Size of quinn's outgoing datagram queue, in slots of one real-time datagram
    /// ([`DATAGRAM_SLOT_BYTES`](crate::datagrams::DATAGRAM_SLOT_BYTES)): default 4, i.e. at
    /// most ≈ 4 ms of 1 kHz commands can wait; when full the oldest queued datagram is
    /// dropped for the new one.
    pub datagram_send_slots: usize,
    /// Size of quinn's incoming datagram queue, in slots: default 64 (≈ 64 ms at 1 kHz, for a
    /// receiving task that is briefly late); when full the oldest is dropped. It also caps
    /// the size of datagram the peer may send (QUIC `max_datagram_frame_size`).
    pub datagram_receive_slots: usize,
    /// The congestion controller: default [`CongestionControl::Fixed`] (see
    /// [`congestion`](crate::congestion) for the measurement behind it).
    pub congestion: CongestionControl,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            keep_alive_interval: Duration::from_secs(1),
            idle_timeout: Duration::from_secs(10),
            handshake_timeout: Duration::from_secs(5),
            accept_timeout: Duration::from_secs(3),
            max_handshakes_in_flight: 16,
            validate_address_from: 1,
            initial_rtt: Duration::from_millis(100),
            datagram_send_slots: 4,
            datagram_receive_slots: 64,
            congestion: CongestionControl::default(),
        }
    }
}

impl LinkConfig {
    /// The quinn transport configuration of the station `local`: keep-alive, idle timeout,
    /// datagram buffers, congestion controller, and the streams the *peer* may open: one
    /// bidirectional stream (the control stream) for the master to open on the slave, none
    /// for the slave to open on the master, and no unidirectional ones.
    pub fn transport_config(&self, local: Role) -> Result<TransportConfig, LinkError> {
        let idle = IdleTimeout::try_from(self.idle_timeout).map_err(|_| LinkError::Config {
            detail: format!("idle timeout {:?} is too long for QUIC", self.idle_timeout),
        })?;
        let mut t = TransportConfig::default();
        t.keep_alive_interval(Some(self.keep_alive_interval))
            .max_idle_timeout(Some(idle))
            .initial_rtt(self.initial_rtt)
            .max_concurrent_bidi_streams(VarInt::from_u32(match local {
                Role::Slave => 1,
                Role::Master => 0,
            }))
            .max_concurrent_uni_streams(VarInt::from_u32(0))
            .datagram_send_buffer_size(buffer_bytes(self.datagram_send_slots))
            .datagram_receive_buffer_size(Some(buffer_bytes(self.datagram_receive_slots)))
            .congestion_controller_factory(self.congestion.factory());
        Ok(t)
    }

    pub(crate) fn server_config(
        &self,
        identity: &TlsIdentity,
    ) -> Result<quinn::ServerConfig, LinkError> {
        let tls = QuicServerConfig::try_from(identity.server_config()?).map_err(|e| {
            LinkError::Tls(TlsError::Config {
                side: "server (slave)",
                detail: e.to_string(),
            })
        })?;
        let mut config = quinn::ServerConfig::with_crypto(Arc::new(tls));
        config
            .transport_config(Arc::new(self.transport_config(Role::Slave)?))
            // Attempts waiting for the admitting task, which takes each at once: a few
            // times the handshakes it may run, rather than quinn's 65,536.
            .max_incoming(self.max_handshakes_in_flight.saturating_mul(4).max(16));
        Ok(config)
    }

    pub(crate) fn client_config(
        &self,
        identity: &TlsIdentity,
    ) -> Result<quinn::ClientConfig, LinkError> {
        let tls = QuicClientConfig::try_from(identity.client_config()?).map_err(|e| {
            LinkError::Tls(TlsError::Config {
                side: "client (master)",
                detail: e.to_string(),
            })
        })?;
        let mut config = quinn::ClientConfig::new(Arc::new(tls));
        config.transport_config(Arc::new(self.transport_config(Role::Master)?));
        Ok(config)
    }
}

/// The application close codes a link sends in CONNECTION_CLOSE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloseCode {
    /// 0: an orderly close ([`Link::close`]).
    Normal,
    /// 1: the peer sent garbage on the control stream, or a frame was interrupted.
    ProtocolViolation,
    /// Any other code, for the stations' own reasons.
    Other(u32),
}

impl CloseCode {
    /// The code on the wire.
    pub const fn code(self) -> u32 {
        match self {
            CloseCode::Normal => 0,
            CloseCode::ProtocolViolation => 1,
            CloseCode::Other(code) => code,
        }
    }
}

impl From<CloseCode> for VarInt {
    fn from(code: CloseCode) -> Self {
        VarInt::from_u32(code.code())
    }
}

/// Why a link operation failed. Each variant names what failed and, where there is one,
/// the peer.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The identity could not be turned into a TLS configuration.
    #[error(transparent)]
    Tls(#[from] TlsError),
    /// A [`LinkConfig`] value quinn cannot use.
    #[error("invalid link configuration: {detail}")]
    Config {
        /// What is wrong.
        detail: String,
    },
    /// The UDP socket could not be bound (address in use, no runtime, out of file
    /// descriptors, …).
    #[error("cannot bind a QUIC endpoint on {addr}: {source}")]
    Bind {
        /// The local address.
        addr: SocketAddr,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// quinn would not even start connecting (e.g. an invalid server name).
    #[error("cannot connect to {peer} as {server_name:?}: {source}")]
    Connect {
        /// The slave's address.
        peer: SocketAddr,
        /// The name its certificate must carry.
        server_name: String,
        /// quinn's reason.
        #[source]
        source: quinn::ConnectError,
    },
    /// The handshake failed: a certificate was refused (by either side; the reason says
    /// which), no common ALPN, the peer closed or vanished before the link was established.
    #[error("handshake with {peer} failed: {source}")]
    Handshake {
        /// The peer's address.
        peer: SocketAddr,
        /// quinn's reason; a TLS refusal reads e.g. `invalid peer certificate: UnknownIssuer`.
        #[source]
        source: ConnectionError,
    },
    /// The handshake and preface exchange took longer than
    /// [`LinkConfig::handshake_timeout`].
    #[error("no link with {peer} within {timeout:?}")]
    HandshakeTimeout {
        /// The peer's address.
        peer: SocketAddr,
        /// The configured bound.
        timeout: Duration,
    },
    /// The peer negotiated another application protocol (cannot happen with rustls, which
    /// refuses the handshake; checked anyway).
    #[error(
        "peer {peer} speaks ALPN {got:?}, expected {:?}",
        String::from_utf8_lossy(ALPN)
    )]
    Alpn {
        /// The peer's address.
        peer: SocketAddr,
        /// The negotiated protocol, lossily as text.
        got: Option<String>,
    },
    /// The connection ended: closed by either side, timed out, reset.
    #[error("connection lost: {0}")]
    ConnectionLost(#[source] ConnectionError),
    /// The peer sent garbage on the control stream; the link has closed the connection.
    #[error("control stream protocol violation: {0}")]
    ControlProtocol(#[source] FrameError),
    /// The peer finished its half of the control stream: it is shutting down.
    #[error("the peer finished the control stream")]
    ControlStreamFinished,
    /// The control stream failed without the connection failing (reset or stopped by the
    /// peer).
    #[error("control stream failed: {detail}")]
    ControlStream {
        /// quinn's reason.
        detail: String,
    },
    /// A message was given to the wrong channel: real-time messages go as datagrams, control
    /// messages on the stream ([`Message::channel`](teleop_wire::Message::channel)).
    #[error("{kind} travels on the {expected:?} channel, not this one")]
    WrongChannel {
        /// The message kind.
        kind: &'static str,
        /// Where it belongs.
        expected: Channel,
    },
    /// An envelope to send failed validation: the peer would drop it (a local bug).
    #[error("refusing to send an invalid envelope: {0}")]
    InvalidOutgoing(#[source] ValidationError),
    /// The datagram could not be queued (too large, or datagrams unsupported by the peer).
    #[error("cannot send datagram: {0}")]
    SendDatagram(#[source] quinn::SendDatagramError),
    /// The listener's endpoint was closed.
    #[error("the listening endpoint is closed")]
    EndpointClosed,
}

impl LinkError {
    /// Whether this is a local configuration error, found before connecting: the identity,
    /// a value of [`LinkConfig`], the server name or address, or a message the station should
    /// never have sent. Retrying cannot fix it; it is the one kind of error that should end a
    /// station.
    pub fn is_config_error(&self) -> bool {
        use quinn::ConnectError as C;
        match self {
            LinkError::Tls(_)
            | LinkError::Config { .. }
            | LinkError::WrongChannel { .. }
            | LinkError::InvalidOutgoing(_) => true,
            LinkError::Connect { source, .. } => matches!(
                source,
                C::InvalidServerName(_)
                    | C::InvalidRemoteAddress(_)
                    | C::UnsupportedVersion
                    | C::NoDefaultClientConfig
            ),
            _ => false,
        }
    }

    /// Whether a new connection attempt may succeed: everything but a configuration error
    /// ([`LinkError::is_config_error`]) and a closed listener. That includes a TLS refusal:
    /// the CONNECTION_CLOSE that carries it is not authenticated (an on-path host can forge
    /// one in an Initial packet), and an operator may fix the certificates meanwhile; and it
    /// includes the OS running out of sockets or buffers
    /// ([`LinkError::is_resource_exhaustion`]).
    pub fn is_transient(&self) -> bool {
        !self.is_config_error() && !matches!(self, LinkError::EndpointClosed)
    }

    /// Whether the OS ran out of a resource: file descriptors (`EMFILE`, `ENFILE`), buffer
    /// space (`ENOBUFS`) or memory (`ENOMEM`), while binding a socket.
    pub fn is_resource_exhaustion(&self) -> bool {
        match self {
            LinkError::Bind { source, .. } => is_resource_exhaustion(source),
            _ => false,
        }
    }

    /// Whether this is a TLS refusal: a certificate refused by either side.
    pub fn is_tls_refusal(&self) -> bool {
        matches!(self, LinkError::Handshake { source, .. } if is_tls_refusal(source))
    }
}

fn is_resource_exhaustion(e: &std::io::Error) -> bool {
    #[cfg(unix)]
    {
        matches!(
            e.raw_os_error(),
            Some(libc::EMFILE | libc::ENFILE | libc::ENOBUFS | libc::ENOMEM)
        )
    }
    #[cfg(not(unix))]
    {
        e.kind() == std::io::ErrorKind::OutOfMemory
    }
}

/// TLS alerts travel as QUIC CRYPTO_ERROR codes 0x100–0x1ff (RFC 9001 §4.8).
fn is_tls_refusal(e: &ConnectionError) -> bool {
    let code = match e {
        ConnectionError::TransportError(t) => u64::from(t.code),
        ConnectionError::ConnectionClosed(c) => u64::from(c.error_code),
        _ => return false,
    };
    (0x100..0x200).contains(&code)
}

/// Counters since the link was established, and quinn's view of the path.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkStats {
    /// Datagrams handed to quinn by [`Link::send_datagram`].
    pub datagrams_sent: u64,
    /// Of those, how many found the send queue full and so pushed out an older queued
    /// datagram (an estimate from quinn's free-space report).
    pub datagrams_displaced: u64,
    /// Datagrams delivered by [`Link::recv_datagram`].
    pub datagrams_received: u64,
    /// Received datagrams dropped as not newer than the newest of their kind (late,
    /// duplicated, replayed).
    pub datagrams_stale: u64,
    /// Received datagrams dropped as undecodable, invalid or misrouted.
    pub datagrams_invalid: u64,
    /// Control messages written.
    pub control_sent: u64,
    /// Control messages delivered.
    pub control_received: u64,
    /// Garbage frames on the control stream (each closes the connection, so 0 or 1).
    pub control_invalid: u64,
    /// quinn's smoothed round-trip time.
    pub rtt: Duration,
    /// quinn's congestion window, bytes.
    pub cwnd_bytes: u64,
    /// Congestion events quinn's controller saw.
    pub congestion_events: u64,
    /// Packets quinn declared lost.
    pub lost_packets: u64,
    /// Packets sent.
    pub sent_packets: u64,
    /// DATAGRAM frames put on the wire (excludes those displaced from the queue).
    pub datagram_frames_tx: u64,
    /// DATAGRAM frames received from the wire (before decoding or filtering).
    pub datagram_frames_rx: u64,
    /// UDP payload bytes sent, all QUIC overhead included.
    pub udp_tx_bytes: u64,
    /// UDP payload bytes received.
    pub udp_rx_bytes: u64,
}

#[derive(Debug, Default)]
struct Counters {
    datagrams_sent: AtomicU64,
    datagrams_displaced: AtomicU64,
    datagrams_received: AtomicU64,
    datagrams_stale: AtomicU64,
    datagrams_invalid: AtomicU64,
    control_sent: AtomicU64,
    control_received: AtomicU64,
    control_invalid: AtomicU64,
}

pub(crate) use crate::counters::{bump, get};

struct ControlTx {
    stream: SendStream,
    buf: Vec<u8>,
}

struct ControlRx {
    stream: RecvStream,
    decoder: FrameDecoder,
}

struct Inner {
    conn: Connection,
    endpoint: Endpoint,
    role: Role,
    control_tx: tokio::sync::Mutex<ControlTx>,
    control_rx: tokio::sync::Mutex<ControlRx>,
    filter: Mutex<DatagramFilter>,
    counters: Counters,
}

/// An established connection between the master and the slave. Clones share it.
#[derive(Clone)]
pub struct Link {
    inner: Arc<Inner>,
}

impl fmt::Debug for Link {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Link")
            .field("role", &self.inner.role)
            .field("peer", &self.inner.conn.remote_address())
            .finish_non_exhaustive()
    }
}

impl Link {
    pub(crate) fn new(
        conn: Connection,
        endpoint: Endpoint,
        role: Role,
        send: SendStream,
        recv: RecvStream,
    ) -> Link {
        info!(peer = %conn.remote_address(), %role, "link established");
        Link {
            inner: Arc::new(Inner {
                conn,
                endpoint,
                role,
                control_tx: tokio::sync::Mutex::new(ControlTx {
                    stream: send,
                    buf: Vec::with_capacity(128),
                }),
                control_rx: tokio::sync::Mutex::new(ControlRx {
                    stream: recv,
                    decoder: FrameDecoder::new(),
                }),
                filter: Mutex::new(DatagramFilter::new()),
                counters: Counters::default(),
            }),
        }
    }

    /// This side's role: [`Role::Master`] for a connected link, `Slave` for an
    /// accepted one.
    pub fn role(&self) -> Role {
        self.inner.role
    }

    /// The peer's UDP address.
    pub fn remote_address(&self) -> SocketAddr {
        self.inner.conn.remote_address()
    }

    /// The peer's leaf certificate, DER (verified in the handshake).
    pub fn peer_certificate(&self) -> Option<CertificateDer<'static>> {
        let chain = self
            .inner
            .conn
            .peer_identity()?
            .downcast::<Vec<CertificateDer<'static>>>()
            .ok()?;
        chain.first().cloned()
    }

    /// Whether `other`'s peer presented the same certificate as this link's: the same
    /// station (same key), on another connection.
    pub fn same_peer(&self, other: &Link) -> bool {
        match (self.peer_certificate(), other.peer_certificate()) {
            (Some(a), Some(b)) => a == b,
            _ => false,
        }
    }

    /// Frames received and authenticated on this connection so far (acknowledgements,
    /// pings, datagrams, stream data): a count that stops when the peer falls silent, and
    /// that nobody without the connection's keys can move.
    pub fn frames_heard(&self) -> u64 {
        let f = self.inner.conn.stats().frame_rx;
        f.acks + f.ping + f.datagram + f.stream
    }

    /// The negotiated ALPN protocol (always [`ALPN`] on an established link).
    pub fn alpn(&self) -> Option<Vec<u8>> {
        negotiated_alpn(&self.inner.conn)
    }

    /// The largest datagram payload the path and the peer accept now, bytes; `None` if the
    /// peer does not support datagrams.
    pub fn max_datagram_size(&self) -> Option<usize> {
        self.inner.conn.max_datagram_size()
    }

    /// Queues a real-time envelope as one datagram, without waiting. The envelope must be a
    /// datagram-channel message and valid. When the small send queue is full the oldest
    /// queued datagram is dropped for this one (counted as displaced): newer data wins.
    pub fn send_datagram(&self, envelope: &Envelope) -> Result<(), LinkError> {
        check_outgoing(envelope, Channel::Datagram)?;
        let bytes = encode(envelope);
        let inner = &self.inner;
        let displaces = inner.conn.datagram_send_buffer_space() < bytes.len();
        inner
            .conn
            .send_datagram(bytes.into())
            .map_err(|e| match e {
                quinn::SendDatagramError::ConnectionLost(e) => LinkError::ConnectionLost(e),
                other => LinkError::SendDatagram(other),
            })?;
        bump(&inner.counters.datagrams_sent);
        if displaces {
            bump(&inner.counters.datagrams_displaced);
        }
        Ok(())
    }

    /// The next real-time envelope from the peer that is valid and newer than every one of
    /// its kind delivered before. Invalid datagrams are counted and logged (throttled),
    /// stale ones counted, and both skipped. Cancel-safe. Errors only when the connection
    /// ends.
    pub async fn recv_datagram(&self) -> Result<Envelope, LinkError> {
        let inner = &self.inner;
        loop {
            let bytes = inner
                .conn
                .read_datagram()
                .await
                .map_err(LinkError::ConnectionLost)?;
            let verdict = inner
                .filter
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .accept(&bytes);
            let counters = ReceiveCounters {
                received: &inner.counters.datagrams_received,
                stale: &inner.counters.datagrams_stale,
                invalid: &inner.counters.datagrams_invalid,
            };
            if let Some(envelope) =
                counters.tally(verdict, inner.conn.remote_address(), bytes.len())
            {
                return Ok(envelope);
            }
        }
    }

    /// Writes a control envelope as one frame on the control stream (reliable, ordered). The
    /// envelope must be a stream-channel message and valid.
    ///
    /// Not cancel-safe in one respect: if this future is dropped in the middle of a frame
    /// (possible only while QUIC flow control blocks the stream), the half-written frame
    /// would corrupt the stream, so the connection is closed. Give sending its own task
    /// rather than racing it in `select!`.
    pub async fn send_control(&self, envelope: &Envelope) -> Result<(), LinkError> {
        check_outgoing(envelope, Channel::Stream)?;
        let inner = &self.inner;
        let mut tx = inner.control_tx.lock().await;
        let ControlTx { stream, buf } = &mut *tx;
        buf.clear();
        encode_frame(envelope, buf);
        let guard = CloseIfInterrupted {
            conn: &inner.conn,
            armed: true,
        };
        let written = stream.write_all(buf).await;
        guard.disarm();
        written.map_err(|e| write_error(e, None))?;
        bump(&inner.counters.control_sent);
        Ok(())
    }

    /// The next control envelope from the peer, in order. Cancel-safe: bytes read are kept
    /// for the next call. A garbage frame (empty, oversize, undecodable, invalid, or a
    /// real-time message) is counted and logged, and closes the connection.
    pub async fn recv_control(&self) -> Result<Envelope, LinkError> {
        let inner = &self.inner;
        let mut rx = inner.control_rx.lock().await;
        let mut chunk = [0u8; 2048];
        loop {
            match rx.decoder.next_frame() {
                Ok(Some(frame)) => {
                    let envelope = decode(&frame)
                        .map_err(FrameError::Decode)
                        .and_then(|e| match e.body.channel() {
                            Channel::Stream => Ok(e),
                            Channel::Datagram => Err(FrameError::WrongChannel {
                                kind: e.body.name(),
                            }),
                        });
                    return match envelope {
                        Ok(envelope) => {
                            bump(&inner.counters.control_received);
                            Ok(envelope)
                        }
                        Err(e) => Err(self.control_garbage(e)),
                    };
                }
                Ok(None) => {}
                Err(e) => return Err(self.control_garbage(e)),
            }
            match rx.stream.read(&mut chunk).await {
                Ok(Some(n)) => rx.decoder.push(&chunk[..n]),
                Ok(None) => {
                    return Err(match rx.decoder.finish() {
                        Ok(()) => LinkError::ControlStreamFinished,
                        Err(e) => self.control_garbage(e),
                    })
                }
                Err(e) => return Err(read_error(e)),
            }
        }
    }

    fn control_garbage(&self, e: FrameError) -> LinkError {
        let inner = &self.inner;
        bump(&inner.counters.control_invalid);
        error!(
            peer = %inner.conn.remote_address(),
            "closing the connection: garbage on the control stream: {e}"
        );
        inner.conn.close(
            CloseCode::ProtocolViolation.into(),
            b"control stream protocol violation",
        );
        LinkError::ControlProtocol(e)
    }

    /// Counters and quinn's path statistics, now.
    pub fn stats(&self) -> LinkStats {
        let c = &self.inner.counters;
        let q = self.inner.conn.stats();
        LinkStats {
            datagrams_sent: get(&c.datagrams_sent),
            datagrams_displaced: get(&c.datagrams_displaced),
            datagrams_received: get(&c.datagrams_received),
            datagrams_stale: get(&c.datagrams_stale),
            datagrams_invalid: get(&c.datagrams_invalid),
            control_sent: get(&c.control_sent),
            control_received: get(&c.control_received),
            control_invalid: get(&c.control_invalid),
            rtt: self.inner.conn.rtt(),
            cwnd_bytes: q.path.cwnd,
            congestion_events: q.path.congestion_events,
            lost_packets: q.path.lost_packets,
            sent_packets: q.path.sent_packets,
            datagram_frames_tx: q.frame_tx.datagram,
            datagram_frames_rx: q.frame_rx.datagram,
            udp_tx_bytes: q.udp_tx.bytes,
            udp_rx_bytes: q.udp_rx.bytes,
        }
    }

    /// An orderly close: finishes the control stream, waits up to `within` for the peer to
    /// acknowledge everything written on it (so a last e-stop or mode message is not lost),
    /// then closes the connection with [`CloseCode::Normal`].
    pub async fn shutdown(&self, within: Duration) {
        {
            let mut tx = self.inner.control_tx.lock().await;
            if tx.stream.finish().is_ok() {
                // Err: the wait timed out, or the stream or connection is already gone;
                // either way there is nothing more to wait for.
                let _ = tokio::time::timeout(within, tx.stream.stopped()).await;
            }
        }
        self.close();
    }

    /// Closes the connection with [`CloseCode::Normal`]. Returns at once; data not yet
    /// acknowledged is abandoned (see [`Link::shutdown`]). Call [`Link::wait_idle`] before
    /// exiting the process so the peer is told.
    pub fn close(&self) {
        self.close_with(CloseCode::Normal, "closed");
    }

    /// Closes the connection with a code and a reason for the peer's log.
    pub fn close_with(&self, code: CloseCode, reason: &str) {
        debug!(peer = %self.inner.conn.remote_address(), code = code.code(), reason, "closing link");
        self.inner.conn.close(code.into(), reason.as_bytes());
    }

    /// Waits until the connection has ended, and says why.
    pub async fn closed(&self) -> ConnectionError {
        self.inner.conn.closed().await
    }

    /// Why the connection ended, if it has.
    pub fn close_reason(&self) -> Option<ConnectionError> {
        self.inner.conn.close_reason()
    }

    /// Waits until the endpoint has finished closing its connections (so the peer received
    /// the close), bounded by quinn's drain period (3 × the probe timeout).
    pub async fn wait_idle(&self) {
        self.inner.endpoint.wait_idle().await;
    }
}

/// Closes the connection if dropped while armed: a control frame was interrupted.
struct CloseIfInterrupted<'a> {
    conn: &'a Connection,
    armed: bool,
}

impl CloseIfInterrupted<'_> {
    fn disarm(mut self) {
        self.armed = false;
    }
}

impl Drop for CloseIfInterrupted<'_> {
    fn drop(&mut self) {
        if self.armed {
            error!(
                peer = %self.conn.remote_address(),
                "closing the connection: a control frame write was interrupted mid-frame"
            );
            self.conn.close(
                CloseCode::ProtocolViolation.into(),
                b"control frame interrupted",
            );
        }
    }
}

pub(crate) fn check_outgoing(envelope: &Envelope, channel: Channel) -> Result<(), LinkError> {
    if envelope.body.channel() != channel {
        return Err(LinkError::WrongChannel {
            kind: envelope.body.name(),
            expected: envelope.body.channel(),
        });
    }
    envelope.validate().map_err(LinkError::InvalidOutgoing)
}

fn negotiated_alpn(conn: &Connection) -> Option<Vec<u8>> {
    conn.handshake_data()?
        .downcast::<HandshakeData>()
        .ok()?
        .protocol
}

pub(crate) fn check_alpn(conn: &Connection) -> Result<(), LinkError> {
    match negotiated_alpn(conn) {
        Some(p) if p == ALPN => Ok(()),
        other => {
            let e = LinkError::Alpn {
                peer: conn.remote_address(),
                got: other.map(|p| String::from_utf8_lossy(&p).into_owned()),
            };
            conn.close(CloseCode::ProtocolViolation.into(), b"wrong ALPN");
            Err(e)
        }
    }
}

pub(crate) async fn read_preface(
    conn: &Connection,
    recv: &mut RecvStream,
) -> Result<(), LinkError> {
    let mut got = [0u8; PREFACE.len()];
    let peer = conn.remote_address();
    let bad = |got: &[u8]| {
        conn.close(CloseCode::ProtocolViolation.into(), b"bad control preface");
        LinkError::ControlProtocol(FrameError::BadPreface { got: got.to_vec() })
    };
    match recv.read_exact(&mut got).await {
        Ok(()) if &got == PREFACE => Ok(()),
        Ok(()) => Err(bad(&got)),
        Err(quinn::ReadExactError::FinishedEarly(n)) => Err(bad(&got[..n])),
        Err(quinn::ReadExactError::ReadError(quinn::ReadError::ConnectionLost(source))) => {
            Err(LinkError::Handshake { peer, source })
        }
        Err(quinn::ReadExactError::ReadError(e)) => Err(read_error(e)),
    }
}

fn read_error(e: quinn::ReadError) -> LinkError {
    match e {
        quinn::ReadError::ConnectionLost(e) => LinkError::ConnectionLost(e),
        other => LinkError::ControlStream {
            detail: other.to_string(),
        },
    }
}

/// `during_handshake`: the peer, when the write is part of establishing the link.
pub(crate) fn write_error(e: quinn::WriteError, during_handshake: Option<SocketAddr>) -> LinkError {
    match (e, during_handshake) {
        (quinn::WriteError::ConnectionLost(source), Some(peer)) => {
            LinkError::Handshake { peer, source }
        }
        (quinn::WriteError::ConnectionLost(e), None) => LinkError::ConnectionLost(e),
        (other, _) => LinkError::ControlStream {
            detail: other.to_string(),
        },
    }
}

/// One line on the side that refused (with rustls' reason), or that was refused.
pub(crate) fn log_handshake_failure(local: Role, peer: SocketAddr, e: &LinkError) {
    let peer_role = match local {
        Role::Master => Role::Slave,
        Role::Slave => Role::Master,
    };
    match e {
        LinkError::Handshake {
            source: ConnectionError::TransportError(reason),
            ..
        } if e.is_tls_refusal() => warn!(
            %peer, %local,
            "refused the {peer_role}'s TLS handshake: {reason}"
        ),
        LinkError::Handshake {
            source: ConnectionError::ConnectionClosed(close),
            ..
        } if e.is_tls_refusal() => warn!(
            %peer, %local,
            "the {peer_role} refused our TLS handshake: {close}"
        ),
        other => warn!(%peer, %local, "no link with the {peer_role}: {other}"),
    }
}
