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
//!
//! Nothing that happens on the network ends the master (issue 11): a refused certificate, a
//! close — which, during the handshake, anyone on the path can forge — or the OS out of file
//! descriptors is logged, counted and retried with the backoff. Only what is wrong before
//! the first packet (the certificates, the server name, the address:
//! [`teleop_link::Connector::new`], in [`Master::open_network`](crate::master::Master)) stops
//! the station at start-up; and a master that never reached the slave in its whole run
//! exits non-zero at its end, with the last attempt's error.

use crate::exchange::HandshakeCounts;
use crate::session::every_link_count;
use crate::{serve_link, Exchange, SessionEnd, Shutdown};
use std::sync::Arc;
use std::time::Duration;
use teleop_link::{connect_with_retry, Backoff, BackoffConfig, Connector, LinkConfig, RetryLimit};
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
    /// The slave, our certificate, key and CA, checked before connecting.
    pub connector: Connector,
    /// Seed of the backoff's jitter.
    pub seed: u64,
}

/// Connects, serves, reconnects until the stop flag. An error only if the station stops
/// without ever having reached the slave (see the module doc). The connector's counts go
/// to the exchange as they change.
pub async fn run(
    target: Target,
    exchange: Arc<Exchange>,
    shutdown: Shutdown,
) -> anyhow::Result<()> {
    let connector = &target.connector;
    let publish = || {
        let stats = connector.stats();
        exchange.set_handshakes(HandshakeCounts {
            refused: stats.tls_refusals,
            retried: stats.failures,
            resource_errors: stats.resource_errors,
        });
    };
    let result = tokio::select! {
        r = connect_and_serve(&target, &exchange, shutdown) => r,
        never = every_link_count(publish) => match never {},
    };
    publish();
    result
}

async fn connect_and_serve(
    target: &Target,
    exchange: &Arc<Exchange>,
    shutdown: Shutdown,
) -> anyhow::Result<()> {
    let connector = &target.connector;
    let configured = LinkConfig::default().handshake_timeout;
    let mut handshake_timeout = configured;
    let backoff_config = BackoffConfig {
        max: BACKOFF_MAX,
        ..BackoffConfig::default()
    };
    let mut backoff = Backoff::new(backoff_config, target.seed);
    let mut session = 0u64;
    info!(addr = %connector.addr(), "connecting to the slave");
    loop {
        let attempt = connect_with_retry(
            connector,
            handshake_timeout,
            &mut backoff,
            RetryLimit::Attempts(u32::MAX),
        );
        let link = tokio::select! {
            r = attempt => r,
            () = shutdown.wait() => return stopped(connector, session),
        };
        // Only a configuration error (all checked by `Connector::new`) or 4 billion attempts.
        let link = link.map_err(|e| {
            anyhow::anyhow!("cannot connect to the slave at {}: {e}", connector.addr())
        })?;
        session += 1;
        let rtt = link.stats().rtt;
        handshake_timeout = retry_handshake_timeout(rtt, configured);
        info!(peer = %link.remote_address(), session, "connected to the slave");
        match serve_link(link, session, Arc::clone(exchange), shutdown.clone()).await {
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

/// The station is stopping while connecting: fine after a session; an error if it never
/// reached the slave, with what the attempts counted and the last one's error.
fn stopped(connector: &Connector, sessions: u64) -> anyhow::Result<()> {
    match connector.last_failure() {
        Some(last) if sessions == 0 => {
            let stats = connector.stats();
            anyhow::bail!(
                "never reached the slave at {}: {} attempt(s), {} refused by TLS, {} out of a \
                 resource; the last: {last}",
                connector.addr(),
                stats.attempts,
                stats.tls_refusals,
                stats.resource_errors
            )
        }
        _ => Ok(()),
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
