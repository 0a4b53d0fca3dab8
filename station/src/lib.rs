//! # teleop-station — one station runtime for either role
//!
//! The master station (surgeon, haptic device) and the slave station (robot, tissue) are one
//! program parameterised by a [`Role`] ([`Master`], [`Slave`]; docs/ARCHITECTURE.md): the
//! binaries call [`run::main`]`::<Master>()` or `::<Slave>()`.
//!
//! Written once, for both roles:
//! - [`cli`]: the command line (shared flags, the role's flattened in);
//! - [`config_file`]: the TOML file's shared sections and loading ([`config_file::StationFile`]);
//! - [`control_loop`]: the loop thread's skeleton — ticker, exchange draining, session
//!   bookkeeping, commands, transmits, status cadence;
//! - [`tap`]: the loop's side of the recording;
//! - [`watch`]: the change log lines both roles write;
//! - [`api`]: the HTTP API's commands into the loop's ring, and its publisher;
//! - [`run`]: start-up and shut-down;
//! - [`role`]: what a role supplies ([`Role`], [`role::RoleLoop`]);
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
//! - [`logging`]: the `tracing` subscriber (stderr, `RUST_LOG`);
//! - [`bridge`]: the UDP bridge to an external device.
//!
//! [`recording`] opens either role's MCAP recording from its settings; the recorder
//! itself (a bounded, never-blocking queue from the loop to a recorder thread) and the
//! sample types are `teleop_record`'s.
//!
//! What differs lives in [`master`] and [`slave`]: the core and devices, the role's own
//! sections and flags, its network side (connect with retry, or listen), its recording
//! topic and its API status.
//!
//! The cores stay sans-IO; this crate holds no control logic. Tokio is for the network
//! only: the loops run on their own threads and never await.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod api;
pub mod bridge;
pub mod cli;
pub mod config_file;
pub mod control_loop;
pub mod exchange;
pub mod key_file;
pub mod logging;
pub mod master;
pub mod recording;
pub mod role;
pub mod run;
pub mod session;
pub mod shutdown;
pub mod slave;
pub mod tap;
pub mod watch;

pub use exchange::{Exchange, ExchangeCounters, Inbound, Packet, Ring, SessionEnd};
pub use master::Master;
pub use role::Role;
pub use session::serve_link;
pub use shutdown::Shutdown;
pub use slave::Slave;
pub use teleop_deadline::Clock as StationClock;
pub use teleop_deadline::{
    PeriodStats, PeriodSummary, RealtimePolicy, Tick, Ticker, REALTIME_SPIN_MARGIN, SPIN_MARGIN,
};
