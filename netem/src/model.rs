//! The impairment model of one direction: packets in, impaired packets out, time passed in.

use std::collections::VecDeque;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::bounds::MAX_DELAY_MS;
use crate::config::LinkConfig;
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
    /// The copies the link has not finished serialising, in link order: what a change of
    /// rate re-times ([`Netem::set_config`]).
    backlog: VecDeque<InLink>,
    /// The latest time handed to any call, µs.
    latest_us: u64,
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
            backlog: VecDeque::new(),
            latest_us: 0,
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
        self.see(now_us);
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
        self.latest_us = self.latest_us.max(now_us);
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
    /// Packets handed in from now on use `config`. Packets already on their way (serialised,
    /// propagating) keep their release times. Packets still waiting for the link, or being
    /// serialised, are re-serialised at the new rate from `now_us` (the one on the link keeps
    /// the fraction of its bits already sent) and keep the delay and jitter they drew: so
    /// lifting a rate limit releases a backlog at once, and no setting, once changed back,
    /// leaves packets held behind it. The rest of the state carries over: the FIFO hold still
    /// applies (so lowering the delay makes new packets wait behind old ones, at most
    /// [`MAX_DELAY_MS`] plus their serialisation, rather than overtake them), and the jitter
    /// correlation and Gilbert-Elliott state continue. A lower `queue_limit_packets` drops
    /// only new arrivals. On error the old config stays.
    ///
    /// A `now_us` earlier than the latest time already handed to the model counts as that
    /// latest time for the re-serialisation (what has left cannot be re-timed).
    pub fn set_config(&mut self, now_us: u64, config: LinkConfig) -> Result<(), ConfigError> {
        config.validate()?;
        let rate_changed = config.rate_kbit != self.config.rate_kbit;
        self.config = config;
        self.config_since_us = now_us;
        self.see(now_us);
        if rate_changed {
            self.reserialise();
        }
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
        let bits = payload.wire_len() as f64 * 8.0;
        let start_us = self.link_free_us.max(now_us as f64);
        self.link_free_us = start_us + serialise_us(cfg.rate_kbit, bits);
        let sent_us = (self.link_free_us.round() as u64).max(now_us);

        let hold_before_us = self.last_release_us;
        let (delay_us, at_us) = if draws.u_reorder < cfg.reorder_probability {
            // tc-like reorder: skip the delay, the jitter and the FIFO hold.
            self.stats.reordered += 1;
            (None, sent_us)
        } else {
            let delay_us =
                ((cfg.delay_ms + draws.jitter_ms).clamp(0.0, MAX_DELAY_MS) * 1000.0).round() as u64;
            let at = sent_us.saturating_add(delay_us).max(self.last_release_us);
            self.last_release_us = at;
            (Some(delay_us), at)
        };
        let seq = self.queue.push(at_us, payload);
        if sent_us > now_us {
            self.backlog.push_back(InLink {
                seq,
                arrival_us: now_us,
                bits,
                start_us,
                done_us: self.link_free_us,
                sent_us,
                delay_us,
                hold_before_us,
            });
        }
    }

    /// Time moves to `now_us` (never back): forget the copies the link has finished with.
    fn see(&mut self, now_us: u64) {
        self.latest_us = self.latest_us.max(now_us);
        while self
            .backlog
            .front()
            .is_some_and(|c| c.sent_us <= self.latest_us)
        {
            self.backlog.pop_front();
        }
    }

    /// Re-serialise the backlog at the rate now in force, from the latest time: the copy on
    /// the link keeps the share of its bits already sent, the others follow back to back
    /// (not before they arrived), each then takes the delay it drew, behind the FIFO hold.
    ///
    /// Every copy in the backlog is still held: it is sent after the latest time, and
    /// released no earlier than sent.
    fn reserialise(&mut self) {
        let Some(first) = self.backlog.front() else {
            return;
        };
        let now = self.latest_us as f64;
        let rate = self.config.rate_kbit;
        let mut hold_us = first.hold_before_us;
        let mut link_free_us = now;
        let mut new_times = Vec::with_capacity(self.backlog.len());
        for c in &mut self.backlog {
            if c.start_us < now && c.done_us > c.start_us {
                // On the link now: what is left of it.
                c.bits *= (c.done_us - now) / (c.done_us - c.start_us);
            }
            c.start_us = link_free_us.max(c.arrival_us as f64);
            c.done_us = c.start_us + serialise_us(rate, c.bits);
            c.sent_us = (c.done_us.round() as u64).max(c.arrival_us);
            // The FIFO hold before this copy, as re-timed now: a later re-serialisation
            // starts from it (the copy's own recorded hold predates this one).
            c.hold_before_us = hold_us;
            let at_us = match c.delay_us {
                None => c.sent_us,
                Some(delay_us) => {
                    hold_us = c.sent_us.saturating_add(delay_us).max(hold_us);
                    hold_us
                }
            };
            new_times.push((c.seq, at_us));
            link_free_us = c.done_us;
        }
        self.link_free_us = link_free_us;
        self.last_release_us = hold_us;
        self.queue.retime(&new_times);
        let latest = self.latest_us;
        self.see(latest);
    }
}

/// How long `bits` occupy a link of `rate_kbit` (none: unlimited), µs.
fn serialise_us(rate_kbit: Option<f64>, bits: f64) -> f64 {
    rate_kbit.map_or(0.0, |kbit| bits * 1_000.0 / kbit)
}

/// A copy the link has not finished serialising (sent after the latest time seen): what
/// [`Netem::set_config`] needs to re-time it when the rate changes.
#[derive(Debug, Clone, Copy)]
struct InLink {
    /// Its arrival order in the release queue.
    seq: u64,
    /// When it was handed in, µs.
    arrival_us: u64,
    /// What is left to serialise of it, bits.
    bits: f64,
    /// When the link starts and finishes serialising those bits, µs (fractional).
    start_us: f64,
    done_us: f64,
    /// When it has left the link, µs (`done_us` rounded, not before its arrival).
    sent_us: u64,
    /// The delay and jitter it drew, µs; `None`: it takes the reorder path.
    delay_us: Option<u64>,
    /// The FIFO hold before it: the release time of the previous in-order copy, µs.
    hold_before_us: u64,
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
