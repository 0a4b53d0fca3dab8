//! One module per offline or virtual-time subcommand; each takes its parsed arguments and does
//! the whole job. The live ones (`demo`, `soak`, `sweep --live`) are in [`crate::live`].

pub mod analyze;
pub mod estimate;
pub mod export;
pub mod fit;
pub mod keygen;
pub mod merge;
pub mod recover;
pub mod run;
pub mod sweep;
pub mod synth;
pub mod thesis;
