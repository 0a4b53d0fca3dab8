//! # teleop-deadline — a real-time thread's clock and waits
//!
//! One job: reaching absolute deadlines to within a few µs on an ordinary kernel, written
//! once for the stations' control loops (`teleop-station`) and the netem relay's timer
//! (`teleop-netem-relay`), docs/ARCHITECTURE.md:
//!
//! - [`clock`]: [`Clock`], monotonic microseconds since an epoch — the `u64` time base the
//!   sans-IO cores and the impairment model take;
//! - [`wait`]: [`sleep_until`] / [`spin_until`] an absolute deadline, sleeping until
//!   [`SPIN_MARGIN`] before it and spinning the rest;
//! - [`ticker`]: [`Ticker`], a loop thread's ticks on `start + k · period`, and the
//!   [`PeriodStats`] it measures ([`stats`]);
//! - [`realtime`]: opt-in `SCHED_FIFO` for a thread (Linux: root or `CAP_SYS_NICE`) —
//!   [`RealtimePolicy`]: priority, CPU affinity, `mlockall` — and a higher nice value for a
//!   thread that must yield (the HTTP API's).
//!
//! Why spin: the kernel wakes a sleeping thread 50–100 µs late on an idle machine (timer
//! slack, scheduling) and tokio's timers round to whole milliseconds. Spinning the last
//! stretch against [`Instant::now`](std::time::Instant::now) (a vDSO read, ~20 ns) removes
//! both errors at the cost of [`SPIN_MARGIN`] of CPU per wake-up.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

pub mod clock;
#[cfg(unix)]
pub mod realtime;
pub mod stats;
pub mod ticker;
pub mod wait;

pub use clock::Clock;
#[cfg(unix)]
pub use realtime::{
    set_current_thread_nice, set_current_thread_realtime, set_thread_realtime, RealtimeError,
    RealtimePolicy,
};
pub use stats::{PeriodStats, PeriodSummary};
pub use ticker::{Tick, Ticker};
pub use wait::{sleep_then_spin, sleep_until, spin_until, REALTIME_SPIN_MARGIN, SPIN_MARGIN};
