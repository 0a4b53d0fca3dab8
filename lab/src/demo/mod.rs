//! `teleop-lab demo`: the live stack on one machine — slave-station, the netem relay and
//! master-station as real processes over loopback QUIC — started, watched and stopped.
//!
//! The command itself is [`crate::cmd::demo`]; this module holds its parts, one job each:
//!
//! | module | job |
//! |---|---|
//! | [`cli`] | the arguments and the `--help` text |
//! | [`binaries`] | finding the sibling binaries (and building them inside a workspace) |
//! | [`children`] | spawning a child, capturing its output to a log file, readiness, clean stop |
//! | [`status`] | parsing the stations' log lines (`status key=value …`) |
//! | [`endpoints`] | `endpoints.json`: addresses, ports, PIDs, HTTP URLs, token, logs, recordings |
//! | [`stack`] | the three children as one piece: start on free ports, wait, stop (also for `sweep --live`) |
//! | [`summary`] | `summary.json`: the figures of the run, from the recordings or the logs |

pub mod binaries;
pub mod children;
pub mod cli;
pub mod endpoints;
pub mod stack;
pub mod status;
pub mod summary;

pub use cli::DemoArgs;
