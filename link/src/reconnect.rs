//! Reconnecting: an exponential backoff with seeded jitter, and a bounded connect-with-retry
//! helper for the master (the reconnect loop itself lives in the master station).
//!
//! Defaults: the first retry after ≈ 50 ms (a slave restarting on the same host is back
//! within a few hundred ms), doubling to a 2 s ceiling (a slave down for minutes is probed
//! every 2 s, a negligible load), each delay shortened by up to 25 % at random so that retries
//! do not fall into lockstep with anything periodic. The jitter comes from a seed, so a lab
//! run or a test replays exactly.

use crate::connector::Connector;
use crate::datagrams::log_this_one;
use crate::endpoint::{Link, LinkError};
use std::time::Duration;
use tracing::{info, warn};

/// The shape of a [`Backoff`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackoffConfig {
    /// The first delay before jitter: default 50 ms.
    pub initial: Duration,
    /// The ceiling before jitter: default 2 s.
    pub max: Duration,
    /// Growth factor per attempt: default 2.
    pub multiplier: u32,
    /// Fraction of each delay that is random, in [0, 1]: the delay is drawn uniformly from
    /// `[d × (1 − jitter), d]`. Default 0.25.
    pub jitter: f64,
}

impl Default for BackoffConfig {
    fn default() -> Self {
        BackoffConfig {
            initial: Duration::from_millis(50),
            max: Duration::from_secs(2),
            multiplier: 2,
            jitter: 0.25,
        }
    }
}

/// Exponential backoff with seeded jitter. Call [`Backoff::next_delay`] after each failure
/// and [`Backoff::reset`] after a success.
#[derive(Debug, Clone)]
pub struct Backoff {
    config: BackoffConfig,
    next: Duration,
    rng: u64,
    failures: u32,
}

impl Backoff {
    /// A backoff at its first delay, its jitter drawn from `seed`.
    pub fn new(config: BackoffConfig, seed: u64) -> Self {
        Backoff {
            next: config.initial.min(config.max),
            config,
            rng: seed,
            failures: 0,
        }
    }

    /// The delay to wait before the next attempt; the un-jittered delay then grows by the
    /// multiplier, up to the ceiling.
    pub fn next_delay(&mut self) -> Duration {
        let base = self.next;
        self.next = base
            .saturating_mul(self.config.multiplier.max(1))
            .min(self.config.max);
        self.failures = self.failures.saturating_add(1);
        let jitter = self.config.jitter.clamp(0.0, 1.0);
        // 53 random bits → a uniform fraction in [0, 1).
        let u = (splitmix64(&mut self.rng) >> 11) as f64 / (1u64 << 53) as f64;
        base.mul_f64(1.0 - jitter * u)
    }

    /// Back to the first delay (the connection succeeded). The jitter sequence continues.
    pub fn reset(&mut self) {
        self.next = self.config.initial.min(self.config.max);
        self.failures = 0;
    }

    /// Failures since the last reset (calls to [`Backoff::next_delay`]).
    pub fn failures(&self) -> u32 {
        self.failures
    }
}

/// SplitMix64: a tiny, well-mixed, seedable generator; plenty for jitter.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// When [`connect_with_retry`] gives up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RetryLimit {
    /// After this many attempts in all (at least 1).
    Attempts(u32),
    /// When the next attempt would start later than this long after the first. An attempt
    /// in flight is not cut short, so the total may exceed it by one handshake timeout.
    Within(Duration),
}

/// [`connect_with_retry`] gave up.
#[derive(Debug, thiserror::Error)]
#[error("gave up connecting after {attempts} attempt(s): {last}")]
pub struct RetryError {
    /// Attempts made.
    pub attempts: u32,
    /// The last attempt's error.
    #[source]
    pub last: LinkError,
}

/// Connects with [`Connector::connect`] (each attempt bounded by `handshake_timeout`),
/// retrying every transient failure ([`LinkError::is_transient`]: all but configuration
/// errors, a TLS refusal and the OS running out of descriptors included) after the
/// backoff's delays, until `limit`. On success the backoff is reset.
pub async fn connect_with_retry(
    connector: &Connector,
    handshake_timeout: Duration,
    backoff: &mut Backoff,
    limit: RetryLimit,
) -> Result<Link, RetryError> {
    let start = tokio::time::Instant::now();
    let addr = connector.addr();
    let mut attempts = 0u32;
    loop {
        attempts += 1;
        let error = match connector.connect(handshake_timeout).await {
            Ok(link) => {
                backoff.reset();
                return Ok(link);
            }
            Err(e) => e,
        };
        let delay = backoff.next_delay();
        let give_up = !error.is_transient()
            || match limit {
                RetryLimit::Attempts(max) => attempts >= max,
                RetryLimit::Within(budget) => start.elapsed() + delay > budget,
            };
        if give_up {
            return Err(RetryError {
                attempts,
                last: error,
            });
        }
        let delay_ms = delay.as_millis() as u64;
        let stats = connector.stats();
        if error.is_resource_exhaustion() {
            let resource_errors = stats.resource_errors;
            warn!(%addr, attempt = attempts, delay_ms, resource_errors, "the OS is out of a resource, retrying: {error}");
        } else if error.is_tls_refusal() {
            let tls_refusals = stats.tls_refusals;
            if log_this_one(tls_refusals) {
                warn!(
                    %addr, attempt = attempts, delay_ms, tls_refusals,
                    "TLS refused, retrying (check that both stations' certificates come from the \
                     same keygen, are valid now and carry their role's purpose; a forged close \
                     reads the same): {error}"
                );
            }
        } else {
            info!(%addr, attempt = attempts, delay_ms, "connect failed, retrying: {error}");
        }
        tokio::time::sleep(delay).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_double_to_the_ceiling_with_bounded_jitter_and_reset() {
        let mut b = Backoff::new(BackoffConfig::default(), 42);
        let bases_ms = [50u64, 100, 200, 400, 800, 1600, 2000, 2000, 2000];
        for &base in &bases_ms {
            let d = b.next_delay();
            let base = Duration::from_millis(base);
            assert!(d <= base && d >= base.mul_f64(0.75), "{d:?} vs {base:?}");
        }
        assert_eq!(b.failures(), bases_ms.len() as u32);
        b.reset();
        assert_eq!(b.failures(), 0);
        let d = b.next_delay();
        assert!(d <= Duration::from_millis(50) && d >= Duration::from_micros(37_500));
    }

    #[test]
    fn jitter_is_seeded() {
        let run = |seed| {
            let mut b = Backoff::new(BackoffConfig::default(), seed);
            (0..8).map(|_| b.next_delay()).collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
        let exact = BackoffConfig {
            jitter: 0.0,
            ..BackoffConfig::default()
        };
        let mut b = Backoff::new(exact, 9);
        let ms: Vec<u128> = (0..7).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [50, 100, 200, 400, 800, 1600, 2000]);
    }
}
