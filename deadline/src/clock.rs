//! The monotonic µs clock.

use std::time::{Duration, Instant};

/// Monotonic microseconds since an epoch fixed at construction, from [`Instant`].
///
/// The cores' `now_us` arguments are read from one of these, shared by a loop and its
/// network side. Times before the epoch do not exist for it; times are `u64` µs, good for
/// 584 000 years.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    epoch: Instant,
}

impl Clock {
    /// A clock whose zero is now.
    pub fn start() -> Self {
        Clock {
            epoch: Instant::now(),
        }
    }

    /// A clock whose zero is `epoch`.
    pub fn with_epoch(epoch: Instant) -> Self {
        Clock { epoch }
    }

    /// The instant this clock counts from.
    pub fn epoch(&self) -> Instant {
        self.epoch
    }

    /// Microseconds elapsed since the epoch (rounded down).
    pub fn now_us(&self) -> u64 {
        self.us_at(Instant::now())
    }

    /// `instant` as microseconds since the epoch (rounded down; 0 before the epoch).
    pub fn us_at(&self, instant: Instant) -> u64 {
        u64::try_from(instant.saturating_duration_since(self.epoch).as_micros()).unwrap_or(u64::MAX)
    }

    /// The instant `us` microseconds after the epoch.
    pub fn instant_at(&self, us: u64) -> Instant {
        self.epoch + Duration::from_micros(us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn microseconds_round_trip_through_instants() {
        let clock = Clock::start();
        let at = clock.instant_at(1_234_567);
        assert_eq!(clock.us_at(at), 1_234_567);
        assert_eq!(clock.us_at(clock.epoch()), 0);
        // Before the epoch saturates to zero instead of panicking.
        assert_eq!(clock.us_at(clock.epoch() - Duration::from_secs(1)), 0);
        let later = Clock::with_epoch(clock.epoch() + Duration::from_secs(1));
        assert_eq!(later.us_at(clock.epoch()), 0);
    }
}
