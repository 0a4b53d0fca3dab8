//! The control loop's side of the API: everything here is O(1) per tick or per message,
//! never awaits and never waits for a lock.
//!
//! Per tick the loop calls [`Publisher::tick`] (loop timing) and, for every envelope it
//! receives, [`Publisher::received`] (loss from sequence gaps, one-way latency); when
//! [`Publisher::due`] says so (100 Hz at most) it builds a [`Status`] and calls
//! [`Publisher::publish`], which appends the sample to the [`History`] and replaces the
//! latest [`Snapshot`] ([`Latest`]: a `try_lock`, readers hold the lock only to clone an
//! `Arc`; a snapshot a reader kept out goes in at the next tick).

use crate::history::{History, PERIOD_S};
use crate::latest::{Latest, Writer};
use crate::metrics::Histogram;
use crate::status::{LoopStatus, Role, Sample, Status};
use std::sync::Arc;
use teleop_wire::{WireCounters, PROTOCOL_VERSION};

/// Loop-period histogram bounds, s: fine around the master's 1 ms and the slave's 5 ms.
pub const PERIOD_BOUNDS_S: &[f64] = &[
    0.000_25, 0.000_5, 0.000_75, 0.000_9, 0.000_95, 0.000_99, 0.001_01, 0.001_05, 0.001_1,
    0.001_25, 0.001_5, 0.002, 0.004, 0.004_5, 0.004_9, 0.004_99, 0.005_01, 0.005_1, 0.005_5, 0.006,
    0.007_5, 0.01, 0.02,
];
/// RTT histogram bounds, s: 0.1 ms to 10 s (the README sweeps to 2 s one way, 4 s round
/// trip; a jittered or queued link goes further).
pub const RTT_BOUNDS_S: &[f64] = &[
    0.000_1, 0.000_25, 0.000_5, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0,
    3.0, 4.0, 5.0, 7.5, 10.0,
];
/// One-way latency histogram bounds, s.
pub const ONE_WAY_BOUNDS_S: &[f64] = RTT_BOUNDS_S;

/// The histograms `/metrics` exposes, accumulated since start by the loop, in seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Histograms {
    /// Loop wake-up periods, s.
    pub period_s: Histogram,
    /// Heartbeat round trips, s (master).
    pub rtt_s: Histogram,
    /// One-way latency of received envelopes (peer send time, corrected by the clock
    /// offset, to arrival), s (master: only it knows the offset).
    pub one_way_s: Histogram,
}

impl Default for Histograms {
    fn default() -> Self {
        Histograms {
            period_s: Histogram::new(PERIOD_BOUNDS_S),
            rtt_s: Histogram::new(RTT_BOUNDS_S),
            one_way_s: Histogram::new(ONE_WAY_BOUNDS_S),
        }
    }
}

/// What the loop last published.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The status (its `sample` is the newest sample).
    pub status: Status,
    /// The histograms.
    pub histograms: Histograms,
}

/// The HTTP side's view of the loop.
#[derive(Debug, Clone)]
pub struct Feed {
    /// The latest snapshot.
    pub snapshots: Arc<Latest<Snapshot>>,
    /// The history ring.
    pub history: Arc<History>,
    /// Which station.
    pub role: Role,
}

impl Feed {
    /// The latest snapshot (the lock is held only to clone the `Arc`).
    pub fn latest(&self) -> Arc<Snapshot> {
        self.snapshots.get()
    }

    /// Whether the loop stopped publishing (its publisher is gone).
    pub fn is_closed(&self) -> bool {
        self.snapshots.is_closed()
    }
}

/// Wake-up periods over one-second windows: median, 99th percentile and rate.
#[derive(Debug, Clone)]
struct PeriodMeter {
    /// 1 µs bins; the last holds everything longer.
    bins: Vec<u32>,
    window_start_us: Option<u64>,
    last_wake_us: Option<u64>,
    ticks: u64,
    overruns: u64,
    shown: LoopStatus,
}

/// The window the loop's p50/p99/rate cover, µs.
const WINDOW_US: u64 = 1_000_000;

impl PeriodMeter {
    fn new(nominal_rate_hz: f64) -> Self {
        let nominal_us = (1e6 / nominal_rate_hz).round().max(1.0) as usize;
        PeriodMeter {
            bins: vec![0; (nominal_us * 4).clamp(1_000, 40_000)],
            window_start_us: None,
            last_wake_us: None,
            ticks: 0,
            overruns: 0,
            shown: LoopStatus {
                rate_hz: nominal_rate_hz,
                period_p50_us: None,
                period_p99_us: None,
                overruns: 0,
            },
        }
    }

    /// Returns the period, µs, when there was a previous wake-up.
    fn tick(&mut self, wake_us: u64, skipped: u64) -> Option<u64> {
        self.overruns += skipped;
        self.shown.overruns = self.overruns;
        let start = *self.window_start_us.get_or_insert(wake_us);
        let period = self.last_wake_us.map(|last| wake_us.saturating_sub(last));
        self.last_wake_us = Some(wake_us);
        if let Some(p) = period {
            let bin = usize::try_from(p)
                .unwrap_or(usize::MAX)
                .min(self.bins.len() - 1);
            self.bins[bin] += 1;
            self.ticks += 1;
        }
        let span = wake_us.saturating_sub(start);
        if span >= WINDOW_US && self.ticks > 0 {
            self.shown.rate_hz = self.ticks as f64 / (span as f64 * 1e-6);
            self.shown.period_p50_us = Some(self.percentile(50));
            self.shown.period_p99_us = Some(self.percentile(99));
            self.bins.iter_mut().for_each(|b| *b = 0);
            self.ticks = 0;
            self.window_start_us = Some(wake_us);
        }
        period
    }

    fn percentile(&self, p: u64) -> f64 {
        let needed = (self.ticks * p).div_ceil(100).max(1);
        let mut seen = 0u64;
        self.bins
            .iter()
            .position(|&n| {
                seen += u64::from(n);
                seen >= needed
            })
            .unwrap_or(self.bins.len() - 1) as f64
    }
}

/// Loss from sequence-number gaps over one-second windows.
#[derive(Debug, Clone, Default)]
struct LossMeter {
    window_start_us: Option<u64>,
    received: u64,
    seq_min: u64,
    seq_max: u64,
    loss: Option<f64>,
}

impl LossMeter {
    fn observe(&mut self, now_us: u64, seq: u64) {
        if self.received == 0 {
            self.seq_min = seq;
            self.seq_max = seq;
        }
        self.seq_min = self.seq_min.min(seq);
        self.seq_max = self.seq_max.max(seq);
        self.received += 1;
        self.window_start_us.get_or_insert(now_us);
    }

    fn roll(&mut self, now_us: u64) {
        let Some(start) = self.window_start_us else {
            return;
        };
        if now_us.saturating_sub(start) < WINDOW_US {
            return;
        }
        self.loss = (self.received > 0).then(|| {
            let span = (self.seq_max - self.seq_min + 1) as f64;
            (1.0 - self.received as f64 / span).clamp(0.0, 1.0)
        });
        self.received = 0;
        self.window_start_us = (self.loss.is_some()).then_some(now_us);
    }
}

/// The envelope header (docs/ARCHITECTURE.md#transport: version u16, seq u64, sent_us u64, little-endian):
/// `(seq, sent_us)`, or `None` for bytes that are not a current-version envelope.
pub fn peek_header(bytes: &[u8]) -> Option<(u64, u64)> {
    let version = u16::from_le_bytes(bytes.get(0..2)?.try_into().ok()?);
    if version != PROTOCOL_VERSION {
        return None;
    }
    let seq = u64::from_le_bytes(bytes.get(2..10)?.try_into().ok()?);
    let sent_us = u64::from_le_bytes(bytes.get(10..18)?.try_into().ok()?);
    Some((seq, sent_us))
}

/// The loop's publisher. Create with [`Publisher::new`]; give the [`Feed`] to the server.
#[derive(Debug)]
pub struct Publisher {
    tx: Writer<Snapshot>,
    history: Arc<History>,
    pending: Vec<Sample>,
    next_us: u64,
    period: PeriodMeter,
    loss: LossMeter,
    histograms: Histograms,
}

/// The most samples kept back while the history's lock is busy (1 s).
const PENDING_MAX: usize = 100;

impl Publisher {
    /// A publisher for a loop of `nominal_rate_hz`, with `initial` as the first snapshot.
    pub fn new(nominal_rate_hz: f64, initial: Status) -> (Publisher, Feed) {
        let role = initial.role;
        let (tx, rx) = Latest::new(Snapshot {
            status: initial,
            histograms: Histograms::default(),
        });
        let history = Arc::new(History::new());
        let publisher = Publisher {
            tx,
            history: Arc::clone(&history),
            pending: Vec::with_capacity(PENDING_MAX),
            next_us: 0,
            period: PeriodMeter::new(nominal_rate_hz),
            loss: LossMeter::default(),
            histograms: Histograms::default(),
        };
        (
            publisher,
            Feed {
                snapshots: rx,
                history,
                role,
            },
        )
    }

    /// Every tick: the thread woke at `wake_us` (station clock) after skipping `skipped`
    /// deadlines.
    pub fn tick(&mut self, wake_us: u64, skipped: u64) {
        if let Some(p) = self.period.tick(wake_us, skipped) {
            self.histograms.period_s.observe(p as f64 * 1e-6);
        }
        self.loss.roll(wake_us);
        // A snapshot a reader's lock kept out goes in now.
        self.tx.retry();
    }

    /// Every envelope received from the peer on the current session, at `now_us`; with the
    /// clock offset (peer − local, µs) when known, for the one-way latency.
    pub fn received(&mut self, now_us: u64, bytes: &[u8], clock_offset_us: Option<i64>) {
        let Some((seq, sent_us)) = peek_header(bytes) else {
            return;
        };
        self.loss.observe(now_us, seq);
        if let Some(offset) = clock_offset_us {
            let one_way_us = i128::from(now_us) - (i128::from(sent_us) - i128::from(offset));
            self.histograms
                .one_way_s
                .observe(one_way_us.max(0) as f64 * 1e-6);
        }
    }

    /// A new session: loss counting starts afresh.
    pub fn new_session(&mut self) {
        self.loss = LossMeter::default();
    }

    /// A new heartbeat round trip, s.
    pub fn observe_rtt(&mut self, rtt_s: f64) {
        self.histograms.rtt_s.observe(rtt_s);
    }

    /// The loss fraction over the last whole second (`None` before one, or when nothing
    /// was heard).
    pub fn loss(&self) -> Option<f64> {
        self.loss.loss
    }

    /// Whether a sample is due at `now_us` (every [`PERIOD_S`]).
    pub fn due(&self, now_us: u64) -> bool {
        now_us >= self.next_us
    }

    /// The loop timing now.
    pub fn loop_status(&self) -> LoopStatus {
        self.period.shown.clone()
    }

    /// Publishes `status` (its `loop` replaced by the measured timing) and appends its
    /// sample to the history. Call when [`Publisher::due`].
    pub fn publish(&mut self, now_us: u64, mut status: Status) {
        let period_us = (PERIOD_S * 1e6) as u64;
        // Every PERIOD_S on average; after a stall, from now (no burst to catch up).
        self.next_us = if now_us.saturating_sub(self.next_us) >= period_us {
            now_us + period_us
        } else {
            self.next_us + period_us
        };
        status.loop_timing = self.loop_status();
        if self.pending.len() >= PENDING_MAX {
            self.pending.remove(0);
        }
        self.pending.push(status.sample);
        self.history.try_append(&mut self.pending);
        self.tx.set(Snapshot {
            status,
            histograms: self.histograms.clone(),
        });
    }
}

/// The sum of two sessions' wire counters: a station keeps the counters of the sessions
/// before this one (each session has a fresh core, counting from zero) and adds the current.
pub fn add_wire(a: WireCounters, b: WireCounters) -> WireCounters {
    WireCounters {
        received: a.received + b.received,
        invalid: a.invalid + b.invalid,
        stale: a.stale + b.stale,
        sent: a.sent + b.sent,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_period_meter_reports_median_p99_and_rate_per_second() {
        let mut m = PeriodMeter::new(1000.0);
        let mut t = 0;
        for i in 0..=1000u64 {
            m.tick(t, 0);
            t += if i % 50 == 49 { 1_500 } else { 1_000 };
        }
        let s = m.shown.clone();
        assert_eq!(s.period_p50_us, Some(1000.0));
        assert_eq!(s.period_p99_us, Some(1500.0));
        assert!((s.rate_hz - 990.0).abs() < 10.0, "{}", s.rate_hz);
        m.tick(t, 3);
        assert_eq!(m.shown.overruns, 3);
    }

    #[test]
    fn loss_comes_from_sequence_gaps() {
        let mut l = LossMeter::default();
        // 200 sequence numbers in a second, every fourth missing: 25 % loss.
        for seq in (0..200u64).filter(|s| s % 4 != 3) {
            l.observe(seq * 5_000, seq);
        }
        l.roll(1_000_000);
        let loss = l.loss.unwrap();
        assert!((loss - 0.25).abs() < 0.01, "{loss}");
        // A silent second: unknown.
        l.roll(2_000_001);
        assert_eq!(l.loss, None);
    }

    #[test]
    fn the_header_is_peeked_from_a_real_envelope() {
        use teleop_wire::{codec, Envelope, Message};
        let bytes = codec::encode(&Envelope::new(42, 1_234, Message::Reset));
        assert_eq!(peek_header(&bytes), Some((42, 1_234)));
        assert_eq!(peek_header(&bytes[..10]), None);
        let mut other = bytes.clone();
        other[0] ^= 0xff;
        assert_eq!(peek_header(&other), None);
    }
}
