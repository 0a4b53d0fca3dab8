//! The slave's side of connecting: admitting handshakes so that no outsider can block them.
//!
//! A [`Listener`] runs one task that takes every incoming connection attempt off the QUIC
//! endpoint as it arrives and decides at once:
//!
//! - **refuse** it (QUIC `CONNECTION_REFUSED`) while [`LinkConfig::max_handshakes_in_flight`]
//!   handshakes are already running — a bound on the state and CPU an outsider can claim;
//! - **Retry** it (RFC 9000 §8.1.2: the client must echo a token to prove it receives
//!   packets at its address) when at least [`LinkConfig::validate_address_from`] handshakes
//!   are in flight and its address is not validated yet — "under load", a spoofed or silent
//!   client costs one stateless packet and holds no slot; a real master echoes the token within
//!   one round trip;
//! - otherwise **admit** it: its handshake (QUIC/TLS, then the control-stream preface) runs
//!   in a task of its own, *beside* the others, bounded by [`LinkConfig::accept_timeout`].
//!
//! Established links, and failed attempts (for the log), come out of [`Listener::accept`] in
//! the order they finish. Before this, one handshake ran at a time, each allowed 5 s: one
//! unanswered ClientHello every 2 s kept every master out (docs/RELIABILITY.md, Security/Link).

use crate::control_stream::PREFACE;
use crate::datagrams::log_this_one;
use crate::endpoint::{
    bump, check_alpn, get, log_handshake_failure, read_preface, write_error, CloseCode, Link,
    LinkConfig, LinkError,
};
use crate::tls::TlsIdentity;
use quinn::{Endpoint, Incoming};
use std::fmt;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use teleop_wire::message::Role;
use tokio::sync::mpsc;
use tracing::{info, warn};

/// Failed attempts queued for [`Listener::accept`] at most; more are counted, not queued.
const FAILURES_QUEUED: usize = 64;

/// What the listener did with connection attempts, since it started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AcceptStats {
    /// Handshakes running now.
    pub in_flight: usize,
    /// Attempts admitted (their handshake started).
    pub admitted: u64,
    /// Attempts answered with a QUIC Retry (address validation under load).
    pub retried: u64,
    /// Attempts refused because [`LinkConfig::max_handshakes_in_flight`] were running.
    pub refused_full: u64,
    /// Admitted handshakes that did not finish within [`LinkConfig::accept_timeout`].
    pub timed_out: u64,
    /// Admitted handshakes that failed otherwise (a refused certificate, a close, …).
    pub failed: u64,
    /// Links established.
    pub established: u64,
}

#[derive(Debug, Default)]
struct Counters {
    in_flight: AtomicUsize,
    admitted: AtomicU64,
    retried: AtomicU64,
    refused_full: AtomicU64,
    timed_out: AtomicU64,
    failed: AtomicU64,
    established: AtomicU64,
}

/// One handshake in flight; leaving it frees the slot.
struct Slot(Arc<Counters>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::Relaxed);
    }
}

type Attempt = Result<Link, LinkError>;

/// The slave's listening endpoint. Dropping it stops admitting and closes the endpoint once
/// its links are gone.
pub struct Listener {
    endpoint: Endpoint,
    attempts: tokio::sync::Mutex<mpsc::Receiver<Attempt>>,
    counters: Arc<Counters>,
    admit_task: tokio::task::AbortHandle,
}

impl fmt::Debug for Listener {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Listener")
            .field("local_addr", &self.endpoint.local_addr().ok())
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

/// The slave's endpoint on `addr`, its stateless resets and its connection-ID check keyed by
/// secrets derived from its private key ([`TlsIdentity::derived_secret`]) rather than random
/// ones: the same after a restart, so when a crashed slave comes back it recognises the
/// master's packets on the dead connection as its own (quinn drops packets whose CID fails
/// the keyed check without a word) and answers them with a reset the master believes; the
/// master then reconnects at once (RFC 9000 §10.3) instead of after the idle timeout.
fn server_endpoint(
    server_config: quinn::ServerConfig,
    addr: SocketAddr,
    identity: &TlsIdentity,
) -> std::io::Result<Endpoint> {
    let socket = std::net::UdpSocket::bind(addr)?;
    let runtime = quinn::default_runtime()
        .ok_or_else(|| std::io::Error::other("no tokio runtime to run the QUIC endpoint on"))?;
    Endpoint::new(
        server_endpoint_config(identity),
        Some(server_config),
        socket,
        runtime,
    )
}

/// The slave's endpoint configuration: stateless resets and connection IDs keyed by secrets
/// derived from its private key (see [`server_endpoint`]); also used by the sans-IO driver
/// ([`sansio`](crate::sansio)).
pub(crate) fn server_endpoint_config(identity: &TlsIdentity) -> quinn::EndpointConfig {
    let secret = identity.derived_secret(b"quic stateless reset");
    let reset_key = ring::hmac::Key::new(ring::hmac::HMAC_SHA256, &secret);
    let cid_secret = identity.derived_secret(b"quic connection id");
    let cid_key = u64::from_le_bytes(cid_secret[..8].try_into().expect("8 of 32 bytes"));
    let mut endpoint_config = quinn::EndpointConfig::new(Arc::new(reset_key));
    endpoint_config.cid_generator(move || {
        Box::new(quinn_proto::HashedConnectionIdGenerator::from_key(cid_key))
            as Box<dyn quinn::ConnectionIdGenerator>
    });
    endpoint_config
}

/// The slave's way in: [`Link::listen`], here beside the listener it makes.
impl Link {
    /// Listens for a master on `addr` (the slave), with [`LinkConfig::default`]. Must be
    /// called within a tokio runtime.
    pub fn listen(addr: SocketAddr, identity: &TlsIdentity) -> Result<Listener, LinkError> {
        Link::listen_with(addr, identity, &LinkConfig::default())
    }

    /// [`Link::listen`] with an explicit configuration.
    pub fn listen_with(
        addr: SocketAddr,
        identity: &TlsIdentity,
        config: &LinkConfig,
    ) -> Result<Listener, LinkError> {
        Listener::bind(addr, identity, config)
    }
}

impl Listener {
    /// Binds the slave's endpoint on `addr` and starts admitting masters. Must be called
    /// within a tokio runtime.
    pub(crate) fn bind(
        addr: SocketAddr,
        identity: &TlsIdentity,
        config: &LinkConfig,
    ) -> Result<Listener, LinkError> {
        if config.max_handshakes_in_flight == 0 {
            return Err(LinkError::Config {
                detail: "max_handshakes_in_flight is 0: no master could ever connect".into(),
            });
        }
        let server_config = config.server_config(identity)?;
        let endpoint = server_endpoint(server_config, addr, identity)
            .map_err(|source| LinkError::Bind { addr, source })?;
        info!(
            addr = %endpoint.local_addr().unwrap_or(addr),
            "slave listening (QUIC, ALPN teleop/1)"
        );
        let counters = Arc::new(Counters::default());
        let (tx, rx) = mpsc::channel(FAILURES_QUEUED);
        let admit_task = tokio::spawn(admit(
            endpoint.clone(),
            config.clone(),
            Arc::clone(&counters),
            tx,
        ))
        .abort_handle();
        Ok(Listener {
            endpoint,
            attempts: tokio::sync::Mutex::new(rx),
            counters,
            admit_task,
        })
    }

    /// The address actually bound (useful after binding port 0).
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.endpoint.local_addr()
    }

    /// The next master whose link is established (handshake — its certificate signed by the
    /// CA, for `clientAuth` — then the control-stream preface exchange), or the next failed
    /// attempt, whichever finishes first; handshakes run side by side (see the module doc).
    /// A failure is logged (a refused certificate with rustls' reason) and returned; the
    /// listener stays usable, so call `accept` again. Cancel-safe.
    pub async fn accept(&self) -> Result<Link, LinkError> {
        self.attempts
            .lock()
            .await
            .recv()
            .await
            .unwrap_or(Err(LinkError::EndpointClosed))
    }

    /// What the listener did with connection attempts so far.
    pub fn stats(&self) -> AcceptStats {
        let c = &self.counters;
        AcceptStats {
            in_flight: c.in_flight.load(Ordering::Relaxed),
            admitted: get(&c.admitted),
            retried: get(&c.retried),
            refused_full: get(&c.refused_full),
            timed_out: get(&c.timed_out),
            failed: get(&c.failed),
            established: get(&c.established),
        }
    }

    /// Stops listening and closes every connection of this endpoint.
    pub fn close(&self) {
        self.admit_task.abort();
        self.endpoint
            .close(CloseCode::Normal.into(), b"slave shutting down");
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        self.admit_task.abort();
    }
}

/// Takes every attempt off the endpoint and refuses, retries or admits it (module doc).
/// Ends when the endpoint closes.
async fn admit(
    endpoint: Endpoint,
    config: LinkConfig,
    counters: Arc<Counters>,
    attempts: mpsc::Sender<Attempt>,
) {
    while let Some(incoming) = endpoint.accept().await {
        let in_flight = counters.in_flight.load(Ordering::Relaxed);
        let peer = incoming.remote_address();
        if in_flight >= config.max_handshakes_in_flight {
            incoming.refuse();
            let n = bump(&counters.refused_full);
            if log_this_one(n) {
                warn!(%peer, in_flight, refused_so_far = n, "refused a connection attempt: too many handshakes in flight");
            }
            continue;
        }
        if in_flight >= config.validate_address_from && !incoming.remote_address_validated() {
            // Not validated implies may_retry (quinn), so this cannot fail; if it did, the
            // attempt is admitted instead.
            match incoming.retry() {
                Ok(()) => {
                    let n = bump(&counters.retried);
                    if log_this_one(n) {
                        info!(%peer, in_flight, retries_so_far = n, "under load: asked a client to validate its address (QUIC Retry)");
                    }
                }
                Err(e) => start(e.into_incoming(), &endpoint, &config, &counters, &attempts),
            }
            continue;
        }
        start(incoming, &endpoint, &config, &counters, &attempts);
    }
}

/// Admits `incoming`: its handshake in a task of its own, holding a slot.
fn start(
    incoming: Incoming,
    endpoint: &Endpoint,
    config: &LinkConfig,
    counters: &Arc<Counters>,
    attempts: &mpsc::Sender<Attempt>,
) {
    counters.in_flight.fetch_add(1, Ordering::Relaxed);
    bump(&counters.admitted);
    let slot = Slot(Arc::clone(counters));
    let timeout = config.accept_timeout;
    let attempts = attempts.clone();
    let endpoint = endpoint.clone();
    tokio::spawn(async move {
        let peer = incoming.remote_address();
        let result = handshake(incoming, endpoint, peer, timeout).await;
        let counters = Arc::clone(&slot.0);
        drop(slot);
        match result {
            Ok(link) => {
                bump(&counters.established);
                // Waits if the station is behind: an established link is never dropped.
                let _ = attempts.send(Ok(link)).await;
            }
            Err(e) => {
                bump(match e {
                    LinkError::HandshakeTimeout { .. } => &counters.timed_out,
                    _ => &counters.failed,
                });
                log_handshake_failure(Role::Slave, peer, &e);
                // Full: the station is behind on reading failures; they are counted.
                let _ = attempts.try_send(Err(e));
            }
        }
    });
}

/// One admitted attempt: the QUIC/TLS handshake, then the preface exchange, within `timeout`.
async fn handshake(
    incoming: Incoming,
    endpoint: Endpoint,
    peer: SocketAddr,
    timeout: Duration,
) -> Result<Link, LinkError> {
    let attempt = async {
        let conn = incoming
            .await
            .map_err(|source| LinkError::Handshake { peer, source })?;
        check_alpn(&conn)?;
        let (mut send, mut recv) = conn
            .accept_bi()
            .await
            .map_err(|source| LinkError::Handshake { peer, source })?;
        read_preface(&conn, &mut recv).await?;
        send.write_all(PREFACE)
            .await
            .map_err(|e| write_error(e, Some(peer)))?;
        Ok((conn, send, recv))
    };
    let (conn, send, recv) = tokio::time::timeout(timeout, attempt)
        .await
        .unwrap_or(Err(LinkError::HandshakeTimeout { peer, timeout }))?;
    Ok(Link::new(conn, endpoint, Role::Slave, send, recv))
}
