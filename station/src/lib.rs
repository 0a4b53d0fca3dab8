//! # teleop-runtime — what the two station binaries share at run time
//!
//! One job: the plumbing between a station's real-time control loop and its network, written
//! once for `master-station` and `slave-station` (DESIGN.md §6):
//!
//! - [`StationClock`]: the station clock, monotonic µs since start — the time base the cores
//!   take — and a loop thread's absolute-deadline [`Ticker`] (sleep, then spin the last
//!   [`SPIN_MARGIN`]) with the [`PeriodStats`] it measures, from `teleop-deadline`;
//! - [`exchange`]: the bounded [`Exchange`] through which the loop and the network tasks
//!   swap encoded envelopes — drop-oldest for datagrams, bounded and ordered for the control
//!   stream, every item tagged with its session so nothing crosses from one connection into
//!   the next; never an unbounded queue;
//! - [`session`]: the network side of one established [`Link`](teleop_link::Link):
//!   the tokio tasks that move bytes between it and the exchange until it ends;
//! - [`shutdown`]: Ctrl-C / SIGTERM / a run duration as one stop flag both sides can see;
//! - [`logging`]: the `tracing` subscriber (stderr, `RUST_LOG`).
//!
//! Each role's `record` module opens its MCAP recording from the settings; the recorder
//! itself (a bounded, never-blocking queue from the loop to a recorder thread) and the
//! sample types are `teleop_record`'s.
//!
//! The stations' cores stay sans-IO; this crate holds no control logic. Tokio is for the
//! network only: the loops run on their own threads and never await.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod bridge;
pub mod exchange;
pub mod logging;
pub mod master;
pub mod session;
pub mod shutdown;
pub mod slave;

pub use exchange::{Exchange, ExchangeCounters, Inbound, Packet, Ring};
pub use session::{serve_link, SessionEnd};
pub use shutdown::Shutdown;
pub use teleop_deadline::Clock as StationClock;
pub use teleop_deadline::{PeriodStats, PeriodSummary, Tick, Ticker, SPIN_MARGIN};
