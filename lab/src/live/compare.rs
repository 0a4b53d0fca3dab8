//! Lab and live rows side by side: each live row of `results.csv` joined with the lab row of
//! the same (mode, delay, seed, environment), with the live/lab ratio of each figure, and the
//! prediction RMSE of both over the same window of operator time
//! ([`super::trial::SameWindow`]). Written by `teleop-lab sweep --live` as `lab_vs_live.csv`
//! and `lab_vs_live.md` beside the live sweep's own files; the lab rows are those of
//! `--compare-lab LAB_DIR`'s results.csv, else the virtual-time twins each live trial ran.

use super::trial::SameWindow;
use crate::io::fmt_f64;
use crate::report::markdown::fmt_sig;
use crate::summary::TrialSummary;
use anyhow::Context;
use std::path::Path;

/// The CSV's file name.
pub const COMPARE_CSV: &str = "lab_vs_live.csv";
/// The Markdown table's file name.
pub const COMPARE_MD: &str = "lab_vs_live.md";

/// The figures compared: (column of results.csv, how it reads).
pub const FIGURES: [(&str, &str); 5] = [
    ("prediction_rmse_palpation_n", "prediction RMSE, N"),
    ("estimation_rmse_n", "estimation RMSE, N"),
    ("max_force_n", "max force, N"),
    ("rms_speed_mm_s", "RMS speed, mm/s"),
    ("uplink_packets_per_s", "uplink, packets/s"),
];

fn figure(t: &TrialSummary, column: &str) -> f64 {
    match column {
        "prediction_rmse_palpation_n" => t.prediction_rmse_palpation_n,
        "estimation_rmse_n" => t.estimation_rmse_n,
        "max_force_n" => t.max_force_n,
        "rms_speed_mm_s" => t.rms_speed_mm_s,
        "uplink_packets_per_s" => t.uplink_packets_per_s,
        _ => f64::NAN,
    }
}

/// One live row and the lab row of the same trial (None: the lab sweep lacks it).
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// The live row.
    pub live: TrialSummary,
    /// The lab row of the same (mode, delay, seed, env).
    pub lab: Option<TrialSummary>,
    /// Both over the same window, when the live trial computed it.
    pub window: Option<SameWindow>,
}

/// Joins every live row with its lab row.
pub fn pair(lab: &[TrialSummary], live: &[TrialSummary]) -> Vec<Pair> {
    live.iter()
        .map(|l| Pair {
            live: l.clone(),
            lab: lab
                .iter()
                .find(|b| {
                    b.mode == l.mode
                        && b.delay_ms == l.delay_ms
                        && b.seed == l.seed
                        && b.env == l.env
                })
                .cloned(),
            window: None,
        })
        .collect()
}

/// live / lab (NaN when either is not finite or the lab's is 0).
pub fn ratio(live: f64, lab: f64) -> f64 {
    if live.is_finite() && lab.is_finite() && lab != 0.0 {
        live / lab
    } else {
        f64::NAN
    }
}

/// The CSV: key columns, then `lab_X,live_X,ratio_X` per figure.
pub fn to_csv(pairs: &[Pair]) -> String {
    let mut out = String::from("mode,delay_ms,seed,env");
    for (c, _) in FIGURES {
        out.push_str(&format!(",lab_{c},live_{c},ratio_{c}"));
    }
    out.push_str(
        ",window_from_s,window_to_s,lab_window_rmse_n,live_window_rmse_n,ratio_window_rmse_n",
    );
    out.push('\n');
    for p in pairs {
        let l = &p.live;
        out.push_str(&format!(
            "{},{},{},{}",
            l.mode,
            fmt_f64(l.delay_ms),
            l.seed,
            l.env
        ));
        for (c, _) in FIGURES {
            let lab = p.lab.as_ref().map_or(f64::NAN, |b| figure(b, c));
            let live = figure(l, c);
            out.push_str(&format!(
                ",{},{},{}",
                fmt_f64(lab),
                fmt_f64(live),
                fmt_f64(ratio(live, lab))
            ));
        }
        let w = p.window.as_ref();
        let get = |f: fn(&SameWindow) -> f64| w.map_or(f64::NAN, f);
        out.push_str(&format!(
            ",{},{},{},{},{}",
            fmt_f64(get(|w| w.from_s)),
            fmt_f64(get(|w| w.to_s)),
            fmt_f64(get(|w| w.lab_rmse_n)),
            fmt_f64(get(|w| w.live_rmse_n)),
            fmt_f64(get(|w| ratio(w.live_rmse_n, w.lab_rmse_n)))
        ));
        out.push('\n');
    }
    out
}

/// The Markdown table: one line per trial, lab → live (ratio) per figure; `lab_source` says
/// where the lab rows come from.
pub fn to_markdown(pairs: &[Pair], lab_source: &str) -> String {
    let mut out = format!(
        "# Lab versus live\n\nEach live trial (the real processes over loopback through the \
         netem relay, in real time) beside the virtual-time lab trial of the same mode, delay, \
         seed and environment ({lab_source}). Cells: lab → live (live/lab). The figures are \
         `results.csv`'s (prediction RMSE over each trial's own palpation phase); *RMSE, same \
         window* evaluates both over one window of operator time, from the lab trial's first \
         contact to the end.\n\n| mode | delay ms | seed | env | RMSE, same window (s), N |"
    );
    for (_, label) in FIGURES {
        out.push_str(&format!(" {label} |"));
    }
    out.push_str("\n|---|---|---|---|---|");
    for _ in FIGURES {
        out.push_str("---|");
    }
    out.push('\n');
    for p in pairs {
        let l = &p.live;
        out.push_str(&format!(
            "| {} | {} | {} | {} |",
            l.mode,
            fmt_f64(l.delay_ms),
            l.seed,
            l.env
        ));
        match &p.window {
            Some(w) => out.push_str(&format!(
                " {} → {} ({}) over {}–{} |",
                fmt_sig(w.lab_rmse_n, 3),
                fmt_sig(w.live_rmse_n, 3),
                fmt_sig(ratio(w.live_rmse_n, w.lab_rmse_n), 3),
                fmt_sig(w.from_s, 3),
                fmt_sig(w.to_s, 3)
            )),
            None => out.push_str(" — |"),
        }
        for (c, _) in FIGURES {
            let live = figure(l, c);
            match &p.lab {
                Some(b) => {
                    let lab = figure(b, c);
                    out.push_str(&format!(
                        " {} → {} ({}) |",
                        fmt_sig(lab, 3),
                        fmt_sig(live, 3),
                        fmt_sig(ratio(live, lab), 3)
                    ));
                }
                None => out.push_str(&format!(" — → {} |", fmt_sig(live, 3))),
            }
        }
        out.push('\n');
    }
    out
}

/// Joins `live` (with their windows, same order) with `lab_dir/results.csv` if given, else
/// with the twins' rows the windows carry, and writes both files into `out`.
pub fn write_comparison(
    lab_dir: Option<&Path>,
    live: &[(TrialSummary, SameWindow)],
    out: &Path,
) -> anyhow::Result<Vec<Pair>> {
    let (lab, source) = match lab_dir {
        Some(dir) => (
            crate::report::read_results(&dir.join(crate::report::RESULTS_FILE))
                .map_err(crate::sweep::report_err)?,
            format!("the lab sweep in `{}`", dir.display()),
        ),
        None => (
            live.iter().filter_map(|(_, w)| w.lab.clone()).collect(),
            "each live trial's virtual-time twin, run in-process with the same settings".to_owned(),
        ),
    };
    let rows: Vec<TrialSummary> = live.iter().map(|(s, _)| s.clone()).collect();
    let mut pairs = pair(&lab, &rows);
    for (p, (_, w)) in pairs.iter_mut().zip(live) {
        p.window = Some(w.clone());
    }
    for (name, text) in [
        (COMPARE_CSV, to_csv(&pairs)),
        (COMPARE_MD, to_markdown(&pairs, &source)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::testutil::trial;

    #[test]
    fn rows_join_on_the_trial_and_ratios_are_live_over_lab() {
        let mut lab = trial("hc", 100.0, 1, "foam");
        lab.prediction_rmse_palpation_n = 0.2;
        let mut other = trial("hc", 0.0, 1, "foam");
        other.prediction_rmse_palpation_n = 9.0;
        let mut live = trial("hc", 100.0, 1, "foam");
        live.prediction_rmse_palpation_n = 0.25;
        let lone = trial("direct", 100.0, 1, "foam");
        let pairs = pair(&[other, lab.clone()], &[live, lone]);
        assert_eq!(pairs[0].lab.as_ref(), Some(&lab));
        assert_eq!(pairs[1].lab, None);
        let csv = to_csv(&pairs);
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let row: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(col("lab_prediction_rmse_palpation_n"), "0.2");
        assert_eq!(col("live_prediction_rmse_palpation_n"), "0.25");
        assert_eq!(
            col("ratio_prediction_rmse_palpation_n")
                .parse::<f64>()
                .unwrap(),
            1.25
        );
        let md = to_markdown(&pairs, "lab");
        assert!(md.contains("0.200 → 0.250 (1.25)"), "{md}");
        assert!(md.contains("| direct | 100 | 1 | foam | — | — →"), "{md}");
        assert!(col("ratio_window_rmse_n") == "nan" || col("ratio_window_rmse_n") == "NaN");
        assert!(ratio(1.0, 0.0).is_nan());
    }
}
