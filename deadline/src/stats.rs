//! What a [`Ticker`](crate::Ticker) measures: its wake-up periods, lateness, busy time and
//! overruns.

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
