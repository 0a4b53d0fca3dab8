//! The master's side of connecting: a [`Connector`] checks everything it can before the first
//! packet, then makes attempts — all from one QUIC endpoint — and counts how they end.
//!
//! - What is wrong *before* connecting (the TLS identity, its role's extended key usage, the
//!   server name, the address) is an error of [`Connector::new`]: a configuration error,
//!   which ends a station at start-up.
//! - What goes wrong *in* an attempt is a reason to try again ([`LinkError::is_transient`]):
//!   a timeout, a lost or refused connection, and also a TLS refusal — the close that says
//!   so is not authenticated (an on-path host can forge an Initial CONNECTION_CLOSE with
//!   any code), and an operator may fix the certificates meanwhile.
//! - The endpoint (one UDP socket) is bound at the first attempt and kept for the next ones,
//!   so a reconnect needs no new file descriptor; if binding fails — `EMFILE`, `ENOBUFS` — the
//!   attempt fails transiently and the next one binds again
//!   ([`LinkError::is_resource_exhaustion`], counted in [`ConnectStats::resource_errors`]).

use crate::control_stream::PREFACE;
use crate::endpoint::{
    bump, check_alpn, get, log_handshake_failure, read_preface, write_error, Link, LinkConfig,
    LinkError,
};
use crate::tls::TlsIdentity;
use quinn::Endpoint;
use rustls::pki_types::ServerName;
use std::fmt;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::atomic::AtomicU64;
use std::sync::Mutex;
use std::time::Duration;
use teleop_wire::message::Role;

/// How a [`Connector`]'s attempts ended, since it was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ConnectStats {
    /// Attempts made.
    pub attempts: u64,
    /// Links established.
    pub established: u64,
    /// Attempts that failed (each is retried by a station).
    pub failures: u64,
    /// Of those, TLS refusals (either side's, or a forged close that claims one).
    pub tls_refusals: u64,
    /// Of those, the OS out of a resource (`EMFILE`, `ENFILE`, `ENOBUFS`, `ENOMEM`).
    pub resource_errors: u64,
}

#[derive(Debug, Default)]
struct Counters {
    attempts: AtomicU64,
    established: AtomicU64,
    failures: AtomicU64,
    tls_refusals: AtomicU64,
    resource_errors: AtomicU64,
}

/// Connects the master to one slave, as often as asked. Cheap to keep; share it by reference.
pub struct Connector {
    addr: SocketAddr,
    server_name: String,
    client_config: quinn::ClientConfig,
    endpoint: Mutex<Option<Endpoint>>,
    counters: Counters,
    last_failure: Mutex<Option<String>>,
}

impl fmt::Debug for Connector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Connector")
            .field("addr", &self.addr)
            .field("server_name", &self.server_name)
            .field("stats", &self.stats())
            .finish_non_exhaustive()
    }
}

/// The master's one-off way in: [`Link::connect`], a connector used once.
impl Link {
    /// Connects to the slave at `addr` (the master), with [`LinkConfig::default`]; the slave's
    /// certificate must carry `server_name` (`slave`, `localhost`, an IP address or a SAN
    /// given to keygen). Returns once the slave has accepted the master's certificate.
    pub async fn connect(
        addr: SocketAddr,
        identity: &TlsIdentity,
        server_name: &str,
    ) -> Result<Link, LinkError> {
        Link::connect_with(addr, identity, server_name, &LinkConfig::default()).await
    }

    /// [`Link::connect`] with an explicit configuration.
    pub async fn connect_with(
        addr: SocketAddr,
        identity: &TlsIdentity,
        server_name: &str,
        config: &LinkConfig,
    ) -> Result<Link, LinkError> {
        Connector::new(addr, identity, server_name, config)?
            .connect(config.handshake_timeout)
            .await
    }
}

impl Connector {
    /// A connector to the slave at `addr`, whose certificate must carry `server_name`, as
    /// `identity`, with `config`'s transport settings. Fails — before any packet — on what
    /// retrying cannot fix: the identity (its TLS configuration, its `clientAuth` purpose),
    /// a server name that is neither a DNS name nor an IP address, an address without a port
    /// or host.
    pub fn new(
        addr: SocketAddr,
        identity: &TlsIdentity,
        server_name: &str,
        config: &LinkConfig,
    ) -> Result<Connector, LinkError> {
        let client_config = config.client_config(identity)?;
        if addr.port() == 0 || addr.ip().is_unspecified() {
            return Err(LinkError::Config {
                detail: format!("cannot connect to {addr}: expected a slave's host and port"),
            });
        }
        if ServerName::try_from(server_name).is_err() {
            return Err(LinkError::Config {
                detail: format!(
                    "server name {server_name:?}: expected a DNS name or an IP address \
                     (one of the slave certificate's names)"
                ),
            });
        }
        Ok(Connector {
            addr,
            server_name: server_name.to_owned(),
            client_config,
            endpoint: Mutex::new(None),
            counters: Counters::default(),
            last_failure: Mutex::new(None),
        })
    }

    /// The slave's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// One attempt: the QUIC/TLS handshake (the slave's certificate signed by the CA, for
    /// `serverAuth`, carrying the server name), then the control-stream preface exchange,
    /// within `handshake_timeout`. Returns once the slave has accepted the master's
    /// certificate. A failure is logged and counted.
    pub async fn connect(&self, handshake_timeout: Duration) -> Result<Link, LinkError> {
        bump(&self.counters.attempts);
        let result = self.attempt(handshake_timeout).await;
        let c = &self.counters;
        match &result {
            Ok(_) => {
                bump(&c.established);
            }
            Err(e) => {
                bump(&c.failures);
                if e.is_tls_refusal() {
                    bump(&c.tls_refusals);
                }
                if e.is_resource_exhaustion() {
                    bump(&c.resource_errors);
                }
                *lock(&self.last_failure) = Some(e.to_string());
            }
        }
        result
    }

    /// How the attempts ended so far.
    pub fn stats(&self) -> ConnectStats {
        let c = &self.counters;
        ConnectStats {
            attempts: get(&c.attempts),
            established: get(&c.established),
            failures: get(&c.failures),
            tls_refusals: get(&c.tls_refusals),
            resource_errors: get(&c.resource_errors),
        }
    }

    /// The last failed attempt's error, as text.
    pub fn last_failure(&self) -> Option<String> {
        lock(&self.last_failure).clone()
    }

    /// The endpoint, bound now if there is none yet (or the last one stopped).
    fn endpoint(&self) -> Result<Endpoint, LinkError> {
        let mut slot = lock(&self.endpoint);
        if let Some(endpoint) = &*slot {
            return Ok(endpoint.clone());
        }
        let bind: SocketAddr = if self.addr.is_ipv4() {
            (Ipv4Addr::UNSPECIFIED, 0).into()
        } else {
            (Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let endpoint =
            Endpoint::client(bind).map_err(|source| LinkError::Bind { addr: bind, source })?;
        *slot = Some(endpoint.clone());
        Ok(endpoint)
    }

    async fn attempt(&self, timeout: Duration) -> Result<Link, LinkError> {
        let addr = self.addr;
        let result = match self.endpoint() {
            Ok(endpoint) => {
                let handshake = async {
                    let connecting = endpoint
                        .connect_with(self.client_config.clone(), addr, &self.server_name)
                        .map_err(|source| LinkError::Connect {
                            peer: addr,
                            server_name: self.server_name.clone(),
                            source,
                        })?;
                    let conn = connecting
                        .await
                        .map_err(|source| LinkError::Handshake { peer: addr, source })?;
                    check_alpn(&conn)?;
                    let (mut send, mut recv) = conn
                        .open_bi()
                        .await
                        .map_err(|source| LinkError::Handshake { peer: addr, source })?;
                    send.write_all(PREFACE)
                        .await
                        .map_err(|e| write_error(e, Some(addr)))?;
                    read_preface(&conn, &mut recv).await?;
                    Ok(Link::new(conn, endpoint.clone(), Role::Master, send, recv))
                };
                tokio::time::timeout(timeout, handshake)
                    .await
                    .unwrap_or(Err(LinkError::HandshakeTimeout {
                        peer: addr,
                        timeout,
                    }))
            }
            Err(e) => Err(e),
        };
        if let Err(e) = &result {
            if matches!(
                e,
                LinkError::Connect {
                    source: quinn::ConnectError::EndpointStopping,
                    ..
                }
            ) {
                // Its driver is gone (a fatal socket error): bind a new one next time.
                *lock(&self.endpoint) = None;
            }
            log_handshake_failure(Role::Master, addr, e);
        }
        result
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}
