//! # teleop-slave-core — the robot's side
//!
//! One job: `SlaveCore`, the sans-IO state machine of the slave station: it tracks the newest
//! position command, filters x, ẋ and F alike, detects contact and the surface, estimates the
//! contact environment online (EWRLS with adaptive forgetting, thesis ch. 4 and 6, with the
//! live guards on) and publishes only the parameters upstream — with the watchdog, limits,
//! e-stop latches and re-engagement inside. The `slave-station` binary drives this core; so does `teleop-lab`, in
//! virtual time.
//!
//! Pure: time is an argument, no sockets, no async, no clock (`teleop-station` is the I/O half).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod config;
pub mod core;
pub mod engage;
pub mod event;
pub mod guard;
pub mod publish;
pub mod safety;

pub use crate::config::{SafetyConfig, SlaveConfig, Uplink};
pub use crate::core::{
    SlaveActuation, SlaveCore, SlaveCounters, SlaveSample, SlaveStatus, Transmit,
};
pub use crate::engage::Engagement;
pub use crate::event::{EStopOrigin, LimitKind, SlaveEvent};
pub use crate::safety::Watchdog;
