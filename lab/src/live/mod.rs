//! # Live trials
//!
//! One trial of the lab run over the real processes in real time instead of in virtual time:
//! slave-station, the netem relay and master-station on loopback ([`crate::demo::stack`]),
//! both stations recording MCAP, and the recordings turned into the lab's own trial output,
//! so that the lab's metric code computes the row ([`crate::trial::summarize`]).
//!
//! | module | job |
//! |---|---|
//! | [`recordings`] | the two recordings as the lab's [`crate::trial::TrialOutput`], in operator time |
//! | [`trial`] | one live trial: start the stack, run the duration, stop, summarise |
//! | [`compare`] | lab and live rows side by side (`lab_vs_live.csv`, `lab_vs_live.md`) |

pub mod compare;
pub mod recordings;
pub mod trial;

pub use recordings::{live_records, LiveRecords, OperatorStart};
pub use trial::{run_live_trial, LiveTrial};
