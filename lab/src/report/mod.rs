//! # Reports
//!
//! What a sweep leaves behind, and how shards of one sweep are merged:
//!
//! - [`results_csv`]: `results.csv`, one [`TrialSummary`](crate::summary::TrialSummary) per
//!   row, written at full precision and read back with every cell validated.
//! - [`markdown`]: `report.md`, target checks (met or **MISSED**), coverage, mean ± std over
//!   seeds per (env, mode, delay), links to the figures; byte-identical for the same input.
//! - [`plots`]: SVG figures (plotters, embedded DejaVu Sans): a metric against delay per mode,
//!   force–indentation, force–time, estimated parameters and λ over time.
//! - [`series`]: the time series the plots take.
//! - [`outputs`]: all files of a sweep directory at once; [`merge`](mod@merge): shards of one
//!   sweep into one directory.
//! - [`progress`]: the sweep's progress bar on stderr.
//! - [`stats`] and [`order`]: aggregation over seeds and the canonical row order.
//!
//! Every failure is a [`ReportError`].

mod error;
pub mod markdown;
pub mod merge;
pub mod order;
pub mod outputs;
pub mod plots;
pub mod progress;
pub mod results_csv;
pub mod series;
pub mod stats;

pub use error::{DuplicateTrial, ReportError};
pub use markdown::{render_report, write_report, ReportExtras, TargetCheck, REPORT_FILE};
pub use merge::{merge, merge_with, read_shards, Merged};
pub use order::{sort_trials, MODES};
pub use outputs::{write_aggregate_plots, write_sweep_outputs, RESULTS_FILE};
pub use plots::{
    plot_force_indentation, plot_force_time, plot_metric_vs_delay, plot_params, plot_rmse_vs_delay,
};
pub use progress::Progress;
pub use results_csv::{read_results, read_results_from_str, write_results};
pub use series::{ForceIndentation, ForceTime, ParamsTrace};
pub use stats::Metric;

use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader never sees a half-written file and a failed write leaves the old file in place.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| ReportError::io("write", path, e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ReportError::io("write", path, e)
    })
}

#[cfg(test)]
pub(crate) mod testutil {
    use crate::summary::TrialSummary;

    /// First-contact figures, distinct per seed `s`.
    pub fn first_contact(s: f64) -> crate::summary::FirstContact {
        crate::summary::FirstContact {
            unmodelled_peak_n: 0.3 + 0.01 * s,
            first_contact_peak_n: 2.9 + 0.01 * s,
            overshoot_mm: 0.1 * s,
            felt_after_s: 0.5 + s,
            palpation_surface_error_mm: 0.2,
            palpation_offset_mm: 3.0 + s,
            insertion_e_est_max_n: 0.1,
        }
    }

    /// A trial with plausible, distinct figures.
    pub fn trial(mode: &str, delay_ms: f64, seed: u64, env: &str) -> TrialSummary {
        let s = seed as f64;
        TrialSummary {
            mode: mode.to_string(),
            delay_ms,
            seed,
            env: env.to_string(),
            prediction_rmse_palpation_n: 0.1 + delay_ms / 1000.0 + 0.001 * s,
            prediction_bias_palpation_n: 0.02 - 0.001 * s,
            prediction_rmse_all_n: 0.2 + delay_ms / 1000.0 + 0.001 * s,
            estimation_rmse_n: 0.05 + 0.001 * s,
            max_force_n: 2.5 + 0.01 * s,
            rms_speed_mm_s: 10.0 + s,
            energy_absorbed_mj: 5.0 + s,
            passivity_min_mj: -0.1 * s,
            uplink_packets_per_s: 200.0,
            first_contact: first_contact(s),
            wall_ms: 100.0 + s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::TrialSummary;

    #[test]
    fn atomic_write_replaces_and_reports_missing_directories() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temp file left"
        );
        let e = write_atomic(&dir.path().join("no/such/x.txt"), b"").unwrap_err();
        assert!(e.to_string().starts_with("cannot write "), "{e}");
        let _: fn(&Path, &[TrialSummary]) -> Result<(), ReportError> = write_results;
    }
}
