//! The relay's time base and its precise waits.
//!
//! - [`Clock`]: microseconds since the relay started, from the monotonic clock
//!   ([`Instant`]), the `u64` time base the impairment model expects.
//! - [`sleep_until`] / [`spin_until`]: reach an absolute deadline to within a few µs by
//!   sleeping until [`SPIN_MARGIN`] before it and spinning the rest (DESIGN.md §6). The
//!   kernel wakes a sleeper 50 µs or more late (timer slack, scheduling); tokio's timers
//!   round to whole milliseconds. Spinning the last stretch against [`Instant::now`] (a vDSO
//!   read, ~20 ns) removes both errors at the cost of [`SPIN_MARGIN`] of CPU per wake-up.

use std::time::{Duration, Instant};

/// How long before a deadline a waiter stops sleeping and starts spinning.
///
/// Linux wakes a sleeping thread 50–100 µs late on an idle machine (the default timer slack
/// alone is 50 µs); 150 µs covers that with room to spare, and costs at most 15 % of one
/// core at 1 000 wake-ups per second.
pub const SPIN_MARGIN: Duration = Duration::from_micros(150);

/// Monotonic microseconds since an epoch fixed at construction.
///
/// Times before the epoch do not exist for it; times are `u64` µs, good for 584 000 years.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    epoch: Instant,
}

impl Clock {
    /// A clock whose zero is now.
    pub fn start() -> Self {
        Self {
            epoch: Instant::now(),
        }
    }

    /// A clock whose zero is `epoch`.
    pub fn with_epoch(epoch: Instant) -> Self {
        Self { epoch }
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

/// Run the calling thread under `SCHED_FIFO` at `priority` (1–99), so that its wake-ups
/// preempt ordinary threads (Linux: needs root or `CAP_SYS_NICE`).
///
/// On a loaded machine a sleeping thread may wait milliseconds for a CPU after its timer
/// fires; spinning cannot help a thread that is not running. Use for threads that sleep most
/// of the time (a real-time thread that never sleeps starves its CPU, up to the kernel's
/// throttling limit, 95 % by default).
#[cfg(unix)]
pub fn set_current_thread_realtime(priority: u8) -> std::io::Result<()> {
    // SAFETY: pthread_self() is the calling thread's handle, live while it runs.
    unsafe { set_thread_realtime(libc::pthread_self(), priority) }
}

/// `SCHED_FIFO` at `priority` (1–99) for `thread`.
///
/// # Safety
///
/// `thread` must be the handle of a thread that has not been joined or detached.
#[cfg(unix)]
pub(crate) unsafe fn set_thread_realtime(
    thread: libc::pthread_t,
    priority: u8,
) -> std::io::Result<()> {
    if !(1..=99).contains(&priority) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "real-time priority must be in 1..=99",
        ));
    }
    // SAFETY: `sched_param` is plain data (zero is valid for every field on every libc), and
    // the caller guarantees that `thread` is a valid handle.
    let rc = unsafe {
        let mut param: libc::sched_param = std::mem::zeroed();
        param.sched_priority = libc::c_int::from(priority);
        libc::pthread_setschedparam(thread, libc::SCHED_FIFO, &param)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc))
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
        let earlier = Clock::with_epoch(clock.epoch() + Duration::from_secs(1));
        assert_eq!(earlier.us_at(clock.epoch()), 0);
    }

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

    #[cfg(unix)]
    #[test]
    fn realtime_priority_out_of_range_is_refused() {
        for priority in [0, 100] {
            let err = set_current_thread_realtime(priority).unwrap_err();
            assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        }
    }
}
