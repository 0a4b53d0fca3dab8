//! `teleop-lab demo`: the live stack on one machine — slave-station, the netem relay and
//! master-station as real processes over loopback QUIC — started, watched and stopped.
//!
//! The command itself is [`run`] (its arguments and `--help` text are
//! [`crate::cli::demo`]); the other modules are its parts, one job each:
//!
//! | module | job |
//! |---|---|
//! | [`run`] | the command: check the arguments, start the stack, report progress, stop, summarise |
//! | [`binaries`] | finding the sibling binaries (and building them inside a workspace) |
//! | [`children`] | a child on `teleop_supervisor`: its log file, readiness and status lines, clean stop |
//! | [`status`] | parsing the stations' log lines (`status key=value …`) |
//! | [`endpoints`] | `endpoints.json`: addresses, ports, PIDs, HTTP URLs, token, logs, recordings |
//! | [`stack`] | the three children as one piece: start on free ports, wait, stop (also for `sweep --live`) |
//! | [`scrape`] | `prometheus.yml`: a Prometheus scrape configuration for the run's ports |
//! | [`summary`] | `summary.json`: the figures of the run, from the recordings or the logs |

pub mod binaries;
pub mod children;
pub mod endpoints;
pub mod run;
pub mod scrape;
pub mod stack;
pub mod status;
pub mod summary;

pub use run::main;
