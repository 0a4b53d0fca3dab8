//! A bidirectional path: two independent directions with their own configs and seeds.

use serde::{Deserialize, Serialize};

use crate::config::LinkConfig;
use crate::error::ConfigError;
use crate::model::Netem;
use crate::payload::Payload;
use crate::rng::derive_seed;
use crate::stats::Stats;

/// Configs of both directions.
///
/// `down` is master → slave (position commands, wave variable u_m); `up` is slave → master
/// (forces, model parameters, wave variable v_s), as in docs/ARCHITECTURE.md#what-travels-per-mode
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PathConfig {
    /// Master → slave.
    pub down: LinkConfig,
    /// Slave → master.
    pub up: LinkConfig,
}

impl PathConfig {
    /// The same impairment in both directions (a `--delay-ms` applies to each, docs/ARCHITECTURE.md#units-and-conventions:
    /// the round trip is twice the one-way delay).
    pub fn symmetric(link: LinkConfig) -> Self {
        Self {
            down: link.clone(),
            up: link,
        }
    }
}

/// Both directions of a path. The fields are public: drive each direction as a [`Netem`].
///
/// The directions are independent: `down` draws from `derive_seed(seed, 0)`, `up` from
/// `derive_seed(seed, 1)`, so the same config in both directions still impairs them
/// differently.
#[derive(Debug, Clone)]
pub struct Path<T> {
    /// Master → slave.
    pub down: Netem<T>,
    /// Slave → master.
    pub up: Netem<T>,
}

impl<T: Payload> Path<T> {
    /// Both directions from one seed.
    pub fn new(config: PathConfig, seed: u64) -> Result<Self, ConfigError> {
        Ok(Self {
            down: Netem::new(config.down, derive_seed(seed, 0))?,
            up: Netem::new(config.up, derive_seed(seed, 1))?,
        })
    }

    /// The earlier of the two directions' next release times.
    pub fn poll_timeout(&self) -> Option<u64> {
        match (self.down.poll_timeout(), self.up.poll_timeout()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Change both directions from `now_us` on (see [`Netem::set_config`]). Validates both
    /// before changing either.
    pub fn set_config(&mut self, now_us: u64, config: PathConfig) -> Result<(), ConfigError> {
        config.down.validate()?;
        config.up.validate()?;
        self.down.set_config(now_us, config.down)?;
        self.up.set_config(now_us, config.up)
    }

    /// Counters of (down, up).
    pub fn stats(&self) -> (Stats, Stats) {
        (self.down.stats(), self.up.stats())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_independent_and_timeout_is_the_earlier() {
        let cfg = PathConfig {
            down: LinkConfig::with_delay_ms(10.0),
            up: LinkConfig::with_delay_ms(3.0),
        };
        let mut path: Path<Vec<u8>> = Path::new(cfg, 7).unwrap();
        path.down.handle_packet(0, vec![1]);
        path.up.handle_packet(0, vec![2]);
        assert_eq!(path.poll_timeout(), Some(3_000));
        assert_eq!(path.up.poll_transmit(3_000), Some(vec![2]));
        assert_eq!(path.down.poll_transmit(3_000), None);
        assert_eq!(path.poll_timeout(), Some(10_000));
        assert_eq!(path.down.poll_transmit(10_000), Some(vec![1]));
        assert_eq!(path.poll_timeout(), None);
        let (down, up) = path.stats();
        assert_eq!((down.delivered, up.delivered), (1, 1));
    }

    #[test]
    fn symmetric_config_still_draws_differently_per_direction() {
        let link = LinkConfig {
            delay_ms: 20.0,
            jitter_ms: 5.0,
            ..LinkConfig::default()
        };
        let mut path: Path<[u8; 1]> = Path::new(PathConfig::symmetric(link), 1).unwrap();
        for i in 0..50u8 {
            path.down.handle_packet(u64::from(i) * 100_000, [i]);
            path.up.handle_packet(u64::from(i) * 100_000, [i]);
        }
        let mut down_times = Vec::new();
        let mut up_times = Vec::new();
        for _ in 0..50 {
            let t = path.down.poll_timeout().unwrap();
            path.down.poll_transmit(t).unwrap();
            down_times.push(t);
            let t = path.up.poll_timeout().unwrap();
            path.up.poll_transmit(t).unwrap();
            up_times.push(t);
        }
        assert_ne!(down_times, up_times);
    }

    #[test]
    fn bad_config_changes_neither_direction() {
        let mut path: Path<Vec<u8>> = Path::new(PathConfig::default(), 0).unwrap();
        let bad = PathConfig {
            down: LinkConfig::with_delay_ms(5.0),
            up: LinkConfig::with_delay_ms(-5.0),
        };
        let err = path.set_config(1, bad).unwrap_err();
        assert_eq!(err.field(), "delay_ms");
        assert_eq!(path.down.config().delay_ms, 0.0);
    }
}
