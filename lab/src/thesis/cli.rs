//! The arguments of `teleop-lab thesis`.

use clap::Args;
use std::path::PathBuf;

/// Help text after the options.
pub const THESIS_AFTER_HELP: &str = "\
What it runs (every trial in virtual time, both station cores, the simulated world):
  1. Filter study (thesis Tables 4.3-4.4, Fig. 4.6-4.10): one eq. 4.11 sine trial in the foam,
     then offline re-estimation of the slave record with the reference estimator (λ = 0.999)
     for hc and kv, unfiltered and with 5/2 Hz filters on x, ẋ, F (PVF) or on ẋ, F only (VF).
  2. Modes study (Tables 5.2-5.5, Fig. 5.13): the palpation operator in direct, spring, kv and hc
     at 0 ms (the robot's own lag only, as in the thesis) and at 300 ms one-way, one trial per
     seed (the thesis's three trial styles).
  3. Forgetting study (Table 6.3, Fig. 6.14-6.15): foam then tissue, hc, adaptive λ with
     e_max 0.1/0.2/0.3 N against static λ 0.985/0.990/0.995. It always runs at least 60 s: the
     foam is swapped for the tissue at 30 s.

Writes DIR/thesis.md (each table beside the thesis's own numbers, and which findings are
reproduced), DIR/table_*.csv (one per table) and DIR/*.svg. The same arguments give the same
bytes. Set TELEOP_NO_PROGRESS=1 to hide the progress bar.

Examples:
  teleop-lab thesis --out thesis
  teleop-lab thesis --out quick --seeds 1 --duration-s 30";

/// `teleop-lab thesis`.
#[derive(Debug, Clone, Args)]
pub struct ThesisArgs {
    /// Output folder (created): thesis.md, one CSV per table and the SVG figures.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Trials per condition of the modes and forgetting studies, seeds 1..=N (the thesis ran
    /// three trials of different motion styles per mode; here the seed varies the strokes).
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub seeds: u64,
    /// Length of each trial, s (the forgetting study runs at least 60 s). The palpation
    /// operator needs ~10 s to reach 2.9 N before palpation begins, so keep it above ~15 s.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub duration_s: f64,
}
