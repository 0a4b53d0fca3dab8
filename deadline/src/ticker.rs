//! A loop thread's ticks: absolute deadlines reached by sleeping, then spinning.
//!
//! The kernel wakes a sleeping thread 50–100 µs late on an idle machine and tokio's timers
//! round to whole milliseconds (docs/ARCHITECTURE.md), so a [`Ticker`] sleeps until
//! [`SPIN_MARGIN`](crate::SPIN_MARGIN) before each deadline and spins on `Instant::now` for the rest
//! ([`sleep_then_spin`]; the margin is [`Ticker::with_spin_margin`]'s).
//! Deadlines are absolute — `start + k · period` — so lateness never accumulates into drift.
//! A tick woken more than one whole period late skips the deadlines it missed instead of
//! bursting through them (counted as overruns); the loop then sees one longer step, which
//! the cores handle like any late sample.

use crate::clock::Clock;
use crate::stats::{PeriodStats, PeriodSummary};
use crate::wait::{sleep_then_spin, SPIN_MARGIN};
use std::time::{Duration, Instant};

/// One tick of a [`Ticker`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Ticks since the start, counting skipped ones (the k of `start + k · period`).
    pub index: u64,
    /// The deadline, µs on the ticker's [`Clock`]: the time to hand to the core.
    pub due_us: u64,
    /// How late the thread actually woke, µs.
    pub late_us: u64,
    /// Deadlines skipped just before this one because the thread woke a period or more late.
    pub skipped: u64,
}

/// An absolute-deadline ticker for one loop thread.
#[derive(Debug)]
pub struct Ticker {
    clock: Clock,
    period_us: u64,
    next_index: u64,
    start_us: u64,
    last_wake: Option<Instant>,
    spin_margin: Duration,
    stats: PeriodStats,
}

impl Ticker {
    /// Ticks every `period` (≥ 1 µs), the first at `start_us` on `clock`.
    pub fn new(clock: Clock, period: Duration, start_us: u64) -> Self {
        let period_us = u64::try_from(period.as_micros()).unwrap_or(u64::MAX).max(1);
        Ticker {
            clock,
            period_us,
            next_index: 0,
            start_us,
            last_wake: None,
            spin_margin: SPIN_MARGIN,
            stats: PeriodStats::new(period_us),
        }
    }

    /// The same ticker, sleeping until `margin` before each deadline and spinning the rest
    /// (default [`SPIN_MARGIN`]; under `SCHED_FIFO`,
    /// [`REALTIME_SPIN_MARGIN`](crate::REALTIME_SPIN_MARGIN) is enough).
    pub fn with_spin_margin(mut self, margin: Duration) -> Self {
        self.spin_margin = margin;
        self
    }

    /// How long before each deadline the ticker stops sleeping and spins.
    pub fn spin_margin(&self) -> Duration {
        self.spin_margin
    }

    /// A ticker at `rate_hz` (rounded to whole µs), starting one period from now.
    pub fn at_rate(clock: Clock, rate_hz: f64) -> Self {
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
        sleep_then_spin(self.clock.instant_at(due_us), self.spin_margin);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_on_absolute_deadlines_and_never_early() {
        let clock = Clock::start();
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
    fn a_zero_margin_still_never_wakes_early() {
        let clock = Clock::start();
        let mut t = Ticker::new(clock, Duration::from_micros(700), clock.now_us() + 700)
            .with_spin_margin(Duration::ZERO);
        assert_eq!(t.spin_margin(), Duration::ZERO);
        for _ in 0..10 {
            let tick = t.wait();
            assert!(clock.now_us() >= tick.due_us);
        }
    }

    #[test]
    fn a_late_wake_skips_the_missed_deadlines() {
        let clock = Clock::start();
        let mut t = Ticker::new(clock, Duration::from_millis(1), clock.now_us() + 1_000);
        t.wait();
        std::thread::sleep(Duration::from_millis(5));
        let tick = t.wait();
        assert!(tick.skipped >= 3, "{tick:?}");
        assert_eq!(tick.due_us, t.start_us + tick.index * 1_000);
        assert!(t.take_stats().overruns >= 3);
    }
}
