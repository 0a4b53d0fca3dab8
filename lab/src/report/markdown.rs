//! `report.md`: the sweep's targets, coverage, tables of mean ± std over seeds per
//! (env, mode, delay), and links to the SVG figures beside it. Deterministic: the same rows (in
//! any order), extras and figure files give byte-identical output; nothing depends on the clock
//! and `wall_ms`, the one non-deterministic field, is not reported.

use super::order::cmp_modes;
use super::stats::{cells, envs, Metric, Stats};
use super::{write_atomic, ReportError};
use crate::io::fmt_f64;
use crate::summary::TrialSummary;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The report's file name inside its directory.
pub const REPORT_FILE: &str = "report.md";

/// One acceptance target, judged by the caller: rendered as met, **MISSED** or not run, never
/// hidden.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TargetCheck {
    /// What is checked, e.g. "HC prediction RMSE at 150 ms".
    pub name: String,
    /// The figure obtained, as the caller wants it shown, e.g. "0.084 N".
    pub figure: String,
    /// What was required, e.g. "< 0.1 N".
    pub target: String,
    /// Whether the figure meets the target.
    pub met: bool,
    /// Whether the trials the target needs were not run (then `met` is false and the figure
    /// says what to add): shown as "not run", not counted as missed.
    #[serde(default)]
    pub not_run: bool,
}

/// What the caller adds to a report besides the rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReportExtras {
    /// The level-1 heading; "teleop-lab sweep report" when `None`.
    pub title: Option<String>,
    /// Paragraphs (Markdown) printed under the title, e.g. the command line or configuration.
    pub notes: Vec<String>,
    /// The target checks, in the order given.
    pub targets: Vec<TargetCheck>,
}

/// How many missing grid combinations the coverage section lists before summarising.
const MAX_MISSING_LISTED: usize = 20;

/// Writes `dir/report.md` for `rows`, linking every `*.svg` file present in `dir` (so write the
/// figures first). Returns the report's path.
pub fn write_report(
    dir: &Path,
    rows: &[TrialSummary],
    extras: &ReportExtras,
) -> Result<PathBuf, ReportError> {
    let svgs = svg_files(dir)?;
    let path = dir.join(REPORT_FILE);
    write_atomic(&path, render_report(rows, extras, &svgs).as_bytes())?;
    Ok(path)
}

/// The names of the `*.svg` files directly in `dir`, sorted.
pub fn svg_files(dir: &Path) -> Result<Vec<String>, ReportError> {
    let list = std::fs::read_dir(dir).map_err(|e| ReportError::io("list", dir, e))?;
    let mut out = Vec::new();
    for entry in list {
        let entry = entry.map_err(|e| ReportError::io("list", dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let is_file = entry.file_type().map(|t| t.is_file()).unwrap_or(false);
        if is_file && name.ends_with(".svg") && !name.starts_with('.') {
            out.push(name.to_string());
        }
    }
    out.sort();
    Ok(out)
}

/// The text of `report.md` for `rows`, `extras` and the figure files `svgs` (names relative to
/// the report, listed in the order given).
pub fn render_report(rows: &[TrialSummary], extras: &ReportExtras, svgs: &[String]) -> String {
    let mut md = String::new();
    let w = &mut md;
    let title = extras.title.as_deref().unwrap_or("teleop-lab sweep report");
    line(w, format!("# {}", one_line(title)));
    for note in &extras.notes {
        line(w, "");
        line(w, note.trim_end());
    }

    targets_section(w, &extras.targets);
    sweep_section(w, rows);
    results_section(w, rows);
    figures_section(w, svgs);
    md
}

fn line(w: &mut String, s: impl AsRef<str>) {
    w.push_str(s.as_ref());
    w.push('\n');
}

fn targets_section(w: &mut String, targets: &[TargetCheck]) {
    line(w, "");
    line(w, "## Targets");
    line(w, "");
    if targets.is_empty() {
        line(w, "No target checks were supplied with these results.");
        return;
    }
    let not_run = targets.iter().filter(|t| t.not_run).count();
    let judged = targets.len() - not_run;
    let missed: Vec<&TargetCheck> = targets.iter().filter(|t| !t.met && !t.not_run).collect();
    let not_run_note = match not_run {
        0 => String::new(),
        n => format!(
            " {n} of {} targets not run (their trials are not in these results; the table \
             says what to add).",
            targets.len()
        ),
    };
    if judged == 0 {
        line(w, format!("No target was run.{not_run_note}"));
    } else if missed.is_empty() && not_run == 0 {
        line(w, format!("All {judged} targets met."));
    } else if missed.is_empty() {
        line(
            w,
            format!("All {judged} targets run were met.{not_run_note}"),
        );
    } else {
        let names: Vec<String> = missed.iter().map(|t| one_line(&t.name)).collect();
        line(
            w,
            format!(
                "**{} of {judged} targets{} MISSED:** {}.{not_run_note}",
                missed.len(),
                if not_run == 0 { "" } else { " run" },
                names.join("; ")
            ),
        );
    }
    line(w, "");
    line(w, "| target | status | figure | required |");
    line(w, "|---|---|---:|---:|");
    for t in targets {
        let status = if t.not_run {
            "not run"
        } else if t.met {
            "met"
        } else {
            "**MISSED**"
        };
        line(
            w,
            format!(
                "| {} | {status} | {} | {} |",
                cell(&t.name),
                cell(&t.figure),
                cell(&t.target)
            ),
        );
    }
}

fn sweep_section(w: &mut String, rows: &[TrialSummary]) {
    line(w, "");
    line(w, "## Sweep");
    line(w, "");
    if rows.is_empty() {
        line(w, "No trials.");
        return;
    }
    let env_list = envs(rows);
    let mut modes: Vec<&str> = rows.iter().map(|t| t.mode.as_str()).collect();
    modes.sort_by(|a, b| cmp_modes(a, b));
    modes.dedup();
    let mut delays: Vec<f64> = rows.iter().map(|t| t.delay_ms + 0.0).collect();
    delays.sort_by(f64::total_cmp);
    delays.dedup();
    let seeds: BTreeSet<u64> = rows.iter().map(|t| t.seed).collect();

    line(w, format!("- Trials: {}", rows.len()));
    let per_env: Vec<String> = env_list
        .iter()
        .map(|e| {
            let n = rows.iter().filter(|t| t.env == *e).count();
            format!("{} ({n})", code(e))
        })
        .collect();
    line(
        w,
        format!("- Environments (trials): {}", per_env.join(", ")),
    );
    let mode_names: Vec<String> = modes.iter().map(|m| code(m)).collect();
    line(w, format!("- Modes: {}", mode_names.join(", ")));
    let delay_names: Vec<String> = delays.iter().map(|d| fmt_f64(*d)).collect();
    line(
        w,
        format!("- One-way delays (ms): {}", delay_names.join(", ")),
    );
    let seed_names: Vec<String> = seeds.iter().map(u64::to_string).collect();
    line(w, format!("- Seeds: {}", seed_names.join(", ")));

    // Coverage of the full grid env × mode × delay × seed.
    let present: BTreeSet<(&str, usize, u64, u64)> = rows
        .iter()
        .map(|t| {
            let mi = modes.iter().position(|m| *m == t.mode).unwrap_or(0);
            (t.env.as_str(), mi, (t.delay_ms + 0.0).to_bits(), t.seed)
        })
        .collect();
    let grid = env_list.len() * modes.len() * delays.len() * seeds.len();
    let mut missing = Vec::new();
    for e in &env_list {
        for (mi, m) in modes.iter().enumerate() {
            for d in &delays {
                for s in &seeds {
                    if !present.contains(&(*e, mi, d.to_bits(), *s)) {
                        missing.push(format!(
                            "{} {} {} ms seed {s}",
                            code(e),
                            code(m),
                            fmt_f64(*d)
                        ));
                    }
                }
            }
        }
    }
    if missing.is_empty() {
        line(
            w,
            format!("- Coverage: the full grid, env × mode × delay × seed ({grid} trials)."),
        );
    } else {
        line(
            w,
            format!(
                "- Coverage: **incomplete**: {} of the {grid} env × mode × delay × seed \
                 combinations have no trial:",
                missing.len()
            ),
        );
        for m in missing.iter().take(MAX_MISSING_LISTED) {
            line(w, format!("  - {m}"));
        }
        if missing.len() > MAX_MISSING_LISTED {
            line(
                w,
                format!("  - … and {} more", missing.len() - MAX_MISSING_LISTED),
            );
        }
    }
}

fn results_section(w: &mut String, rows: &[TrialSummary]) {
    line(w, "");
    line(w, "## Results");
    line(w, "");
    line(
        w,
        "Mean ± sample standard deviation over seeds for each (env, mode, delay); `seeds` is \
         the number of trials. A value marked (k/n) is over the k of n seeds where it could be \
         computed; — means none could. Passive ⇔ passivity min E(t) ≥ −0.05 mJ (what the \
         encoder cannot resolve).",
    );
    let all = cells(rows);
    for env in envs(rows) {
        line(w, "");
        line(w, format!("### Environment {}", code(env)));
        line(w, "");
        let mut header = "| mode | delay (ms) | seeds |".to_string();
        let mut rule = "|---|---:|---:|".to_string();
        for m in Metric::REPORTED {
            let _ = write!(header, " {} ({}) |", m.label(), m.unit());
            rule.push_str("---:|");
        }
        line(w, header);
        line(w, rule);
        for c in all.iter().filter(|c| c.env == env) {
            let mut row = format!(
                "| {} | {} | {} |",
                cell(c.mode),
                fmt_f64(c.delay_ms),
                c.trials.len()
            );
            for m in Metric::REPORTED {
                let _ = write!(row, " {} |", mean_std(&c.stats(m)));
            }
            line(w, row);
        }
    }
}

fn figures_section(w: &mut String, svgs: &[String]) {
    line(w, "");
    line(w, "## Figures");
    line(w, "");
    if svgs.is_empty() {
        line(w, "No figures.");
        return;
    }
    for name in svgs {
        line(w, format!("- [{}]({})", cell(name), url(name)));
    }
    for name in svgs {
        line(w, "");
        line(w, format!("![{}]({})", cell(name), url(name)));
    }
}

/// "mean ± std": the std to 2 significant digits and the mean to the same decimal place (but
/// to at least 2 and at most 6 significant digits); with fewer than two finite values the mean
/// alone to 4 significant digits. "(k/n)" is added when only k of the n values were finite, and
/// "—" stands for no finite value. Magnitudes outside 1e-4..1e6 are written in scientific
/// notation.
pub fn mean_std(s: &Stats) -> String {
    if s.finite == 0 {
        return "—".to_string();
    }
    let mut out = if s.finite < 2 || !s.std.is_finite() {
        fmt_sig(s.mean, 4)
    } else if s.std == 0.0 {
        format!("{} ± 0", fmt_sig(s.mean, 4))
    } else {
        let fixed = |v: f64| v == 0.0 || (1e-4..1e6).contains(&v.abs());
        if fixed(s.mean) && fixed(s.std) {
            let mut d = sig_decimals(s.std, 2);
            if s.mean != 0.0 {
                d = d.clamp(sig_decimals(s.mean, 2), sig_decimals(s.mean, 6));
            }
            if d >= 0 {
                let d = d as usize;
                format!("{:.d$} ± {:.d$}", s.mean, s.std)
            } else {
                // Round to tens, hundreds, …: 141.4 to 2 significant digits is 140.
                let unit = 10f64.powi(-d);
                let r = |v: f64| (v / unit).round() * unit + 0.0;
                format!("{:.0} ± {:.0}", r(s.mean), r(s.std))
            }
        } else {
            format!("{} ± {}", fmt_sig(s.mean, 4), fmt_sig(s.std, 2))
        }
    };
    if s.finite < s.n {
        let _ = write!(out, " ({}/{})", s.finite, s.n);
    }
    out
}

/// The decimal exponent of `v` once rounded to `sig` significant digits (`v` finite, non-zero).
fn decimal_exponent(v: f64, sig: usize) -> i32 {
    let sci = format!("{:.*e}", sig.max(1) - 1, v);
    sci[sci.find('e').map_or(sci.len(), |i| i + 1)..]
        .parse()
        .unwrap_or(0)
}

/// How many decimals show `v` to `sig` significant digits (negative: fewer than the integer
/// digits).
fn sig_decimals(v: f64, sig: usize) -> i32 {
    sig as i32 - 1 - decimal_exponent(v, sig)
}

/// `v` to `sig` significant digits: fixed notation for magnitudes 1e-4 ≤ |v| < 1e6, otherwise
/// scientific (`1.234e-7`).
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return fmt_f64(v);
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let sig = sig.max(1);
    let exp = decimal_exponent(v, sig);
    if (-4..6).contains(&exp) {
        let decimals = (sig as i32 - 1 - exp).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{:.*e}", sig - 1, v)
    }
}

/// `s` with line breaks replaced by spaces.
fn one_line(s: &str) -> String {
    s.replace("\r\n", " ").replace(['\n', '\r'], " ")
}

/// `s` safe inside a table cell or link text.
fn cell(s: &str) -> String {
    one_line(s)
        .replace('\\', "\\\\")
        .replace('|', "\\|")
        .replace('[', "\\[")
        .replace(']', "\\]")
}

/// `s` as inline code.
fn code(s: &str) -> String {
    if s.contains('`') {
        format!("`` {s} ``")
    } else {
        format!("`{s}`")
    }
}

/// `name` as a relative URL: percent-encodes everything but unreserved characters.
fn url(name: &str) -> String {
    let mut out = String::new();
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::testutil::trial;

    fn rows() -> Vec<TrialSummary> {
        let mut v = Vec::new();
        for (mode, base) in [("hc", 0.08), ("direct", 0.3)] {
            for delay in [150.0, 0.0] {
                for seed in [2u64, 1] {
                    let mut t = trial(mode, delay, seed, "foam");
                    t.prediction_rmse_palpation_n = base + delay / 1000.0 + seed as f64 * 0.01;
                    t.passivity_min_mj = -(delay / 100.0) * seed as f64;
                    t.wall_ms = 1000.0 + seed as f64 * 17.0 + delay; // must not show
                    v.push(t);
                }
            }
        }
        v
    }

    fn extras() -> ReportExtras {
        ReportExtras {
            title: Some("Delay sweep".into()),
            notes: vec!["Run with `teleop-lab sweep --delays 0,150`.".into()],
            targets: vec![
                TargetCheck {
                    name: "HC prediction RMSE at 150 ms".into(),
                    figure: "0.245 N".into(),
                    target: "< 0.1 N".into(),
                    met: false,
                    not_run: false,
                },
                TargetCheck {
                    name: "wave passive | all delays".into(),
                    figure: "min E = 0.2 mJ".into(),
                    target: "≥ 0 mJ".into(),
                    met: true,
                    not_run: false,
                },
            ],
        }
    }

    #[test]
    fn tables_hold_mean_and_std_over_seeds_in_canonical_order() {
        let md = render_report(&rows(), &extras(), &[]);
        // direct before hc (mode order), 0 before 150 (numeric), despite the input order.
        let direct0 = md.find("| direct | 0 | 2 |").expect(&md);
        let direct150 = md.find("| direct | 150 | 2 |").unwrap();
        let hc0 = md.find("| hc | 0 | 2 |").unwrap();
        assert!(direct0 < direct150 && direct150 < hc0);
        // hc at 150 ms: RMSE 0.24 and 0.25 → mean 0.245, sample std 0.00707…
        let hc150 = md.lines().find(|l| l.starts_with("| hc | 150 |")).unwrap();
        assert!(hc150.contains("| 0.2450 ± 0.0071 |"), "{hc150}");
        // passivity min: -1.5 and -3 → mean -2.25, std 1.06 (2 digits: 1.1).
        // -2.25 is exact in binary; formatting rounds the tie to even.
        assert!(hc150.contains("| -2.2 ± 1.1 |"), "{hc150}");
        assert!(md.contains(
            "| mode | delay (ms) | seeds | prediction RMSE (N) | estimation RMSE (N) | \
             max force (N) | passivity min E(t) (mJ) | uplink rate (packets/s) |"
        ));
        assert!(
            !md.contains("1017") && !md.contains("wall"),
            "wall_ms is not reported"
        );
    }

    #[test]
    fn targets_show_every_miss_and_every_met() {
        let md = render_report(&rows(), &extras(), &[]);
        assert!(md.starts_with("# Delay sweep\n\nRun with `teleop-lab sweep --delays 0,150`.\n"));
        assert!(md.contains("**1 of 2 targets MISSED:** HC prediction RMSE at 150 ms."));
        assert!(md.contains("| HC prediction RMSE at 150 ms | **MISSED** | 0.245 N | < 0.1 N |"));
        assert!(md.contains("| wave passive \\| all delays | met | min E = 0.2 mJ | ≥ 0 mJ |"));
        // The targets come before the tables.
        assert!(md.find("## Targets").unwrap() < md.find("## Results").unwrap());

        let mut all_met = extras();
        all_met.targets[0].met = true;
        let md = render_report(&rows(), &all_met, &[]);
        assert!(md.contains("All 2 targets met.") && !md.contains("MISSED"));
        // A target whose trials were not run is neither met nor missed.
        let mut one_not_run = extras();
        one_not_run.targets[0].not_run = true;
        let md = render_report(&rows(), &one_not_run, &[]);
        assert!(
            md.contains("All 1 targets run were met. 1 of 2 targets not run"),
            "{md}"
        );
        assert!(
            md.contains("| HC prediction RMSE at 150 ms | not run |"),
            "{md}"
        );
        assert!(!md.contains("MISSED"), "{md}");
        one_not_run.targets[1].met = false;
        let md = render_report(&rows(), &one_not_run, &[]);
        assert!(
            md.contains("**1 of 1 targets run MISSED:** wave passive | all delays. 1 of 2"),
            "{md}"
        );
        one_not_run.targets[1].not_run = true;
        let md = render_report(&rows(), &one_not_run, &[]);
        assert!(
            md.contains("No target was run. 2 of 2 targets not run"),
            "{md}"
        );
        let md = render_report(&rows(), &ReportExtras::default(), &[]);
        assert!(md.contains("No target checks were supplied"));
        assert!(md.starts_with("# teleop-lab sweep report\n"));
    }

    #[test]
    fn nan_values_and_missing_combinations_are_shown_not_hidden() {
        let mut r = rows();
        r.retain(|t| !(t.mode == "hc" && t.delay_ms == 150.0 && t.seed == 2));
        for t in r
            .iter_mut()
            .filter(|t| t.mode == "direct" && t.delay_ms == 0.0)
        {
            t.estimation_rmse_n = f64::NAN;
        }
        assert_eq!(
            (r[0].mode.as_str(), r[0].delay_ms, r[0].seed),
            ("hc", 150.0, 1)
        );
        r[0].prediction_rmse_palpation_n = f64::NAN;
        let md = render_report(&r, &ReportExtras::default(), &[]);
        // One seed left, and its RMSE is NaN.
        assert!(md.contains("| hc | 150 | 1 | — |"), "{md}");
        assert!(md.contains("**incomplete**: 1 of the 8"), "{md}");
        assert!(md.contains("  - `foam` `hc` 150 ms seed 2"));
        let d0 = md
            .lines()
            .find(|l| l.starts_with("| direct | 0 |"))
            .unwrap();
        // Both estimation RMSEs NaN: "—".
        assert!(d0.contains("| — |"), "{d0}");
    }

    #[test]
    fn output_is_deterministic_and_independent_of_row_order() {
        let a = render_report(&rows(), &extras(), &["b.svg".into()]);
        let mut rev = rows();
        rev.reverse();
        let b = render_report(&rev, &extras(), &["b.svg".into()]);
        assert_eq!(a, b);
    }

    #[test]
    fn write_report_links_the_svg_files_in_the_directory() {
        let dir = tempfile::tempdir().unwrap();
        for f in [
            "rmse_vs_delay_foam.svg",
            "a b.svg",
            "notes.txt",
            ".hidden.svg",
        ] {
            std::fs::write(dir.path().join(f), "<svg/>").unwrap();
        }
        std::fs::create_dir(dir.path().join("sub.svg")).unwrap();
        let p = write_report(dir.path(), &rows(), &extras()).unwrap();
        assert_eq!(p, dir.path().join("report.md"));
        let md = std::fs::read_to_string(&p).unwrap();
        assert!(
            md.contains(
                "- [a b.svg](a%20b.svg)\n- [rmse_vs_delay_foam.svg](rmse_vs_delay_foam.svg)\n"
            ),
            "{md}"
        );
        assert!(md.contains("![rmse_vs_delay_foam.svg](rmse_vs_delay_foam.svg)"));
        assert!(!md.contains("notes.txt") && !md.contains("hidden") && !md.contains("sub.svg"));
        let again = write_report(dir.path(), &rows(), &extras()).unwrap();
        assert_eq!(
            std::fs::read(again).unwrap(),
            md.as_bytes(),
            "byte-identical"
        );
    }

    #[test]
    fn significant_digit_formatting() {
        assert_eq!(fmt_sig(0.24499999, 4), "0.2450");
        assert_eq!(fmt_sig(9.99996, 4), "10.00");
        assert_eq!(fmt_sig(-2.25, 4), "-2.250");
        assert_eq!(fmt_sig(123456.0, 4), "123456");
        assert_eq!(fmt_sig(1234567.0, 4), "1.235e6");
        assert_eq!(fmt_sig(0.00012346, 4), "0.0001235");
        assert_eq!(fmt_sig(0.000012345, 3), "1.23e-5");
        assert_eq!(fmt_sig(0.0, 4), "0");
        assert_eq!(fmt_sig(f64::NAN, 4), "nan");
        let s = |v: &[f64]| mean_std(&Stats::of(v.iter().copied()));
        assert_eq!(s(&[1.0]), "1.000");
        assert_eq!(s(&[1.0, f64::NAN]), "1.000 (1/2)");
        assert_eq!(s(&[1.0, 3.0, f64::NAN]), "2.0 ± 1.4 (2/3)");
        assert_eq!(s(&[]), "—");
        assert_eq!(s(&[200.0, 200.0]), "200.0 ± 0");
        assert_eq!(s(&[-100.0, -300.0]), "-200 ± 140");
        assert_eq!(s(&[1040.0, 1360.0]), "1200 ± 230");
        // A tiny spread: the mean stops at 6 significant digits; a spread below 1e-4 is
        // written in scientific notation.
        assert_eq!(s(&[1000.0, 1000.0 + 2e-4]), "1000.00 ± 0.00");
        assert_eq!(s(&[0.245, 0.245 + 2e-12]), "0.2450 ± 1.4e-12");
        // A spread larger than the mean: the mean keeps 2 significant digits.
        assert_eq!(s(&[0.01, 0.07, 20.0]), "6.7 ± 11.5");
        assert_eq!(s(&[1e-7, 3e-7]), "2.000e-7 ± 1.4e-7");
    }
}
