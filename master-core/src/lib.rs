//! # teleop-master-core — the surgeon's side
//!
//! One job: `MasterCore`, the sans-IO state machine of the master station: it takes haptic
//! device samples and received datagrams, renders the local virtual environment from the
//! parameters the slave estimated (thesis eq. 4.6, 5.4, 5.5) — or direct force, the spring
//! adaptor or wave variables — and emits position commands and device forces, with the
//! stale-link fade, saturation, slew limit and the energy tank that keeps the port passive
//! inside. The
//! `master-station` binary drives this core; so does `teleop-lab`, in virtual time.
//!
//! Pure: time is an argument, no sockets, no async, no clock (`teleop-station` is the I/O half).

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod config;
pub mod core;
pub mod event;
pub mod reindex;
pub mod trend;

pub use crate::config::MasterConfig;
pub use crate::core::{
    DeviceSample, MasterCore, MasterCounters, MasterForce, MasterStatus, Transmit,
};
pub use crate::event::{EStopOrigin, MasterEvent};
