//! The live stack against the virtual-time lab: a 10-s hc session through the netem relay at
//! 100 ms each way (seed 1, foam, the palpating operator — the lab's presets), run by
//! `teleop-lab sweep --live`, gives both recordings and a prediction RMSE within 25 % of the
//! lab trial `teleop-lab run` makes with the same seed and environment, both evaluated over
//! the same window of operator time (from the lab trial's first contact to the end).
//!
//! The lab side is computed independently of the live code: `teleop-lab run` writes the lab
//! trial's records and `teleop-lab analyze --from-s` evaluates them. Every wait has a
//! deadline; no timing is asserted.

use serde_json::Value;
use std::path::Path;
use std::time::Duration;
use teleop_tests::{binary, Process};

/// Building, the 10-s session with its start-up and stop, and the reports.
const WAIT: Duration = Duration::from_secs(300);

/// teleop-lab with the three programs it starts built beside it.
fn lab_exe() -> std::path::PathBuf {
    binary("slave-station", "slave-station");
    binary("master-station", "master-station");
    binary("teleop-netem-relay", "netem");
    binary("teleop-lab", "teleop-lab")
}

/// Runs teleop-lab with `args` to the end; panics with its stderr unless it succeeds.
fn run(exe: &Path, args: &[&str], cwd: &Path) -> Vec<String> {
    let mut p = Process::start(exe, args, cwd);
    let status = p.wait(WAIT);
    let err = p.stderr();
    assert!(
        status.success(),
        "teleop-lab {args:?}: {status}\n{}",
        err.join("\n")
    );
    let mut lines = p.stdout();
    lines.extend(err);
    lines
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}:\n{text}", path.display()))
}

/// The one data row of a CSV as (header → value).
fn csv_row(path: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let row: Vec<&str> = lines.next().expect("a row").split(',').collect();
    assert_eq!(header.len(), row.len(), "{text}");
    header
        .into_iter()
        .zip(row)
        .map(|(h, v)| (h.to_owned(), v.to_owned()))
        .collect()
}

fn field(row: &[(String, String)], name: &str) -> f64 {
    let v = &row
        .iter()
        .find(|(h, _)| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {row:?}"))
        .1;
    v.parse().unwrap_or_else(|_| panic!("{name} = {v:?}"))
}

/// Rows of a record CSV (after the header).
fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .lines()
        .count()
        .saturating_sub(1)
}

/// The environment, operator and length of both the live trial and the lab's (after the
/// mode, delay and seed, spelt per command).
const SAME_TRIAL: [&str; 6] = [
    "--env",
    "foam",
    "--operator",
    "palpation",
    "--duration-s",
    "10",
];

#[test]
fn a_live_hc_session_at_100_ms_predicts_within_25_percent_of_the_lab() {
    let exe = lab_exe();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut grid = vec![
        "--modes",
        "hc",
        "--delays-ms",
        "100",
        "--seeds",
        "1",
        "--seed-base",
        "1",
    ];
    grid.extend(SAME_TRIAL);
    let live = d.join("live");
    let mut args = vec!["sweep", "--live"];
    args.extend(&grid);
    args.extend(["--out", live.to_str().unwrap()]);
    let log = run(&exe, &args, d).join("\n");
    assert!(log.contains("[1/1] hc 100 ms seed 1 on foam"), "{log}");

    // The lab's sweep over the same grid: the same results.csv columns.
    let lab_sweep = d.join("lab-sweep");
    let mut args = vec!["sweep"];
    args.extend(&grid);
    args.extend(["--out", lab_sweep.to_str().unwrap()]);
    run(&exe, &args, d);
    let header = |p: &Path| {
        std::fs::read_to_string(p.join("results.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
            .to_owned()
    };
    assert_eq!(header(&live), header(&lab_sweep));

    // Both recordings exist and read back through the lab's exporter.
    let trial = live.join("live/hc_100ms_seed1_foam");
    for (who, min_rows) in [("slave", 1_500), ("master", 8_000)] {
        let mcap = trial.join(format!("{who}.mcap"));
        assert!(mcap.is_file(), "no {}", mcap.display());
        let out = d.join(format!("export-{who}"));
        run(
            &exe,
            &[
                "export",
                "--mcap",
                mcap.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            d,
        );
        let n = rows(&out.join(format!("{who}.csv")));
        assert!(n >= min_rows, "{who}.csv has {n} rows");
    }

    // The window both are evaluated over, from the live trial's summary.
    let s = read_json(&trial.join("summary.json"));
    let w = &s["live"]["same_window"];
    let from_s = w["from_s"].as_f64().unwrap_or_else(|| panic!("{s}"));
    let to_s = w["to_s"].as_f64().unwrap();
    assert_eq!(to_s, 10.0, "{s}");
    assert!(
        (0.5..5.0).contains(&from_s),
        "first contact at {from_s} s: {s}"
    );
    let live_rmse = w["live_rmse_n"].as_f64().unwrap_or_else(|| panic!("{s}"));

    // The lab trial, independently: `run` then `analyze` from the same start.
    let lab = d.join("lab-run");
    let mut args = vec!["run", "--mode", "hc", "--delay-ms", "100", "--seed", "1"];
    args.extend(SAME_TRIAL);
    args.extend(["--out", lab.to_str().unwrap()]);
    run(&exe, &args, d);
    let from = from_s.to_string();
    let analyzed = run(
        &exe,
        &[
            "analyze",
            "--slave",
            lab.join("slave.csv").to_str().unwrap(),
            "--master",
            lab.join("master.csv").to_str().unwrap(),
            "--from-s",
            &from,
            "--delay-ms",
            "100",
        ],
        d,
    );
    let json = analyzed
        .iter()
        .find(|l| l.contains("prediction_rmse_all_n"))
        .unwrap_or_else(|| panic!("{analyzed:?}"));
    let a: Value = serde_json::from_str(json).unwrap();
    // Every slave sample from --from-s: the twin's window.
    let lab_rmse = a["prediction_rmse_all_n"].as_f64().unwrap();
    assert!(
        a["matched"].as_u64().unwrap() > 1_000,
        "the lab matched few samples: {a}"
    );
    // The live run's twin is the lab trial, scored as the lab scores (delay-aware: the slave
    // samples shifted by the one-way delay, a longer look-back), and `analyze --delay-ms 100`
    // scores the same way, both in the tissue frame: one definition, so the same figure to
    // rounding (a wrong frame, shift or window misses by far more: 330 of 1,685 samples
    // matched in the master's frame).
    let twin = w["lab_rmse_n"].as_f64().unwrap();
    assert!(
        (twin - lab_rmse).abs() <= 1e-6 * lab_rmse.max(1e-3),
        "twin {twin} N, lab {lab_rmse} N"
    );
    assert_eq!(a["scoring"]["shift_s"].as_f64(), Some(0.1), "{a}");
    // And the lab run's palpation figure is the lab sweep's row.
    let run_summary = read_json(&lab.join("summary.json"));
    let sweep_row = csv_row(&lab_sweep.join("results.csv"));
    assert_eq!(
        run_summary["prediction_rmse_palpation_n"].as_f64().unwrap(),
        field(&sweep_row, "prediction_rmse_palpation_n")
    );

    assert!(
        live_rmse.is_finite() && lab_rmse > 0.0,
        "live {live_rmse} N, lab {lab_rmse} N"
    );
    let ratio = live_rmse / lab_rmse;
    println!(
        "lab vs live, hc 100 ms seed 1 foam, window {from_s:.3}-{to_s} s: live {live_rmse:.4} N, \
         lab {lab_rmse:.4} N, ratio {ratio:.3}"
    );
    assert!(
        (0.75..=1.25).contains(&ratio),
        "live {live_rmse} N against lab {lab_rmse} N: ratio {ratio}; trial files in {}",
        trial.display()
    );

    // The side-by-side file holds the same figures.
    let cmp = csv_row(&live.join("lab_vs_live.csv"));
    assert_eq!(field(&cmp, "live_window_rmse_n"), live_rmse);
    assert!((field(&cmp, "ratio_window_rmse_n") - ratio).abs() < 1e-3 * ratio);
}
