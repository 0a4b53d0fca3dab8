//! # teleop-supervisor — child processes, started, watched and stopped
//!
//! One job: run a program as a child the way the lab's live runs (`teleop-lab demo`, `soak`,
//! `sweep --live`) and the end-to-end tests (`teleop-tests`) need it, written once:
//!
//! - [`Spec`] says what to start: program, arguments, working directory, environment, a stdin
//!   pipe or not, a log file, how many lines of each stream to keep ([`Keep`]), which lines to
//!   watch for ([`Watch`]: the first or the last line a predicate accepts), and whether the
//!   child gets a process group of its own and dies with its parent;
//! - [`Process`] is the running child: two reader threads take its stdout and stderr line by
//!   line (appending each to the log file, flushed per line, so `tail -f` follows it), keep
//!   what the [`Spec`] asks and note the watched lines. [`Process::wait_for`] and
//!   [`Process::wait_watched`] wait for a line with a deadline (and a cancel flag);
//!   [`Process::interrupt`] sends SIGINT, [`Process::finish`] waits for the end and kills the
//!   child at a deadline, [`Process::kill`] kills it now. A child still running when its
//!   [`Process`] is dropped is killed and reaped, so a failing caller leaves nothing behind.
//!
//! Nothing is kept in memory beyond what the [`Spec`] asks, however long the child runs.

#![warn(missing_docs)]

mod os;
mod output;
pub mod process;
pub mod spec;

#[cfg(target_os = "linux")]
pub use os::pid_alive;
pub use process::{Ended, Process, SpawnError, WaitEnd};
pub use spec::{Keep, Spec, Stream, Watch, WatchKind};
