//! The arguments of `teleop-lab soak` (the command is `crate::live::soak`).

use clap::Args;
use std::path::PathBuf;

/// The soak's options.
#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    /// How long the session runs, minutes.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// One-way delay of the relay in each direction, ms.
    #[arg(long, default_value_t = 300.0)]
    pub delay_ms: f64,
    /// Loss probability of the relay in each direction, 0–1.
    #[arg(long, default_value_t = 0.05)]
    pub loss: f64,
    /// Feedback mode of both stations.
    #[arg(long, default_value = "hc")]
    pub mode: String,
    /// The trial seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seconds between two memory samples.
    #[arg(long, default_value_t = 5.0)]
    pub sample_every_s: f64,
    /// Seconds of warm-up: memory growth is judged from the first sample after it.
    #[arg(long, default_value_t = 30.0)]
    pub warmup_s: f64,
    /// The largest acceptable growth of any child's resident memory, MiB.
    #[arg(long, default_value_t = 8.0)]
    pub max_growth_mib: f64,
    /// Where the logs and soak.json go (default runs/soak-UNIXTIME).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A certificate folder to use (default: fresh ones in DIR/certs).
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
}
