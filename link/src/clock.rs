//! The peer's clock offset and the round-trip time, from heartbeat [`ClockSample`]s.
//!
//! Each heartbeat exchange gives one NTP-style sample (see [`Heartbeat::clock_sample`]). A
//! sample's offset is wrong by at most half its round trip, and by about half the path's
//! asymmetry, which queueing (in netem, in the kernel, in a busy peer) adds to on some
//! samples and not others. So, like NTP's clock filter, the estimator keeps a window of recent
//! samples and trusts the one with the **smallest round trip**: it spent the least time in
//! queues and its offset bound is the tightest. The median round trip of the window is
//! reported too, as the typical RTT (robust to single outliers either way).
//!
//! [`Heartbeat::clock_sample`]: teleop_wire::Heartbeat::clock_sample

use std::collections::VecDeque;
use teleop_wire::message::ClockSample;

/// Default window: the last 16 samples. At a heartbeat every 100 ms that is 1.6 s: long
/// enough to contain an unqueued exchange, short enough that clock drift (≈ 50 ppm between
/// two crystals, i.e. 80 µs over the window) stays below loopback RTTs.
pub const DEFAULT_WINDOW: usize = 16;

/// What the estimator currently believes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockEstimate {
    /// The peer's clock minus the local clock, µs, from the minimum-RTT sample: a peer time
    /// t corresponds to local time t − `offset_us`.
    pub offset_us: i64,
    /// The smallest round trip in the window, µs (the chosen sample's).
    pub rtt_us: u64,
    /// The median round trip in the window, µs (the upper median for an even count).
    pub median_rtt_us: u64,
    /// Half of `rtt_us`: the offset is within this many µs of the truth, whatever the
    /// path's asymmetry.
    pub error_bound_us: u64,
    /// Samples in the window.
    pub samples: usize,
}

impl ClockEstimate {
    /// A peer timestamp (µs, peer's clock) on the local clock, µs. Negative when the peer
    /// time predates the local clock's zero.
    pub fn peer_to_local_us(&self, peer_us: u64) -> i64 {
        i64::try_from(i128::from(peer_us) - i128::from(self.offset_us)).unwrap_or(i64::MAX)
    }
}

/// A sliding window of [`ClockSample`]s with a minimum-RTT filter.
#[derive(Debug, Clone)]
pub struct ClockEstimator {
    window: VecDeque<ClockSample>,
    capacity: usize,
}

impl Default for ClockEstimator {
    /// A window of [`DEFAULT_WINDOW`] samples.
    fn default() -> Self {
        ClockEstimator::new(DEFAULT_WINDOW)
    }
}

impl ClockEstimator {
    /// An estimator over the last `window` samples (at least 1).
    pub fn new(window: usize) -> Self {
        let capacity = window.max(1);
        ClockEstimator {
            window: VecDeque::with_capacity(capacity),
            capacity,
        }
    }

    /// Adds a sample, forgetting the oldest once the window is full.
    pub fn push(&mut self, sample: ClockSample) {
        if self.window.len() == self.capacity {
            self.window.pop_front();
        }
        self.window.push_back(sample);
    }

    /// The current estimate; `None` before the first sample.
    pub fn estimate(&self) -> Option<ClockEstimate> {
        // The minimum RTT; among equal RTTs the newest sample, which has drifted least.
        let best = self
            .window
            .iter()
            .enumerate()
            .min_by_key(|(i, s)| (s.rtt_us, std::cmp::Reverse(*i)))?
            .1;
        let mut rtts: Vec<u64> = self.window.iter().map(|s| s.rtt_us).collect();
        rtts.sort_unstable();
        Some(ClockEstimate {
            offset_us: best.offset_us,
            rtt_us: best.rtt_us,
            median_rtt_us: rtts[rtts.len() / 2],
            error_bound_us: best.rtt_us / 2,
            samples: self.window.len(),
        })
    }

    /// The estimated offset (peer − local), µs; `None` before the first sample.
    pub fn offset_us(&self) -> Option<i64> {
        self.estimate().map(|e| e.offset_us)
    }

    /// The minimum round trip in the window, µs; `None` before the first sample.
    pub fn rtt_us(&self) -> Option<u64> {
        self.estimate().map(|e| e.rtt_us)
    }

    /// Forgets every sample (a new session, or a peer restart).
    pub fn reset(&mut self) {
        self.window.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_wire::message::{Heartbeat, HeartbeatEcho};

    /// A deterministic pseudo-random sequence (SplitMix64).
    fn rng(seed: &mut u64) -> u64 {
        *seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    #[test]
    fn converges_on_a_synthetic_offset_despite_queueing() {
        // Peer clock = local + 123_456 µs. Base one-way delay 500 µs; each direction adds
        // independent queueing of 0–20 ms, so single samples are off by up to ±10 ms.
        const OFFSET: i64 = 123_456;
        let mut seed = 7;
        let mut est = ClockEstimator::default();
        let mut t1 = 1_000_000u64; // local clock
        let mut worst_single = 0i64;
        for _ in 0..200 {
            let up = 500 + rng(&mut seed) % 20_000;
            let down = 500 + rng(&mut seed) % 20_000;
            let hold = 1_000;
            let t2 = (t1 + up).wrapping_add_signed(OFFSET); // peer clock
            let t3 = t2 + hold;
            let t4 = t1 + up + hold + down; // local clock
            let hb = Heartbeat {
                t_send_us: t3,
                echo: Some(HeartbeatEcho {
                    t_echo_us: t1,
                    t_recv_us: t2,
                }),
            };
            let sample = hb.clock_sample(t4).unwrap();
            worst_single = worst_single.max((sample.offset_us - OFFSET).abs());
            est.push(sample);
            t1 += 100_000;
        }
        let e = est.estimate().unwrap();
        assert_eq!(e.samples, DEFAULT_WINDOW);
        let error = (e.offset_us - OFFSET).abs();
        assert!(
            worst_single > 5_000,
            "the test must be hard: {worst_single}"
        );
        assert!(
            error <= i64::try_from(e.error_bound_us).unwrap(),
            "error {error} µs beyond bound {} µs",
            e.error_bound_us
        );
        assert!(error < 2_500, "filtered error {error} µs");
        assert!(e.rtt_us <= e.median_rtt_us);
        assert_eq!(e.peer_to_local_us(200_000), 200_000 - e.offset_us);
    }

    #[test]
    fn the_window_forgets_old_samples() {
        let mut est = ClockEstimator::new(3);
        assert_eq!(est.estimate(), None);
        let s = |rtt_us, offset_us| ClockSample { rtt_us, offset_us };
        est.push(s(100, 1)); // best, until it leaves the window
        est.push(s(900, 2));
        est.push(s(500, 3));
        assert_eq!((est.offset_us(), est.rtt_us()), (Some(1), Some(100)));
        est.push(s(700, 4));
        assert_eq!((est.offset_us(), est.rtt_us()), (Some(3), Some(500)));
        assert_eq!(est.estimate().unwrap().median_rtt_us, 700);
        // Equal RTTs: the newest wins.
        est.push(s(500, 5));
        assert_eq!(est.offset_us(), Some(5));
        est.reset();
        assert_eq!(est.estimate(), None);
    }
}
