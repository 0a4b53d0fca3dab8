//! # Sweeps
//!
//! The machinery behind `teleop-lab sweep` and `teleop-lab merge`:
//!
//! - [`plan`]: the deterministic trial list (env × mode × delay × seed, then the
//!   uplink-comparison trials) and its round-robin shards.
//! - [`pool`]: running the trials on `--jobs` threads, results in list order.
//! - [`figures`]: the per-trial detail figures (force–indentation, force–time, parameters).
//! - [`targets`]: the acceptance targets, judged from the rows.
//! - [`settings`]: `sweep.json`, which lets `merge` check and report shards exactly as the
//!   unsharded sweep would.
//! - [`setup`]: a validated invocation ([`setup::Sweep`]) and the preparation of its
//!   directory, shared with `sweep --live` (`crate::live::sweep`, the same grid over the real
//!   processes in real time).
//!
//! A sweep directory holds `results.csv`, `report.md`, the SVG figures, `sweep.json`,
//! `timing.txt` (wall-clock figures, kept out of the byte-identical report) and, with
//! `--compare-uplink`, `uplink/` with the comparison trials' own `results.csv` and report.

pub mod figures;
pub mod plan;
pub mod pool;
pub mod settings;
pub mod setup;
pub mod targets;

use crate::report::markdown::fmt_sig;
use crate::report::{ReportError, ReportExtras, REPORT_FILE, RESULTS_FILE};
use crate::summary::TrialSummary;
use crate::InputError;
use anyhow::Context;
use settings::SweepSettings;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The folder of the uplink-comparison trials inside a sweep directory.
pub const UPLINK_DIR: &str = "uplink";
/// The wall-clock figures' file.
pub const TIMING_FILE: &str = "timing.txt";

/// The prefixes of every SVG a sweep writes (detail and aggregate figures).
const SWEEP_SVG_PREFIXES: [&str; 5] = [
    "force_indentation_",
    "force_time_",
    "params_",
    "rmse_vs_delay_",
    "passivity_vs_delay_",
];

/// Checks that `out` can take a sweep's files: it does not exist, is an empty directory, or is
/// an earlier sweep's directory (it holds `sweep.json`). Anything else is refused, because the
/// report lists every SVG beside it. `arg` names the option in errors.
pub fn check_out_dir(arg: &str, out: &Path) -> Result<(), InputError> {
    let bad = |why: &str| {
        InputError::whole(
            arg,
            format!("`{}`, {why}", out.display()),
            "a new or empty directory, or the directory of an earlier sweep (with sweep.json)",
        )
    };
    match std::fs::metadata(out) {
        Err(_) => Ok(()),
        Ok(m) if !m.is_dir() => Err(bad("which is not a directory")),
        Ok(_) => {
            if out.join(settings::MANIFEST_FILE).is_file() {
                return Ok(());
            }
            let empty = std::fs::read_dir(out)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false);
            if empty {
                Ok(())
            } else {
                Err(bad("a non-empty directory without sweep.json"))
            }
        }
    }
}

/// Removes the files an earlier sweep or merge left in `out` (only those: results, report,
/// manifest, timing, the sweep's SVGs and the uplink folder's), so that the new report lists
/// only the new figures. Does nothing when `out` holds no `sweep.json`.
pub fn clear_old_outputs(out: &Path) -> anyhow::Result<()> {
    if !out.join(settings::MANIFEST_FILE).is_file() {
        return Ok(());
    }
    for dir in [out.to_path_buf(), out.join(UPLINK_DIR)] {
        let Ok(list) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in list {
            let entry = entry.with_context(|| format!("cannot list {}", dir.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let ours = [
                RESULTS_FILE,
                REPORT_FILE,
                TIMING_FILE,
                settings::MANIFEST_FILE,
            ]
            .contains(&name.as_str())
                || (name.ends_with(".svg")
                    && SWEEP_SVG_PREFIXES.iter().any(|p| name.starts_with(p)));
            if ours && entry.file_type().is_ok_and(|t| t.is_file()) {
                let path = entry.path();
                std::fs::remove_file(&path)
                    .with_context(|| format!("cannot remove the old {}", path.display()))?;
            }
        }
    }
    // The uplink folder goes if nothing else is in it.
    let _ = std::fs::remove_dir(out.join(UPLINK_DIR));
    Ok(())
}

/// `path` made absolute and, where it exists, canonical (for comparing directories).
pub fn normalized(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    })
}

/// The main report's title, notes and targets.
pub fn report_extras(
    settings: &SweepSettings,
    rows: &[TrialSummary],
    uplink_rows: &[TrialSummary],
) -> ReportExtras {
    let envs: Vec<&str> = settings.envs.iter().map(|e| e.name.as_str()).collect();
    let mut notes = settings.notes();
    let (main, compare) = settings.planned_trials();
    let have = rows.len() + uplink_rows.len();
    if have < main + compare {
        notes.insert(
            0,
            format!(
                "**Partial results:** {have} of the sweep's {} trials (one shard, or a merge \
                 with shards missing); the targets are judged on these trials only. Join all \
                 shards with `teleop-lab merge`.",
                main + compare
            ),
        );
    }
    ReportExtras {
        title: Some(format!(
            "teleop-lab sweep: {} ({} operator)",
            envs.join(", "),
            settings.operator
        )),
        notes,
        targets: targets::targets(settings, rows, uplink_rows),
    }
}

/// The uplink folder's title and notes (its comparison is judged in the main report).
pub fn uplink_extras(settings: &SweepSettings) -> ReportExtras {
    let policy = settings.compare_uplink.as_deref().unwrap_or("?");
    ReportExtras {
        title: Some(format!("teleop-lab sweep: hc with uplink `{policy}`")),
        notes: vec![format!(
            "The hc trials of the sweep in `..`, run again with uplink `{policy}` instead of \
             `{}`. The comparison is judged in the targets of [../report.md](../report.md).",
            settings.uplink
        )],
        targets: Vec::new(),
    }
}

/// A report-layer error as the command returns it: bad input (a malformed results.csv, a trial
/// in two shards) becomes an [`InputError`], so the binary exits with status 2.
pub fn report_err(e: ReportError) -> anyhow::Error {
    match e {
        ReportError::Input(i) => (*i).into(),
        ReportError::Duplicate(d) => InputError::whole(
            "merge",
            d.to_string(),
            "each trial in exactly one shard (were two folders run with the same --shard, \
             or a shard given twice?)",
        )
        .into(),
        other => other.into(),
    }
}

fn fmt_ms(ms: f64) -> String {
    if ms >= 10_000.0 {
        format!("{} s", fmt_sig(ms / 1000.0, 4))
    } else {
        format!("{} ms", fmt_sig(ms, 4))
    }
}

/// `timing.txt` and the line printed on stderr. `scope` says what the rows are; `run` is the
/// sweep's wall time and jobs (absent for a merge, whose rows carry only per-trial times).
pub fn timing_text(
    scope: &str,
    rows: &[TrialSummary],
    run: Option<(Duration, usize)>,
) -> (String, String) {
    let walls: Vec<f64> = rows
        .iter()
        .map(|t| t.wall_ms)
        .filter(|w| w.is_finite())
        .collect();
    let sum: f64 = walls.iter().sum();
    let mean = if walls.is_empty() {
        f64::NAN
    } else {
        sum / walls.len() as f64
    };
    let min = walls.iter().copied().fold(f64::INFINITY, f64::min);
    let max = walls.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut text = String::from(
        "teleop-lab sweep: wall-clock times (kept out of report.md, which is identical for \
         identical inputs)\n",
    );
    text.push_str(&format!("trials: {scope}\n"));
    let mean_text = if walls.is_empty() {
        "—".to_string()
    } else {
        fmt_ms(mean)
    };
    let line = match run {
        Some((elapsed, jobs)) => {
            let secs = elapsed.as_secs_f64();
            text.push_str(&format!("jobs: {jobs}\n"));
            text.push_str(&format!(
                "sweep wall time: {} s (trials, figures and report)\n",
                fmt_sig(secs, 4)
            ));
            if secs > 0.0 && !rows.is_empty() {
                text.push_str(&format!(
                    "throughput: {} trials/s\n",
                    fmt_sig(rows.len() as f64 / secs, 4)
                ));
            }
            format!(
                "sweep wall time {} s for {scope} on {jobs} jobs; {mean_text} per trial on \
                 average (timing.txt)",
                fmt_sig(secs, 4)
            )
        }
        None => format!(
            "merged {scope}; {mean_text} per trial on average, {} of trial time in all \
             (timing.txt)",
            fmt_ms(sum)
        ),
    };
    if walls.is_empty() {
        text.push_str("per-trial wall time: no trials\n");
    } else {
        text.push_str(&format!(
            "per-trial wall time (wall_ms of results.csv): mean {}, min {}, max {}, sum {}\n",
            fmt_ms(mean),
            fmt_ms(min),
            fmt_ms(max),
            fmt_ms(sum)
        ));
    }
    (text, line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_dirs_are_checked_and_old_outputs_cleared_but_nothing_else() {
        let tmp = tempfile::tempdir().unwrap();
        let fresh = tmp.path().join("fresh");
        check_out_dir("--out", &fresh).unwrap();
        std::fs::create_dir(&fresh).unwrap();
        check_out_dir("--out", &fresh).unwrap();
        std::fs::write(fresh.join("notes.txt"), "mine").unwrap();
        let e = check_out_dir("--out", &fresh).unwrap_err().to_string();
        assert!(e.starts_with("--out: found `"), "{e}");
        assert!(e.contains("non-empty directory without sweep.json"), "{e}");
        let file = fresh.join("notes.txt");
        assert!(check_out_dir("--out", &file)
            .unwrap_err()
            .to_string()
            .contains("not a directory"));

        for f in [
            "sweep.json",
            "results.csv",
            "report.md",
            "timing.txt",
            "force_time_foam_hc_300ms.svg",
            "rmse_vs_delay_foam.svg",
            "mine.svg",
        ] {
            std::fs::write(fresh.join(f), "x").unwrap();
        }
        std::fs::create_dir(fresh.join("uplink")).unwrap();
        std::fs::write(fresh.join("uplink/results.csv"), "x").unwrap();
        check_out_dir("--out", &fresh).unwrap();
        clear_old_outputs(&fresh).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&fresh)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, ["mine.svg", "notes.txt"]);
    }
}
