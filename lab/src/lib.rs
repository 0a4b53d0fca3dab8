//! # teleop-lab — the laboratory
//!
//! One job: run the station code and the numerics offline, for experiments and reports. Today:
//! offline estimation (`estimate`), prediction-error analysis (`analyze`), the optimal solution
//! (`fit`) and synthetic records (`synth`); virtual-time runs of the very same station cores
//! (`run`), latency sweeps over many of them (`sweep`, [`sweep`]) and the merge of a sweep's
//! shards (`merge`).
//!
//! The binary `teleop-lab` is a thin shell over this library: `main` parses arguments, each
//! command lives in [`cmd`], and all file formats live in [`io`].

pub mod cli;
pub mod cmd;
pub mod demo;
pub mod envspec;
pub mod io;
pub mod live;
pub mod mcap_read;
pub mod report;
pub mod summary;
pub mod sweep;
pub mod thesis;
pub mod trajectory;
pub mod trial;

pub use io::InputError;
