//! One station's QUIC state: the quinn-proto endpoint, its one connection and the UDP socket,
//! behind one lock ([`super::handle`]). Every method runs to completion without waiting:
//! it takes input (a UDP datagram, the time, an application datagram), lets quinn-proto act
//! on it, and sends what quinn-proto has to send.

use super::mailbox::Mailbox;
use crate::counters::bump;
use crate::datagrams::{DatagramFilter, ReceiveCounters};
use bytes::{Bytes, BytesMut};
use quinn_proto::{
    ConnectionError, ConnectionHandle, DatagramEvent, Endpoint, Event, SendDatagramError,
    ServerConfig, Transmit,
};
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;
use teleop_wire::envelope::Envelope;
use tracing::debug;

/// Where a received, accepted datagram goes: runs on the network thread while it holds the
/// connection, so it must not block (put the value in a bounded exchange) and must not call
/// back into its [`DirectLink`](super::DirectLink).
pub type Sink = Box<dyn FnMut(Envelope) + Send>;

/// Where the connection stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum State {
    /// No connection yet (a slave waiting for its master), or its handshake is under way.
    Handshaking,
    /// The QUIC/TLS handshake is done and confirmed — on the master, the slave's
    /// HANDSHAKE_DONE has arrived, i.e. the slave accepted the master's certificate (TLS lets
    /// a client finish before the server has checked it): datagrams flow.
    Established,
    /// The connection ended, for this reason.
    Closed(ConnectionError),
}

/// Datagram counters, shared with the handle.
#[derive(Debug, Default)]
pub struct Counters {
    /// Datagrams handed to quinn-proto.
    pub datagrams_sent: AtomicU64,
    /// Datagrams displaced from the mailbox by newer ones (the network thread held the
    /// connection for longer than the mailbox's slots last).
    pub datagrams_displaced: AtomicU64,
    /// Datagrams sent by the calling thread itself (no hand-off).
    pub datagrams_sent_inline: AtomicU64,
    /// Time in those inline sends, ns in all.
    pub inline_send_ns: AtomicU64,
    /// Received, valid and newest: given to the sink.
    pub datagrams_received: AtomicU64,
    /// Received but older than one of its kind already delivered.
    pub datagrams_stale: AtomicU64,
    /// Received but not a valid envelope.
    pub datagrams_invalid: AtomicU64,
    /// Times the network thread woke (a packet, a timer, a wake-up).
    pub network_wakeups: AtomicU64,
    /// Wake-ups other threads asked for (an inline send armed an earlier timer, a close).
    pub wake_requests: AtomicU64,
    /// UDP datagrams received.
    pub udp_received: AtomicU64,
    /// Time from each `recv` returning to its datagram handled (decrypted, filtered, given
    /// to the sink, any ACK sent), ns in all: quinn-proto's receive work and ours.
    pub receive_work_ns: AtomicU64,
    /// UDP datagrams sent.
    pub udp_sent: AtomicU64,
    /// Time inside the `send_to` calls, ns in all.
    pub send_syscall_ns: AtomicU64,
}

/// The endpoint, its connection, the socket and what the received datagrams go through.
pub struct Core {
    endpoint: Endpoint,
    /// `Some` on the slave: the configuration an incoming connection is accepted with.
    server_config: Option<Arc<ServerConfig>>,
    conn: Option<(ConnectionHandle, quinn_proto::Connection)>,
    socket: UdpSocket,
    /// quinn-proto writes outgoing packets here.
    tx_buf: Vec<u8>,
    state: State,
    /// quinn-proto reported `Connected` (TLS finished on this side).
    connected: bool,
    filter: DatagramFilter,
    sink: Sink,
    mailbox: Arc<Mailbox>,
    counters: Arc<Counters>,
}

impl Core {
    /// A core on `socket` (non-blocking), with a connection already started (master) or none
    /// yet (slave, `server_config` set).
    pub fn new(
        endpoint: Endpoint,
        server_config: Option<Arc<ServerConfig>>,
        conn: Option<(ConnectionHandle, quinn_proto::Connection)>,
        socket: UdpSocket,
        sink: Sink,
        mailbox: Arc<Mailbox>,
        counters: Arc<Counters>,
    ) -> Core {
        Core {
            endpoint,
            server_config,
            conn,
            socket,
            tx_buf: Vec::with_capacity(1500),
            state: State::Handshaking,
            connected: false,
            filter: DatagramFilter::new(),
            sink,
            mailbox,
            counters,
        }
    }

    /// Where the connection stands.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The connection, if there is one.
    pub fn connection(&self) -> Option<&quinn_proto::Connection> {
        self.conn.as_ref().map(|(_, c)| c)
    }

    /// The socket's local address.
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// When [`Core::handle_timeout`] must next be called, if ever.
    pub fn poll_timeout(&mut self) -> Option<Instant> {
        self.conn.as_mut().and_then(|(_, c)| c.poll_timeout())
    }

    /// Reads every UDP datagram waiting on the socket and handles each, [`Core::process`]ing
    /// it before reading the next (so a received datagram reaches the sink before the next
    /// `recv` call); `Ok(n)` datagrams.
    pub fn receive_all(&mut self, now: Instant, rx_buf: &mut [u8]) -> io::Result<usize> {
        let mut n = 0;
        loop {
            match self.socket.recv_from(rx_buf) {
                Ok((len, from)) => {
                    n += 1;
                    let started = Instant::now();
                    self.handle_udp(now, from, BytesMut::from(&rx_buf[..len]));
                    self.process(now);
                    bump(&self.counters.udp_received);
                    add_elapsed(&self.counters.receive_work_ns, started);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(n),
                // An ICMP error from an earlier send (port unreachable): QUIC's own timers
                // deal with an unreachable peer.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// One UDP datagram from `from`.
    fn handle_udp(&mut self, now: Instant, from: SocketAddr, data: BytesMut) {
        self.tx_buf.clear();
        match self
            .endpoint
            .handle(now, from, None, None, data, &mut self.tx_buf)
        {
            Some(DatagramEvent::ConnectionEvent(ch, event)) => {
                if let Some((handle, conn)) = &mut self.conn {
                    if *handle == ch {
                        conn.handle_event(event);
                    }
                }
            }
            Some(DatagramEvent::NewConnection(incoming)) => {
                let free = match &self.conn {
                    None => true,
                    Some((_, c)) => c.is_drained(),
                };
                if free && self.server_config.is_some() {
                    match self.endpoint.accept(
                        incoming,
                        now,
                        &mut self.tx_buf,
                        self.server_config.clone(),
                    ) {
                        Ok((ch, conn)) => {
                            debug!(peer = %from, "sans-IO link: handshake started");
                            self.conn = Some((ch, conn));
                            self.state = State::Handshaking;
                            self.connected = false;
                            self.filter = DatagramFilter::new();
                        }
                        Err(e) => {
                            debug!(peer = %from, "sans-IO link: refused: {}", e.cause);
                            if let Some(t) = e.response {
                                send(&self.socket, &self.tx_buf, &t, &self.counters);
                            }
                        }
                    }
                } else {
                    // One connection per station: anyone else is refused.
                    let t = self.endpoint.refuse(incoming, &mut self.tx_buf);
                    send(&self.socket, &self.tx_buf, &t, &self.counters);
                }
            }
            Some(DatagramEvent::Response(t)) => {
                send(&self.socket, &self.tx_buf, &t, &self.counters)
            }
            None => {}
        }
    }

    /// Fires the connection's timers if they are due.
    pub fn handle_timeout(&mut self, now: Instant) {
        if let Some((_, conn)) = &mut self.conn {
            if conn.poll_timeout().is_some_and(|t| t <= now) {
                conn.handle_timeout(now);
            }
        }
    }

    /// Queues one application datagram (the oldest queued one is dropped if quinn-proto's
    /// send buffer is full).
    pub fn queue_datagram(&mut self, bytes: Bytes) -> Result<(), SendDatagramError> {
        match &mut self.conn {
            Some((_, conn)) => {
                conn.datagrams().send(bytes, true)?;
                bump(&self.counters.datagrams_sent);
                Ok(())
            }
            None => Err(SendDatagramError::Disabled),
        }
    }

    /// Queues every datagram waiting in the mailbox.
    pub fn drain_mailbox(&mut self) {
        for bytes in self.mailbox.take_all() {
            // A datagram that no longer fits (the path shrank) or has no connection is
            // dropped: datagrams are unreliable, the next one follows within a period.
            let _ = self.queue_datagram(bytes);
        }
    }

    /// Lets quinn-proto act on everything handled so far: endpoint bookkeeping, connection
    /// events, received datagrams (to the sink), and sends what it has to send.
    pub fn process(&mut self, now: Instant) {
        let Some((ch, conn)) = &mut self.conn else {
            return;
        };
        let mut drained = false;
        while let Some(event) = conn.poll_endpoint_events() {
            drained |= event.is_drained();
            if let Some(back) = self.endpoint.handle_event(*ch, event) {
                conn.handle_event(back);
            }
        }
        while let Some(event) = conn.poll() {
            match event {
                Event::Connected => self.connected = true,
                Event::ConnectionLost { reason } => {
                    debug!(peer = %conn.remote_address(), "sans-IO link lost: {reason}");
                    self.state = State::Closed(reason);
                }
                // Datagrams are read below; no streams are accepted (none allowed).
                Event::DatagramReceived
                | Event::DatagramsUnblocked
                | Event::HandshakeDataReady
                | Event::Stream(_) => {}
            }
        }
        if self.connected
            && self.state == State::Handshaking
            && (conn.side().is_server() || conn.stats().frame_rx.handshake_done > 0)
        {
            debug!(peer = %conn.remote_address(), "sans-IO link established");
            self.state = State::Established;
        }
        while let Some(bytes) = conn.datagrams().recv() {
            let counters = ReceiveCounters {
                received: &self.counters.datagrams_received,
                stale: &self.counters.datagrams_stale,
                invalid: &self.counters.datagrams_invalid,
            };
            let verdict = self.filter.accept(&bytes);
            if let Some(envelope) = counters.tally(verdict, conn.remote_address(), bytes.len()) {
                (self.sink)(envelope);
            }
        }
        loop {
            self.tx_buf.clear();
            let Some(t) = conn.poll_transmit(now, 1, &mut self.tx_buf) else {
                break;
            };
            send(&self.socket, &self.tx_buf, &t, &self.counters);
        }
        if drained {
            self.conn = None;
        }
    }

    /// Closes the connection with `code` (sent in CONNECTION_CLOSE).
    pub fn close(&mut self, now: Instant, code: u32, reason: &str) {
        if let Some((_, conn)) = &mut self.conn {
            conn.close(
                now,
                quinn_proto::VarInt::from_u32(code),
                Bytes::copy_from_slice(reason.as_bytes()),
            );
        }
        self.process(now);
    }
}

/// Sends one transmit; a full socket buffer drops it (QUIC recovers what must arrive).
fn send(socket: &UdpSocket, buf: &[u8], t: &Transmit, counters: &Counters) {
    let started = Instant::now();
    let sent = socket.send_to(&buf[..t.size], t.destination);
    add_elapsed(&counters.send_syscall_ns, started);
    bump(&counters.udp_sent);
    if let Err(e) = sent {
        if e.kind() != io::ErrorKind::WouldBlock {
            debug!(to = %t.destination, "sans-IO link: send failed: {e}");
        }
    }
}

/// Adds the time since `started` to `counter`, ns.
pub(crate) fn add_elapsed(counter: &AtomicU64, started: Instant) {
    let ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
    counter.fetch_add(ns, Ordering::Relaxed);
}
