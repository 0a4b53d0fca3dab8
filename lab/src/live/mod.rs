//! # The live stack
//!
//! Everything the lab does with the real processes in real time — slave-station, the netem
//! relay and master-station on loopback, started, watched and stopped through
//! `teleop_supervisor` — apart from the virtual-time modules (`trial`, `sweep`, `report`,
//! `thesis`, `io`), which never import it:
//!
//! | module | job |
//! |---|---|
//! | [`demo`] | `teleop-lab demo`: the stack as one piece ([`demo::stack`]), its children, logs, endpoints and summary |
//! | [`soak`] | `teleop-lab soak`: a long session at a bad network, watching the children's memory |
//! | [`trial`] | one live trial: start the stack, run the duration, stop, summarise |
//! | [`recordings`] | a live trial's two MCAP recordings as the lab's [`crate::trial::TrialOutput`], in operator time |
//! | [`compare`] | lab and live rows side by side (`lab_vs_live.csv`, `lab_vs_live.md`) |
//! | [`sweep`] | `teleop-lab sweep --live`: the sweep's grid, one live trial at a time |
//!
//! A live trial records MCAP on both stations and turns the recordings into the lab's own
//! trial output, so that the lab's metric code computes the row ([`crate::trial::summarize`]).

pub mod compare;
pub mod demo;
pub mod recordings;
pub mod soak;
pub mod sweep;
pub mod trial;

pub use recordings::{live_records, LiveRecords, OperatorStart};
pub use trial::{run_live_trial, LiveTrial};
