//! [`DirectLink`]: one station's end of a sans-IO link, its network thread, and the calls the
//! loop thread makes.

use super::core::{add_elapsed, Core, Counters, Sink, State};
use super::mailbox::Mailbox;
use super::thread::{self, Shared};
use crate::counters::{bump, get};
use crate::endpoint::{check_outgoing, CloseCode, LinkConfig, LinkError};
use crate::tls::{TlsIdentity, ALPN};
use quinn_proto::crypto::rustls::HandshakeData;
use quinn_proto::{AckFrequencyConfig, Endpoint, EndpointConfig, TransportConfig, VarInt};
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_wire::codec::encode;
use teleop_wire::envelope::Envelope;
use teleop_wire::message::{Channel, Role};

/// How often a waiting [`DirectLink::wait_established`] looks.
const HANDSHAKE_POLL: Duration = Duration::from_millis(1);

/// The peer is asked (QUIC ACK-frequency extension) to acknowledge every this many
/// ack-eliciting packets rather than every second one: at 1 kHz one ACK per 10 ms instead of
/// 2 ms, each of which costs both sides a wake-up, an encryption and a decryption. Loss
/// detection needs no more for unreliable datagrams.
const ACK_ELICITING_THRESHOLD: u32 = 10;

/// The same transport as [`Link`](crate::Link)'s ([`LinkConfig::transport_config`]), with
/// acknowledgements every [`ACK_ELICITING_THRESHOLD`] packets.
fn transport(config: &LinkConfig, local: Role) -> Result<Arc<TransportConfig>, LinkError> {
    let mut t = config.transport_config(local)?;
    let mut ack = AckFrequencyConfig::default();
    ack.ack_eliciting_threshold(VarInt::from_u32(ACK_ELICITING_THRESHOLD));
    t.ack_frequency_config(Some(ack));
    Ok(Arc::new(t))
}

/// One station's end of a link driven by its own network thread. Dropping it closes the
/// connection and ends the thread.
pub struct DirectLink {
    shared: Arc<Shared>,
    counters: Arc<Counters>,
    role: Role,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for DirectLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirectLink")
            .field("role", &self.role)
            .finish_non_exhaustive()
    }
}

/// A [`DirectLink`]'s counters.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DirectStats {
    /// Datagrams handed to QUIC.
    pub datagrams_sent: u64,
    /// Of those, sent by the calling thread itself (no hand-off to the network thread).
    pub datagrams_sent_inline: u64,
    /// Time in the inline sends, from the call to its return, ns in all (the `send_to`
    /// call included: see `send_syscall_ns`).
    pub inline_send_ns: u64,
    /// Datagrams displaced from the mailbox by newer ones while the network thread held the
    /// connection.
    pub datagrams_displaced: u64,
    /// Datagrams received, valid and newest (given to the sink).
    pub datagrams_received: u64,
    /// Received but stale.
    pub datagrams_stale: u64,
    /// Received but invalid.
    pub datagrams_invalid: u64,
    /// Times the network thread woke.
    pub network_wakeups: u64,
    /// Of those, asked for by another thread.
    pub wake_requests: u64,
    /// UDP datagrams received.
    pub udp_received: u64,
    /// Time from each `recv` returning to its datagram handled, ns in all.
    pub receive_work_ns: u64,
    /// UDP datagrams sent.
    pub udp_sent: u64,
    /// Time inside `send_to`, ns in all.
    pub send_syscall_ns: u64,
    /// QUIC packets sent.
    pub sent_packets: u64,
    /// QUIC packets declared lost.
    pub lost_packets: u64,
}

impl DirectLink {
    /// The master's end: binds a socket, starts the handshake with the slave at `remote`
    /// (its certificate must name `server_name`) and waits up to
    /// [`LinkConfig::handshake_timeout`] for it to finish. Received datagrams go to `sink`.
    pub fn connect(
        remote: SocketAddr,
        identity: &TlsIdentity,
        server_name: &str,
        config: &LinkConfig,
        sink: Sink,
    ) -> Result<DirectLink, LinkError> {
        let local: SocketAddr = match remote {
            SocketAddr::V4(_) => (Ipv4Addr::UNSPECIFIED, 0).into(),
            SocketAddr::V6(_) => (Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        let socket = bind(local)?;
        let mut endpoint = Endpoint::new(Arc::new(EndpointConfig::default()), None, false, None);
        let mut client_config = config.client_config(identity)?;
        client_config.transport_config(transport(config, Role::Master)?);
        let (ch, conn) = endpoint
            .connect(Instant::now(), client_config, remote, server_name)
            .map_err(|source| LinkError::Connect {
                peer: remote,
                server_name: server_name.to_owned(),
                source,
            })?;
        let link = DirectLink::start(
            Role::Master,
            local,
            endpoint,
            None,
            Some((ch, conn)),
            socket,
            config,
            sink,
        )?;
        link.wait_established(config.handshake_timeout)?;
        Ok(link)
    }

    /// The slave's end: binds `addr` and waits there for one master (see
    /// [`DirectLink::wait_established`]); anyone else is refused. Received datagrams go to
    /// `sink`.
    pub fn listen(
        addr: SocketAddr,
        identity: &TlsIdentity,
        config: &LinkConfig,
        sink: Sink,
    ) -> Result<DirectLink, LinkError> {
        let mut server_config = config.server_config(identity)?;
        server_config.transport_config(transport(config, Role::Slave)?);
        let server_config = Arc::new(server_config);
        let socket = bind(addr)?;
        let endpoint = Endpoint::new(
            Arc::new(crate::accept::server_endpoint_config(identity)),
            Some(Arc::clone(&server_config)),
            false,
            None,
        );
        DirectLink::start(
            Role::Slave,
            addr,
            endpoint,
            Some(server_config),
            None,
            socket,
            config,
            sink,
        )
    }

    /// Starts the network thread on `socket` (bound to `local`, as asked).
    #[allow(clippy::too_many_arguments)]
    fn start(
        role: Role,
        local: SocketAddr,
        endpoint: Endpoint,
        server_config: Option<Arc<quinn_proto::ServerConfig>>,
        conn: Option<(quinn_proto::ConnectionHandle, quinn_proto::Connection)>,
        socket: UdpSocket,
        config: &LinkConfig,
        sink: Sink,
    ) -> Result<DirectLink, LinkError> {
        let bind_err = |source| LinkError::Bind {
            addr: local,
            source,
        };
        let counters = Arc::new(Counters::default());
        let mailbox = Arc::new(Mailbox::new(config.datagram_send_slots));
        let socket_fd = socket.as_raw_fd();
        let mut core = Core::new(
            endpoint,
            server_config,
            conn,
            socket,
            sink,
            Arc::clone(&mailbox),
            Arc::clone(&counters),
        );
        // The master's first Initial packet goes out now.
        core.process(Instant::now());
        let shared = Arc::new(Shared {
            core: Mutex::new(core),
            mailbox,
            socket_fd,
            wake: thread::eventfd().map_err(bind_err)?,
            sleeping_until_ns: AtomicU64::new(0),
            epoch: Instant::now(),
            stop: AtomicBool::new(false),
            counters: Arc::clone(&counters),
        });
        let thread = {
            let shared = Arc::clone(&shared);
            std::thread::Builder::new()
                .name(format!("link-{role}"))
                .spawn(move || thread::run(&shared))
                .map_err(bind_err)?
        };
        Ok(DirectLink {
            shared,
            counters,
            role,
            thread: Some(thread),
        })
    }

    /// Waits (polling every ms) until the QUIC/TLS handshake is done and ALPN
    /// [`ALPN`] negotiated; the handshake's error if it failed.
    pub fn wait_established(&self, timeout: Duration) -> Result<(), LinkError> {
        let deadline = Instant::now() + timeout;
        loop {
            {
                let core = self.shared.lock();
                let peer = core
                    .connection()
                    .map_or(([0, 0, 0, 0], 0).into(), |c| c.remote_address());
                match core.state() {
                    State::Established => {
                        let alpn = core.connection().and_then(|c| {
                            c.crypto_session()
                                .handshake_data()?
                                .downcast::<HandshakeData>()
                                .ok()?
                                .protocol
                        });
                        return match alpn {
                            Some(p) if p == ALPN => Ok(()),
                            got => Err(LinkError::Alpn {
                                peer,
                                got: got.map(|p| String::from_utf8_lossy(&p).into_owned()),
                            }),
                        };
                    }
                    State::Closed(reason) => {
                        return Err(LinkError::Handshake {
                            peer,
                            source: reason.clone(),
                        })
                    }
                    State::Handshaking if Instant::now() >= deadline => {
                        return Err(LinkError::HandshakeTimeout { peer, timeout })
                    }
                    State::Handshaking => {}
                }
            }
            std::thread::sleep(HANDSHAKE_POLL);
        }
    }

    /// This side's role.
    pub fn role(&self) -> Role {
        self.role
    }

    /// The socket's local address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.shared.lock().local_addr()
    }

    /// Sends a real-time envelope as one datagram, without ever waiting: from the calling
    /// thread when the connection is free, else through the mailbox (the network thread holds
    /// the connection and sends it when it lets go). A full mailbox drops its oldest datagram
    /// for this one (counted as displaced).
    pub fn send_datagram(&self, envelope: &Envelope) -> Result<(), LinkError> {
        let started = Instant::now();
        check_outgoing(envelope, Channel::Datagram)?;
        let bytes = bytes::Bytes::from(encode(envelope));
        let shared = &self.shared;
        if let Ok(mut core) = shared.core.try_lock() {
            if let State::Closed(reason) = core.state() {
                return Err(LinkError::ConnectionLost(reason.clone()));
            }
            core.drain_mailbox();
            core.queue_datagram(bytes).map_err(send_error)?;
            core.process(Instant::now());
            bump(&self.counters.datagrams_sent_inline);
            shared.wake_if_sooner(&mut core);
            add_elapsed(&self.counters.inline_send_ns, started);
            return Ok(());
        }
        if shared.mailbox.put(bytes) {
            bump(&self.counters.datagrams_displaced);
        }
        // The network thread may have let go between the two: then nobody else will look.
        if let Ok(mut core) = shared.core.try_lock() {
            core.drain_mailbox();
            core.process(Instant::now());
            shared.wake_if_sooner(&mut core);
        }
        Ok(())
    }

    /// Where the connection stands.
    pub fn state(&self) -> State {
        self.shared.lock().state().clone()
    }

    /// The counters, and the connection's packet counts.
    pub fn stats(&self) -> DirectStats {
        let c = &self.counters;
        let (sent_packets, lost_packets) = self.shared.lock().connection().map_or((0, 0), |conn| {
            let s = conn.stats();
            (s.path.sent_packets, s.path.lost_packets)
        });
        DirectStats {
            datagrams_sent: get(&c.datagrams_sent),
            datagrams_sent_inline: get(&c.datagrams_sent_inline),
            inline_send_ns: get(&c.inline_send_ns),
            datagrams_displaced: get(&c.datagrams_displaced),
            datagrams_received: get(&c.datagrams_received),
            datagrams_stale: get(&c.datagrams_stale),
            datagrams_invalid: get(&c.datagrams_invalid),
            network_wakeups: get(&c.network_wakeups),
            wake_requests: get(&c.wake_requests),
            udp_received: get(&c.udp_received),
            receive_work_ns: get(&c.receive_work_ns),
            udp_sent: get(&c.udp_sent),
            send_syscall_ns: get(&c.send_syscall_ns),
            sent_packets,
            lost_packets,
        }
    }

    /// (datagrams sent, of which inline), without the connection's lock.
    #[cfg(test)]
    fn stats_without_lock(&self) -> (u64, u64) {
        (
            get(&self.counters.datagrams_sent),
            get(&self.counters.datagrams_sent_inline),
        )
    }

    /// Closes the connection with `code` (the peer sees it at once).
    pub fn close_with(&self, code: CloseCode, reason: &str) {
        let mut core = self.shared.lock();
        core.close(
            Instant::now(),
            quinn_proto::VarInt::from(code).into_inner() as u32,
            reason,
        );
        self.shared.wake();
    }
}

impl Drop for DirectLink {
    fn drop(&mut self) {
        self.close_with(CloseCode::Normal, "");
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.wake();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn bind(addr: SocketAddr) -> Result<UdpSocket, LinkError> {
    let socket = UdpSocket::bind(addr).map_err(|source| LinkError::Bind { addr, source })?;
    socket
        .set_nonblocking(true)
        .map_err(|source| LinkError::Bind { addr, source })?;
    Ok(socket)
}

fn send_error(e: quinn_proto::SendDatagramError) -> LinkError {
    use quinn_proto::SendDatagramError as E;
    LinkError::SendDatagram(match e {
        E::UnsupportedByPeer => quinn::SendDatagramError::UnsupportedByPeer,
        E::Disabled => quinn::SendDatagramError::Disabled,
        E::TooLarge => quinn::SendDatagramError::TooLarge,
        // Only a send that may not drop queued datagrams is ever blocked; every send here
        // may (quinn's own `send_datagram` treats it as unreachable). Named as what it would
        // mean: the datagram did not fit.
        E::Blocked(_) => quinn::SendDatagramError::TooLarge,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tls::{KeygenOptions, Pki};
    use std::sync::mpsc::sync_channel;
    use teleop_wire::message::{Message, PositionCommand};

    fn command(seq: u64) -> Envelope {
        Envelope::new(
            seq,
            seq,
            Message::PositionCommand(PositionCommand {
                x_mm: [0.0, 0.0, 1.0],
                xdot_mm_s: [0.0; 3],
                model_version: None,
            }),
        )
    }

    /// While another thread holds the master's connection, `send_datagram` returns at once
    /// (through the mailbox, not inline), and the network thread sends it once let go.
    #[test]
    fn a_send_while_the_connection_is_held_goes_through_the_mailbox_without_waiting() {
        let pki = Pki::generate(&KeygenOptions::default()).unwrap();
        let config = LinkConfig::default();
        let (tx, at_slave) = sync_channel(16);
        let slave = DirectLink::listen(
            "127.0.0.1:0".parse().unwrap(),
            &pki.identity(Role::Slave).unwrap(),
            &config,
            Box::new(move |e| {
                let _ = tx.try_send(e);
            }),
        )
        .unwrap();
        let master = DirectLink::connect(
            slave.local_addr().unwrap(),
            &pki.identity(Role::Master).unwrap(),
            "slave",
            &config,
            Box::new(|_| {}),
        )
        .unwrap();
        slave.wait_established(Duration::from_secs(5)).unwrap();

        let held = master.shared.lock();
        let started = Instant::now();
        master.send_datagram(&command(1)).unwrap();
        assert!(
            started.elapsed() < Duration::from_millis(100),
            "send_datagram waited for the lock"
        );
        let stats = master.stats_without_lock();
        assert_eq!(
            (stats.0, stats.1),
            (0, 0),
            "nothing sent yet, nothing inline"
        );
        drop(held);
        assert_eq!(
            at_slave.recv_timeout(Duration::from_secs(5)).unwrap(),
            command(1)
        );
        let s = master.stats();
        assert_eq!((s.datagrams_sent, s.datagrams_sent_inline), (1, 0));
    }
}
