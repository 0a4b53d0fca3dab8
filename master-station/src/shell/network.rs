//! The master's network side: connect to the slave with a backoff, serve the link until it
//! ends, and connect again — each connection a new session.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use teleop_protocol::link::{
    connect_with_retry, Backoff, BackoffConfig, LinkConfig, RetryLimit, TlsIdentity,
};
use teleop_runtime::{serve_link, Exchange, SessionEnd, Shutdown};
use tracing::{info, warn};

/// Where and as whom to connect.
pub struct Target {
    /// The slave's address.
    pub addr: SocketAddr,
    /// The name its certificate must carry.
    pub server_name: String,
    /// Our certificate, key and CA.
    pub identity: TlsIdentity,
    /// Seed of the backoff's jitter.
    pub seed: u64,
}

/// Connects, serves, reconnects until the stop flag; an error only for what retrying cannot
/// fix: a refused certificate (either way) or a local configuration error.
pub async fn run(
    target: Target,
    exchange: Arc<Exchange>,
    shutdown: Shutdown,
) -> anyhow::Result<()> {
    let config = LinkConfig::default();
    let mut backoff = Backoff::new(BackoffConfig::default(), target.seed);
    let mut session = 0u64;
    info!(addr = %target.addr, server_name = %target.server_name, "connecting to the slave");
    loop {
        let attempt = connect_with_retry(
            target.addr,
            &target.identity,
            &target.server_name,
            &config,
            &mut backoff,
            RetryLimit::Attempts(u32::MAX),
        );
        let link = tokio::select! {
            r = attempt => r,
            () = shutdown.wait() => return Ok(()),
        };
        let link = match link {
            Ok(link) => link,
            Err(e) if e.last.is_tls_refusal() => {
                anyhow::bail!(
                    "TLS refused between us and the slave at {} ({}): check that both \
                     stations' certificates come from the same keygen (--certs)",
                    target.addr,
                    e.last
                )
            }
            Err(e) => anyhow::bail!("cannot connect to the slave at {}: {e}", target.addr),
        };
        session += 1;
        info!(peer = %link.remote_address(), session, "connected to the slave");
        match serve_link(link, session, Arc::clone(&exchange), shutdown.clone()).await {
            SessionEnd::Stopped => return Ok(()),
            end => {
                warn!(session, "session ended: {end}; reconnecting");
                // A slave that just went away is usually back within a few hundred ms.
                let delay = backoff.next_delay().max(Duration::from_millis(50));
                tokio::select! {
                    () = tokio::time::sleep(delay) => {}
                    () = shutdown.wait() => return Ok(()),
                }
            }
        }
    }
}
