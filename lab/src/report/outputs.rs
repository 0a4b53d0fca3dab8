//! The files of a sweep directory: `results.csv`, the aggregate figures (per environment,
//! prediction RMSE and passivity against delay) and `report.md`, written in that order so the
//! report links the figures.

use super::markdown::{write_report, ReportExtras};
use super::plots::plot_metric_vs_delay;
use super::results_csv::write_results;
use super::stats::{envs, Metric};
use super::ReportError;
use crate::summary::TrialSummary;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The results file's name inside a sweep directory.
pub const RESULTS_FILE: &str = "results.csv";

/// The aggregate figures: (file-name prefix, metric), one SVG per environment each.
pub const AGGREGATE_FIGURES: [(&str, Metric); 2] = [
    ("rmse_vs_delay", Metric::PredictionRmse),
    ("passivity_vs_delay", Metric::PassivityMin),
];

/// A file-name-safe version of each environment name, distinct for distinct names: characters
/// other than ASCII letters, digits, `-`, `_` and `.` become `_`, and a name that would clash
/// with an earlier one (in sorted order) gets `-2`, `-3`, ….
pub fn env_file_stems<'a>(envs: &[&'a str]) -> Vec<(&'a str, String)> {
    let mut used = BTreeSet::new();
    let mut out = Vec::new();
    for env in envs {
        let mut base: String = env
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        if base.is_empty() || base.starts_with('.') {
            base.insert(0, '_');
        }
        let mut stem = base.clone();
        let mut k = 2;
        while !used.insert(stem.clone()) {
            stem = format!("{base}-{k}");
            k += 1;
        }
        out.push((*env, stem));
    }
    out
}

/// Writes the aggregate figures of `rows` into `dir`; returns their paths.
pub fn write_aggregate_plots(
    dir: &Path,
    rows: &[TrialSummary],
) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    for (env, stem) in env_file_stems(&envs(rows)) {
        for (prefix, metric) in AGGREGATE_FIGURES {
            let path = dir.join(format!("{prefix}_{stem}.svg"));
            plot_metric_vs_delay(&path, rows, env, metric)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// Writes `dir/results.csv`, the aggregate figures and `dir/report.md` (creating `dir`);
/// returns the paths written, report last.
pub fn write_sweep_outputs(
    dir: &Path,
    rows: &[TrialSummary],
    extras: &ReportExtras,
) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| ReportError::io("create directory", dir, e))?;
    let results = dir.join(RESULTS_FILE);
    write_results(&results, rows)?;
    let mut written = vec![results];
    written.extend(write_aggregate_plots(dir, rows)?);
    written.push(write_report(dir, rows, extras)?);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_stems_are_safe_and_distinct() {
        let s = env_file_stems(&["a b", "a_b", "foam", "../x", ""]);
        let stems: Vec<&str> = s.iter().map(|(_, s)| s.as_str()).collect();
        assert_eq!(stems, ["a_b", "a_b-2", "foam", "_.._x", "_"]);
    }
}
