//! The impairment model of one direction: packets in, impaired packets out, time passed in.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::{LinkConfig, MAX_DELAY_MS};
use crate::error::ConfigError;
use crate::jitter::JitterProcess;
use crate::loss::LossProcess;
use crate::payload::Payload;
use crate::queue::ReleaseQueue;
use crate::rng::{stream_rng, Stream};
use crate::stats::Stats;

/// One direction of an impaired path: a deterministic, seeded, sans-IO model.
///
/// Time is `u64` **microseconds since an epoch the caller chooses** (e.g. the session start);
/// the model never reads a clock. Times passed in should not go backwards; if they do, nothing
/// panics, and a packet is still never released before the time it was handed in.
///
/// Call order, as quinn-proto's:
/// 1. [`handle_packet(now, p)`](Netem::handle_packet) for each packet entering the path;
/// 2. [`poll_transmit(now)`](Netem::poll_transmit) until it returns `None`: packets whose
///    release time is ≤ `now`, in release order;
/// 3. [`poll_timeout()`](Netem::poll_timeout): when to call `poll_transmit` next (`None`: the
///    path is empty). Wake at that time, or earlier on a new packet.
///
/// [`set_config`](Netem::set_config) changes the impairment live; [`stats`](Netem::stats)
/// reads the counters. See [`LinkConfig`] for what each impairment does, and in which order.
///
/// Given the same seed, config and calls, the model releases the same packets at the same
/// times, on every platform.
#[derive(Debug, Clone)]
pub struct Netem<T> {
    config: LinkConfig,
    config_since_us: u64,
    jitter: JitterProcess,
    loss: LossProcess,
    duplicate_rng: ChaCha8Rng,
    reorder_rng: ChaCha8Rng,
    queue: ReleaseQueue<T>,
    /// When the link finishes serialising the last accepted packet, µs (fractional, so that
    /// the rate is exact over many packets).
    link_free_us: f64,
    /// Release time of the last in-order (not reordered) packet, µs: the FIFO hold.
    last_release_us: u64,
    stats: Stats,
}

impl<T: Payload> Netem<T> {
    /// A model of one direction with `config`, its randomness drawn from `seed` alone.
    pub fn new(config: LinkConfig, seed: u64) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            config_since_us: 0,
            jitter: JitterProcess::new(stream_rng(seed, Stream::Jitter)),
            loss: LossProcess::new(stream_rng(seed, Stream::Loss)),
            duplicate_rng: stream_rng(seed, Stream::Duplicate),
            reorder_rng: stream_rng(seed, Stream::Reorder),
            queue: ReleaseQueue::new(),
            link_free_us: 0.0,
            last_release_us: 0,
            stats: Stats::default(),
        })
    }

    /// A packet enters the path at `now_us`: it is lost, or scheduled (once, or twice if
    /// duplicated; each copy may still be dropped by the queue limit).
    ///
    /// Draws are fixed per packet (each impairment on its own stream; the jitter, reorder and
    /// duplicate draws are made even for a lost packet), so with the same seed, changing one
    /// impairment leaves the others' draws in step; only a duplicate takes one extra jitter
    /// and reorder draw.
    pub fn handle_packet(&mut self, now_us: u64, payload: T) {
        self.stats.received += 1;
        let draws = self.draw_copy();
        let u_dup: f64 = self.duplicate_rng.random();
        if self.loss.is_lost(&self.config.loss) {
            self.stats.dropped_loss += 1;
            return;
        }
        if u_dup < self.config.duplicate_probability {
            self.stats.duplicated += 1;
            let copy = payload.clone();
            self.schedule(now_us, payload, draws);
            let copy_draws = self.draw_copy();
            self.schedule(now_us, copy, copy_draws);
        } else {
            self.schedule(now_us, payload, draws);
        }
    }

    /// The next packet due at or before `now_us`, in release order (ties: arrival order).
    pub fn poll_transmit(&mut self, now_us: u64) -> Option<T> {
        let (_, payload) = self.queue.pop_due(now_us)?;
        self.stats.delivered += 1;
        Some(payload)
    }

    /// The earliest release time of a held packet, µs; `None` when the path is empty.
    pub fn poll_timeout(&self) -> Option<u64> {
        self.queue.next_at()
    }

    /// Change the impairment from `now_us` on.
    ///
    /// Packets already held keep their release times; packets handed in from now on use
    /// `config`. The state carries over: the link finishes serialising what it accepted, the
    /// FIFO hold still applies (so lowering the delay makes new packets wait behind old ones
    /// rather than overtake them), and the jitter correlation and Gilbert-Elliott state
    /// continue. A lower `queue_limit_packets` drops only new arrivals. On error the old
    /// config stays.
    pub fn set_config(&mut self, now_us: u64, config: LinkConfig) -> Result<(), ConfigError> {
        config.validate()?;
        self.config = config;
        self.config_since_us = now_us;
        Ok(())
    }

    /// The config in force.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    /// When the config in force was set by [`set_config`](Netem::set_config), µs (0 if it is
    /// the one given to [`new`](Netem::new)).
    pub fn config_since(&self) -> u64 {
        self.config_since_us
    }

    /// The counters so far.
    pub fn stats(&self) -> Stats {
        let stats = Stats {
            in_queue: self.queue.len() as u64,
            ..self.stats
        };
        debug_assert!(stats.is_balanced(), "{stats:?}");
        stats
    }

    /// The random draws one copy needs: reorder choice and jitter.
    fn draw_copy(&mut self) -> CopyDraws {
        let cfg = &self.config;
        CopyDraws {
            u_reorder: self.reorder_rng.random(),
            jitter_ms: self.jitter.sample_ms(
                cfg.jitter_ms,
                cfg.jitter_distribution,
                cfg.jitter_correlation,
            ),
        }
    }

    /// Queue limit, serialisation, delay, jitter and order for one copy.
    fn schedule(&mut self, now_us: u64, payload: T, draws: CopyDraws) {
        let cfg = &self.config;
        if self.queue.len() >= cfg.queue_limit_packets {
            self.stats.dropped_queue += 1;
            return;
        }

        // Serialisation: the copy waits for the link, then occupies it for L·8/rate.
        let start_us = self.link_free_us.max(now_us as f64);
        let serialise_us = cfg
            .rate_kbit
            .map_or(0.0, |kbit| payload.wire_len() as f64 * 8_000.0 / kbit);
        self.link_free_us = start_us + serialise_us;
        let sent_us = (self.link_free_us.round() as u64).max(now_us);

        let at_us = if draws.u_reorder < cfg.reorder_probability {
            // tc-like reorder: skip the delay, the jitter and the FIFO hold.
            self.stats.reordered += 1;
            sent_us
        } else {
            let delay_us =
                ((cfg.delay_ms + draws.jitter_ms).clamp(0.0, MAX_DELAY_MS) * 1000.0).round();
            let at = sent_us
                .saturating_add(delay_us as u64)
                .max(self.last_release_us);
            self.last_release_us = at;
            at
        };
        self.queue.push(at_us, payload);
    }
}

/// Random draws for one copy, made before the copy's fate is known.
#[derive(Debug, Clone, Copy)]
struct CopyDraws {
    u_reorder: f64,
    jitter_ms: f64,
}

#[cfg(test)]
mod proptests;
#[cfg(test)]
mod test_packet;
#[cfg(test)]
mod tests;
