//! The station clock: monotonic microseconds since the station started.

use std::time::{Duration, Instant};

/// Microseconds since an epoch fixed at construction, from [`Instant`] (monotonic). The
/// cores' `now_us` arguments are read from one of these, shared by the loop and the
/// network side.
#[derive(Debug, Clone, Copy)]
pub struct StationClock {
    epoch: Instant,
}

impl StationClock {
    /// A clock whose zero is now.
    pub fn start() -> Self {
        StationClock {
            epoch: Instant::now(),
        }
    }

    /// The instant this clock counts from.
    pub fn epoch(&self) -> Instant {
        self.epoch
    }

    /// Microseconds since the epoch (rounded down).
    pub fn now_us(&self) -> u64 {
        self.us_at(Instant::now())
    }

    /// `instant` as µs since the epoch (rounded down; 0 before it).
    pub fn us_at(&self, instant: Instant) -> u64 {
        u64::try_from(instant.saturating_duration_since(self.epoch).as_micros()).unwrap_or(u64::MAX)
    }

    /// The instant `us` µs after the epoch.
    pub fn instant_at(&self, us: u64) -> Instant {
        self.epoch + Duration::from_micros(us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn microseconds_round_trip_through_instants() {
        let c = StationClock::start();
        assert_eq!(c.us_at(c.instant_at(1_234_567)), 1_234_567);
        assert_eq!(c.us_at(c.epoch() - Duration::from_secs(1)), 0);
    }
}
