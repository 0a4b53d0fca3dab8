//! A loop thread's clock: absolute deadlines reached by sleeping, then spinning.
//!
//! The kernel wakes a sleeping thread 50–100 µs late on an idle machine and tokio's timers
//! round to whole milliseconds (DESIGN.md §6, §11), so a [`Ticker`] sleeps until
//! [`SPIN_MARGIN`] before each deadline and spins on [`Instant::now`] for the rest.
//! Deadlines are absolute — `start + k · period` — so lateness never accumulates into drift.
//! A tick woken more than one whole period late skips the deadlines it missed instead of
//! bursting through them (counted as overruns); the loop then sees one longer step, which
//! the cores handle like any late sample.

use crate::clock::StationClock;
use std::time::{Duration, Instant};

/// How long before a deadline the ticker stops sleeping and starts spinning: covers the
/// kernel's wake-up latency with room to spare, at a cost of at most 15 % of a core at 1 kHz.
pub const SPIN_MARGIN: Duration = Duration::from_micros(150);

/// One tick of a [`Ticker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Ticks since the start, counting skipped ones (the k of `start + k · period`).
    pub index: u64,
    /// The deadline, µs on the station clock: the time to hand to the core.
    pub due_us: u64,
    /// How late the thread actually woke, µs.
    pub late_us: u64,
    /// Deadlines skipped just before this one because the thread woke a period or more late.
    pub skipped: u64,
}

/// An absolute-deadline ticker for one loop thread.
#[derive(Debug)]
pub struct Ticker {
    clock: StationClock,
    period_us: u64,
    next_index: u64,
    start_us: u64,
    last_wake: Option<Instant>,
    stats: PeriodStats,
}

impl Ticker {
    /// Ticks every `period` (≥ 1 µs), the first at `start_us` on `clock`.
    pub fn new(clock: StationClock, period: Duration, start_us: u64) -> Self {
        let period_us = u64::try_from(period.as_micros()).unwrap_or(u64::MAX).max(1);
        Ticker {
            clock,
            period_us,
            next_index: 0,
            start_us,
            last_wake: None,
            stats: PeriodStats::new(period_us),
        }
    }

    /// A ticker at `rate_hz` (rounded to whole µs), starting one period from now.
    pub fn at_rate(clock: StationClock, rate_hz: f64) -> Self {
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        let start = clock.now_us() + u64::try_from(period.as_micros()).unwrap_or(0);
        Ticker::new(clock, period, start)
    }

    /// The period, µs.
    pub fn period_us(&self) -> u64 {
        self.period_us
    }

    /// Blocks until the next deadline and returns it.
    pub fn wait(&mut self) -> Tick {
        if let Some(prev) = self.last_wake {
            // The time since the last wake-up is the loop's own work on the last tick.
            let busy = u64::try_from(prev.elapsed().as_micros()).unwrap_or(u64::MAX);
            self.stats.record_busy(busy);
        }
        let due_us = self.start_us + self.next_index * self.period_us;
        let deadline = self.clock.instant_at(due_us);
        let now = Instant::now();
        if let Some(coarse) = deadline.checked_sub(SPIN_MARGIN) {
            if coarse > now {
                std::thread::sleep(coarse - now);
            }
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
        let woke = Instant::now();
        let late_us = self.clock.us_at(woke).saturating_sub(due_us);
        let skipped = late_us / self.period_us;
        let index = self.next_index + skipped;
        self.next_index = index + 1;
        if let Some(prev) = self.last_wake {
            let period = u64::try_from((woke - prev).as_micros()).unwrap_or(u64::MAX);
            self.stats.record(period, late_us, skipped);
        }
        self.last_wake = Some(woke);
        Tick {
            index,
            due_us: self.start_us + index * self.period_us,
            late_us,
            skipped,
        }
    }

    /// The measurements since the last call, and a fresh start.
    pub fn take_stats(&mut self) -> PeriodSummary {
        self.stats.take()
    }
}

/// Measured wake-up periods and lateness of a [`Ticker`].
#[derive(Debug, Clone)]
pub struct PeriodStats {
    nominal_us: u64,
    count: u64,
    sum_us: u64,
    min_us: u64,
    max_us: u64,
    late_max_us: u64,
    busy_max_us: u64,
    overruns: u64,
    /// |period − nominal| in 1 µs bins; the last bin holds everything beyond.
    error_hist: Vec<u32>,
}

/// Bins of the period-error histogram (1 µs each, the last one open-ended).
const ERROR_BINS: usize = 2_000;

/// A summary of [`PeriodStats`] over an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodSummary {
    /// Periods measured.
    pub ticks: u64,
    /// The nominal period, µs.
    pub nominal_us: u64,
    /// Mean measured period, µs (NaN without ticks).
    pub mean_us: f64,
    /// Shortest measured period, µs.
    pub min_us: u64,
    /// Longest measured period, µs.
    pub max_us: u64,
    /// 99th percentile of |period − nominal|, µs (at most the histogram's 2000 µs range).
    pub p99_error_us: u64,
    /// Latest wake-up after a deadline, µs.
    pub late_max_us: u64,
    /// Longest time the loop's own work took on one tick (wake-up to the next wait), µs.
    pub busy_max_us: u64,
    /// Deadlines skipped because the thread woke a whole period late.
    pub overruns: u64,
}

impl PeriodStats {
    /// Empty statistics for a loop of `nominal_us`.
    pub fn new(nominal_us: u64) -> Self {
        PeriodStats {
            nominal_us,
            count: 0,
            sum_us: 0,
            min_us: u64::MAX,
            max_us: 0,
            late_max_us: 0,
            busy_max_us: 0,
            overruns: 0,
            error_hist: vec![0; ERROR_BINS],
        }
    }

    /// One measured period, the lateness of its wake-up and the deadlines it skipped.
    pub fn record(&mut self, period_us: u64, late_us: u64, skipped: u64) {
        self.count += 1;
        self.sum_us = self.sum_us.saturating_add(period_us);
        self.min_us = self.min_us.min(period_us);
        self.max_us = self.max_us.max(period_us);
        self.late_max_us = self.late_max_us.max(late_us);
        self.overruns += skipped;
        let error = period_us.abs_diff(self.nominal_us);
        let bin = usize::try_from(error)
            .unwrap_or(usize::MAX)
            .min(ERROR_BINS - 1);
        self.error_hist[bin] += 1;
    }

    /// The loop's work on one tick took `busy_us`.
    pub fn record_busy(&mut self, busy_us: u64) {
        self.busy_max_us = self.busy_max_us.max(busy_us);
    }

    /// The summary so far, then reset.
    pub fn take(&mut self) -> PeriodSummary {
        let p99 = {
            let needed = (self.count * 99).div_ceil(100).max(1);
            let mut seen = 0u64;
            self.error_hist
                .iter()
                .position(|&n| {
                    seen += u64::from(n);
                    seen >= needed
                })
                .unwrap_or(0) as u64
        };
        let summary = PeriodSummary {
            ticks: self.count,
            nominal_us: self.nominal_us,
            mean_us: if self.count == 0 {
                f64::NAN
            } else {
                self.sum_us as f64 / self.count as f64
            },
            min_us: if self.count == 0 { 0 } else { self.min_us },
            max_us: self.max_us,
            p99_error_us: p99,
            late_max_us: self.late_max_us,
            busy_max_us: self.busy_max_us,
            overruns: self.overruns,
        };
        *self = PeriodStats::new(self.nominal_us);
        summary
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_on_absolute_deadlines_and_never_early() {
        let clock = StationClock::start();
        let mut t = Ticker::new(clock, Duration::from_micros(500), clock.now_us() + 500);
        for k in 0..20 {
            let tick = t.wait();
            assert!(clock.now_us() >= tick.due_us);
            assert_eq!(tick.due_us, t.start_us + tick.index * 500);
            assert!(tick.index >= k);
        }
        let s = t.take_stats();
        assert_eq!(s.ticks, 19, "periods between 20 wake-ups");
        assert!(s.min_us > 0 && s.max_us >= s.min_us);
    }

    #[test]
    fn a_late_wake_skips_the_missed_deadlines() {
        let clock = StationClock::start();
        let mut t = Ticker::new(clock, Duration::from_millis(1), clock.now_us() + 1_000);
        t.wait();
        std::thread::sleep(Duration::from_millis(5));
        let tick = t.wait();
        assert!(tick.skipped >= 3, "{tick:?}");
        assert_eq!(tick.due_us, t.start_us + tick.index * 1_000);
        assert!(t.take_stats().overruns >= 3);
    }

    #[test]
    fn summary_percentile_and_reset() {
        let mut s = PeriodStats::new(1_000);
        for _ in 0..99 {
            s.record(1_002, 2, 0);
        }
        s.record(1_500, 500, 0);
        let sum = s.take();
        assert_eq!((sum.ticks, sum.p99_error_us, sum.max_us), (100, 2, 1_500));
        assert_eq!(s.take().ticks, 0);
    }
}
