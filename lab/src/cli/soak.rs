//! The arguments of `teleop-lab soak` (the command is `crate::live::soak`).

use super::{parse_ms, parse_probability};
use clap::Args;
use std::path::PathBuf;

/// The default length of a soak, s (10 min).
pub const DEFAULT_DURATION_S: f64 = 600.0;

/// The soak's options.
#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    /// How long the session runs, s. [default: 600]
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// The old spelling: how long the session runs, minutes (`--minutes 10` is
    /// `--duration-s 600`).
    #[arg(long, value_name = "MIN", hide = true, conflicts_with = "duration_s")]
    pub minutes: Option<f64>,
    /// One-way delay of the relay in each direction, ms.
    #[arg(long, value_name = "MS", default_value_t = 300.0, value_parser = parse_ms)]
    pub delay_ms: f64,
    /// Loss probability of the relay in each direction: a fraction (0.05) or a percentage
    /// (5%).
    #[arg(long, value_name = "FRACTION", default_value_t = 0.05, value_parser = parse_probability)]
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

impl SoakArgs {
    /// How long the session runs, s: --duration-s, else --minutes × 60, else 600; with the
    /// option's name for error messages.
    pub fn duration_s(&self) -> (&'static str, f64) {
        match (self.duration_s, self.minutes) {
            (Some(s), _) => ("--duration-s", s),
            (None, Some(m)) => ("--minutes", m * 60.0),
            (None, None) => ("--duration-s", DEFAULT_DURATION_S),
        }
    }
}
