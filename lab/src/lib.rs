//! # teleop-lab — the laboratory
//!
//! One job: run the station code and the numerics offline, for experiments and reports:
//! offline estimation (`estimate`), prediction-error analysis (`analyze`), the optimal solution
//! (`fit`) and synthetic records (`synth`); virtual-time runs of the very same station cores
//! (`run`), latency sweeps over many of them (`sweep`, [`sweep`]) and the merge of a sweep's
//! shards (`merge`).
//!
//! Live orchestration — `demo`, `soak` and `sweep --live` over the real processes — is
//! [`live`], a tree of its own: the virtual-time modules ([`trial`], [`sweep`], [`report`],
//! [`thesis`], [`io`]) never import it.
//!
//! The binary `teleop-lab` is a thin shell over this library: `main` parses arguments
//! ([`cli`]), each offline or virtual-time command lives in [`cmd`], the live ones in
//! [`live`]; all file formats live in [`io`]. Library modules never import [`cmd`], and the
//! top-level modules import each other without cycles.

pub mod cli;
pub mod cmd;
pub mod envspec;
pub mod io;
pub mod live;
pub mod mcap_read;
pub mod report;
pub mod run;
pub mod summary;
pub mod sweep;
pub mod thesis;
pub mod trajectory;
pub mod trial;

pub use io::InputError;
