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
/// A real-time thread has no timer slack and preempts every ordinary thread, so most of its
/// wake-ups come within tens of µs of its timer. Measured with
/// `station/benches/loop_period.rs` on the shared 2-core test machine under load 11–14
/// (docs/BENCHMARKS.md, "Real-time loop threads"): with 50 µs the loop's period error was
/// p99 10 µs at 9.8 % of a core, with [`SPIN_MARGIN`] p99 1 µs at 19.6 % — both within the
/// 100-µs target, and only this one within 15 % of a core.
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
