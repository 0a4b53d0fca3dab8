//! Merging the shards of one sweep: each shard directory holds a `results.csv`; the merge checks
//! that no trial appears twice, sorts the rows canonically and regenerates the outputs.

use super::markdown::ReportExtras;
use super::order::sort_trials;
use super::outputs::{write_sweep_outputs, RESULTS_FILE};
use super::results_csv::read_results_numbered;
use super::{DuplicateTrial, ReportError};
use crate::io::fmt_f64;
use crate::summary::TrialSummary;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What a merge produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    /// All trials, in canonical order (env, mode, delay, seed).
    pub rows: Vec<TrialSummary>,
    /// The files written: `results.csv`, the aggregate figures, `report.md`.
    pub written: Vec<PathBuf>,
}

/// Merges `DIR/results.csv` of every shard directory in `dirs` into `out` (created if needed):
/// `out/results.csv`, the aggregate SVG figures and `out/report.md` without target checks.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged, ReportError> {
    merge_with(dirs, out, |_| ReportExtras::default())
}

/// Like [`merge`], with the report's extras (e.g. target checks) computed from the merged rows.
pub fn merge_with(
    dirs: &[PathBuf],
    out: &Path,
    extras: impl FnOnce(&[TrialSummary]) -> ReportExtras,
) -> Result<Merged, ReportError> {
    let rows = read_shards(dirs)?;
    let extras = extras(&rows);
    let written = write_sweep_outputs(out, &rows, &extras)?;
    Ok(Merged { rows, written })
}

/// The trials of all shards, checked for duplicates and sorted canonically. Nothing is written.
pub fn read_shards(dirs: &[PathBuf]) -> Result<Vec<TrialSummary>, ReportError> {
    if dirs.is_empty() {
        return Err(ReportError::NoInput(
            "merge needs at least one shard directory".to_string(),
        ));
    }
    type Key = (String, u64, u64, String);
    let mut seen: HashMap<Key, (PathBuf, usize)> = HashMap::new();
    let mut rows = Vec::new();
    for dir in dirs {
        let file = dir.join(RESULTS_FILE);
        for (line, row) in read_results_numbered(&file)? {
            let key = (
                row.mode.clone(),
                (row.delay_ms + 0.0).to_bits(),
                row.seed,
                row.env.clone(),
            );
            if let Some((first_file, first_line)) = seen.get(&key) {
                return Err(ReportError::Duplicate(Box::new(DuplicateTrial {
                    mode: row.mode,
                    delay_ms: fmt_f64(row.delay_ms),
                    seed: row.seed,
                    env: row.env,
                    first_file: first_file.clone(),
                    first_line: *first_line,
                    second_file: file,
                    second_line: line,
                })));
            }
            seen.insert(key, (file.clone(), line));
            rows.push(row);
        }
    }
    sort_trials(&mut rows);
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::markdown::TargetCheck;
    use crate::report::results_csv::{read_results, write_results};
    use crate::report::testutil::trial;

    fn shard(root: &Path, name: &str, rows: &[TrialSummary]) -> PathBuf {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        write_results(&dir.join("results.csv"), rows).unwrap();
        dir
    }

    fn key(t: &TrialSummary) -> (String, String, f64, u64) {
        (t.env.clone(), t.mode.clone(), t.delay_ms, t.seed)
    }

    #[test]
    fn merges_shards_sorted_and_regenerates_report_and_figures() {
        let tmp = tempfile::tempdir().unwrap();
        let a = shard(
            tmp.path(),
            "a",
            &[
                trial("auto", 150.0, 1, "tissue"),
                trial("wave", 50.0, 2, "foam"),
                trial("direct", 1000.0, 1, "foam"),
            ],
        );
        let b = shard(
            tmp.path(),
            "b",
            &[
                trial("wave", 50.0, 1, "foam"),
                trial("direct", 150.0, 1, "foam"),
                trial("spring", 0.0, 1, "foam"),
                trial("kv", 150.0, 1, "foam"),
                trial("hc", 150.0, 1, "foam"),
            ],
        );
        let out = tmp.path().join("merged");
        let m = merge(&[a, b], &out).unwrap();
        let order: Vec<_> = m.rows.iter().map(key).collect();
        let want = vec![
            ("foam".into(), "direct".into(), 150.0, 1),
            ("foam".into(), "direct".into(), 1000.0, 1),
            ("foam".into(), "spring".into(), 0.0, 1),
            ("foam".into(), "kv".into(), 150.0, 1),
            ("foam".into(), "hc".into(), 150.0, 1),
            ("foam".into(), "wave".into(), 50.0, 1),
            ("foam".into(), "wave".into(), 50.0, 2),
            ("tissue".into(), "auto".into(), 150.0, 1),
        ];
        assert_eq!(order, want);
        // The merged file holds the same rows in the same order.
        let back: Vec<_> = read_results(&out.join("results.csv"))
            .unwrap()
            .iter()
            .map(key)
            .collect();
        assert_eq!(back, want);
        for f in [
            "rmse_vs_delay_foam.svg",
            "rmse_vs_delay_tissue.svg",
            "passivity_vs_delay_foam.svg",
            "passivity_vs_delay_tissue.svg",
        ] {
            let svg = std::fs::read_to_string(out.join(f)).unwrap();
            assert!(svg.starts_with("<svg"), "{f}");
        }
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("- Trials: 8"));
        assert!(md.contains("(rmse_vs_delay_tissue.svg)"));
        assert_eq!(m.written.len(), 6);
        assert_eq!(m.written.last().unwrap(), &out.join("report.md"));
    }

    #[test]
    fn merging_twice_gives_identical_bytes_and_extras_see_the_merged_rows() {
        let tmp = tempfile::tempdir().unwrap();
        let a = shard(tmp.path(), "a", &[trial("hc", 150.0, 1, "foam")]);
        let b = shard(tmp.path(), "b", &[trial("hc", 150.0, 2, "foam")]);
        let (o1, o2) = (tmp.path().join("o1"), tmp.path().join("o2"));
        let extras = |rows: &[TrialSummary]| ReportExtras {
            targets: vec![TargetCheck {
                name: "two trials".into(),
                figure: rows.len().to_string(),
                target: "2".into(),
                met: rows.len() == 2,
                not_run: false,
            }],
            ..Default::default()
        };
        merge_with(&[a.clone(), b.clone()], &o1, extras).unwrap();
        merge_with(&[b, a], &o2, extras).unwrap();
        for f in ["results.csv", "report.md", "rmse_vs_delay_foam.svg"] {
            assert_eq!(
                std::fs::read(o1.join(f)).unwrap(),
                std::fs::read(o2.join(f)).unwrap(),
                "{f} depends only on the rows, not the shard order"
            );
        }
        let md = std::fs::read_to_string(o1.join("report.md")).unwrap();
        assert!(md.contains("| two trials | met | 2 | 2 |"), "{md}");
    }

    #[test]
    fn a_duplicate_trial_names_both_files_and_lines_and_writes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let a = shard(
            tmp.path(),
            "a",
            &[trial("kv", 50.0, 1, "foam"), trial("kv", 150.0, 7, "foam")],
        );
        let b = shard(
            tmp.path(),
            "b",
            &[trial("hc", 150.0, 7, "foam"), trial("kv", 150.0, 7, "foam")],
        );
        let out = tmp.path().join("out");
        let e = merge(&[a.clone(), b.clone()], &out).unwrap_err();
        let ReportError::Duplicate(d) = &e else {
            panic!("{e:?}")
        };
        assert_eq!(
            **d,
            DuplicateTrial {
                mode: "kv".into(),
                delay_ms: "150".into(),
                seed: 7,
                env: "foam".into(),
                first_file: a.join("results.csv"),
                first_line: 3,
                second_file: b.join("results.csv"),
                second_line: 3,
            }
        );
        let msg = e.to_string();
        assert!(
            msg.contains("a/results.csv line 3") && msg.contains("b/results.csv line 3"),
            "{msg}"
        );
        assert!(!out.exists(), "nothing written on error");

        // Within one shard, too.
        let c = shard(
            tmp.path(),
            "c",
            &[trial("wave", 0.0, 1, "foam"), trial("wave", 0.0, 1, "foam")],
        );
        let e = merge(&[c], &out).unwrap_err();
        let ReportError::Duplicate(d) = &e else {
            panic!("{e:?}")
        };
        assert_eq!((d.first_line, d.second_line), (2, 3));
        assert_eq!(d.first_file, d.second_file);
    }

    #[test]
    fn missing_or_bad_shards_and_no_shards_are_errors() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        assert!(matches!(merge(&[], &out), Err(ReportError::NoInput(_))));
        let e = merge(&[tmp.path().join("nope")], &out).unwrap_err();
        assert!(e.to_string().contains("nope/results.csv"), "{e}");
        let bad = tmp.path().join("bad");
        std::fs::create_dir(&bad).unwrap();
        std::fs::write(bad.join("results.csv"), "mode\n").unwrap();
        let e = merge(&[bad], &out).unwrap_err();
        assert!(matches!(e, ReportError::Input(_)), "{e}");
        assert!(e.to_string().contains("bad/results.csv, line 1"), "{e}");
    }
}
