//! Absolute deadlines: sleep until [`SPIN_MARGIN`] before, then spin.

use std::time::{Duration, Instant};

/// How long before a deadline a waiter stops sleeping and starts spinning.
///
/// Linux wakes a sleeping thread 50–100 µs late on an idle machine (the default timer slack
/// alone is 50 µs); 150 µs covers that with room to spare, and costs at most 15 % of one
/// core at 1 000 wake-ups per second.
pub const SPIN_MARGIN: Duration = Duration::from_micros(150);

/// Block until `deadline`: sleep until [`SPIN_MARGIN`] before it, then spin.
///
/// Returns at or after `deadline`, typically within a few µs (unless the thread is
/// preempted during the spin). Returns at once if `deadline` has passed.
pub fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if let Some(coarse) = deadline.checked_sub(SPIN_MARGIN) {
        if coarse > now {
            std::thread::sleep(coarse - now);
        }
    }
    spin_until(deadline, || false);
}

/// Busy-wait until `deadline`, checking `abort` on every turn.
///
/// Returns `true` when the deadline was reached, `false` as soon as `abort()` returned true
/// (checked before the clock, so an abort raised before the call is seen).
pub fn spin_until(deadline: Instant, mut abort: impl FnMut() -> bool) -> bool {
    loop {
        if abort() {
            return false;
        }
        if Instant::now() >= deadline {
            return true;
        }
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_never_returns_early() {
        for us in [0u64, 50, 300, 2_000] {
            let deadline = Instant::now() + Duration::from_micros(us);
            sleep_until(deadline);
            assert!(Instant::now() >= deadline);
        }
    }

    #[test]
    fn spin_until_stops_on_abort() {
        let far = Instant::now() + Duration::from_secs(3_600);
        assert!(!spin_until(far, || true));
        let mut turns = 0;
        assert!(!spin_until(far, || {
            turns += 1;
            turns > 100
        }));
        assert!(spin_until(Instant::now(), || false));
    }
}
