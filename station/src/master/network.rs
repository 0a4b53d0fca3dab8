//! The master's network side: connect to the slave with a backoff, serve the link until it
//! ends, and connect again — each connection a new session.
//!
//! Getting back quickly after a slave crash (issue 6: within 1 s of the slave being back)
//! takes three things: the restarted slave resets the dead connection at the first packet
//! it gets (its stateless-reset key is derived from its private key, so the master believes
//! the reset — `teleop_wire::link`); the backoff between attempts stays at most
//! [`BACKOFF_MAX`]; and once the path's RTT is known, an attempt that hears nothing is
//! given up after [`RETRY_HANDSHAKE_RTTS`] round trips (at least [`RETRY_HANDSHAKE_MIN`])
//! rather than the first attempt's 5 s, so a slave that comes back after the idle timeout
//! is found by the next attempt, not the one after a long wait.

use crate::{serve_link, Exchange, SessionEnd, Shutdown};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use teleop_link::{
    connect_with_retry, Backoff, BackoffConfig, LinkConfig, RetryLimit, TlsIdentity,
};
use tracing::{info, warn};

/// The backoff's ceiling between connection attempts.
pub const BACKOFF_MAX: Duration = Duration::from_millis(500);
/// A retry's handshake bound, in round trips of the last session's path.
pub const RETRY_HANDSHAKE_RTTS: u32 = 8;
/// The least handshake bound of a retry.
pub const RETRY_HANDSHAKE_MIN: Duration = Duration::from_millis(1000);

/// The handshake bound of an attempt after a session whose path had `rtt`: a few round
/// trips, never less than [`RETRY_HANDSHAKE_MIN`] nor more than the configured bound.
pub fn retry_handshake_timeout(rtt: Duration, configured: Duration) -> Duration {
    (rtt * RETRY_HANDSHAKE_RTTS)
        .max(RETRY_HANDSHAKE_MIN)
        .min(configured)
}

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
    let first = LinkConfig::default();
    let mut config = first.clone();
    let backoff_config = BackoffConfig {
        max: BACKOFF_MAX,
        ..BackoffConfig::default()
    };
    let mut backoff = Backoff::new(backoff_config, target.seed);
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
        let rtt = link.stats().rtt;
        config.handshake_timeout = retry_handshake_timeout(rtt, first.handshake_timeout);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_retry_waits_a_few_round_trips_within_bounds() {
        let five = Duration::from_secs(5);
        assert_eq!(
            retry_handshake_timeout(Duration::from_millis(1), five),
            RETRY_HANDSHAKE_MIN
        );
        assert_eq!(
            retry_handshake_timeout(Duration::from_millis(300), five),
            Duration::from_millis(2400)
        );
        assert_eq!(retry_handshake_timeout(Duration::from_secs(2), five), five);
    }
}
