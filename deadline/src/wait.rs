//! Absolute deadlines: sleep until a margin before ([`SPIN_MARGIN`] by default), then spin.

use std::time::{Duration, Instant};

/// How long before a deadline a waiter stops sleeping and starts spinning.
///
/// Linux wakes a sleeping thread 50–100 µs late on an idle machine (the default timer slack
/// alone is 50 µs); 150 µs covers that with room to spare, and costs at most 15 % of one
/// core at 1 000 wake-ups per second.
pub const SPIN_MARGIN: Duration = Duration::from_micros(150);

/// The margin for a thread under `SCHED_FIFO` ([`RealtimePolicy`](crate::RealtimePolicy)).
///
/// A real-time thread has no timer slack and preempts every ordinary thread, so it wakes
/// within a few µs of its timer: `station/benches/loop_period.rs` measured the wake-up
/// lateness of a sleep-only thread under `SCHED_FIFO` on the shared 2-core test machine at
/// p99.9 ≤ 40 µs (docs/BENCHMARKS.md, "Real-time loop threads"); 50 µs covers it and spins a
/// third of what [`SPIN_MARGIN`] spins.
pub const REALTIME_SPIN_MARGIN: Duration = Duration::from_micros(50);

/// Block until `deadline`: sleep until [`SPIN_MARGIN`] before it, then spin.
///
/// Returns at or after `deadline`, typically within a few µs (unless the thread is
/// preempted during the spin). Returns at once if `deadline` has passed.
pub fn sleep_until(deadline: Instant) {
    sleep_then_spin(deadline, SPIN_MARGIN);
}

/// Block until `deadline`: sleep until `margin` before it, then spin (see [`sleep_until`]).
pub fn sleep_then_spin(deadline: Instant, margin: Duration) {
    let now = Instant::now();
    if let Some(coarse) = deadline.checked_sub(margin) {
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
