//! `teleop-lab` as a user runs it: the real binary, real files.
//!
//! The golden files in `tests/data/` were written by `tools/reference_numerics.py`, an
//! independent numpy implementation of `docs/ESTIMATION.md` that shares no code with this crate.

use std::path::{Path, PathBuf};

mod common;
use common::{lab, ok, p};

fn data(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
        .display()
        .to_string()
}

fn read_table(text: &str) -> (String, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().unwrap_or_else(|_| panic!("cell {c}")))
                .collect()
        })
        .collect();
    (header, rows)
}

fn assert_tables_close(got: &str, want: &str, tol: f64) {
    let (hg, rg) = read_table(got);
    let (hw, rw) = read_table(want);
    assert_eq!(hg, hw);
    assert_eq!(rg.len(), rw.len());
    for (i, (a, b)) in rg.iter().zip(&rw).enumerate() {
        for (c, (x, y)) in a.iter().zip(b).enumerate() {
            let same = (x.is_nan() && y.is_nan()) || (x - y).abs() <= tol * (1.0 + y.abs());
            assert!(same, "row {i} column {c}: {x} vs reference {y}");
        }
    }
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn estimate_matches_the_independent_reference() {
    for (model, forgetting, golden) in [
        (
            "kv",
            vec!["--lambda", "0.995"],
            "switch-10s.kv-0.995.reference.csv",
        ),
        (
            "hc",
            vec!["--lambda", "0.995"],
            "switch-10s.hc-0.995.reference.csv",
        ),
        (
            "hc",
            vec!["--adaptive"],
            "switch-10s.hc-adaptive.reference.csv",
        ),
    ] {
        let input = data("switch-10s.csv");
        let mut args = vec!["estimate", "--input", &input, "--model", model];
        args.extend(forgetting);
        let out = lab(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got = String::from_utf8(out.stdout).unwrap();
        assert_tables_close(&got, &std::fs::read_to_string(data(golden)).unwrap(), 1e-9);
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert!(
            stderr.contains("estimation RMSE (gated samples):"),
            "{stderr}"
        );
        assert!(stderr.contains("final: k = "), "{stderr}");
    }
}

#[test]
fn kv_estimates_spell_n_as_nan_and_output_goes_to_the_file() {
    let dir = tmp();
    let out_path = dir.path().join("est.csv");
    let out = lab(&[
        "estimate",
        "--input",
        &data("switch-10s.csv"),
        "--model",
        "kv",
        "--lambda",
        "0.999",
        "--output",
        out_path.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(
        out.stdout.is_empty(),
        "with --output nothing goes to stdout"
    );
    let text = std::fs::read_to_string(&out_path).unwrap();
    let second = text.lines().nth(1).unwrap();
    assert_eq!(second.split(',').nth(3), Some("nan"), "{second}");
    assert_eq!(text.lines().count(), 2001);
}

#[test]
fn analyze_lookback_s_sets_the_search_window() {
    let (slave, master) = (data("switch-10s.csv"), data("master-500hz-10s.csv"));
    let run = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec![
            "analyze", "--slave", &slave, "--master", &master, "--from-s", "1.0",
        ];
        args.extend_from_slice(extra);
        serde_json::from_slice(&ok(&args).stdout).unwrap()
    };
    let reference = run(&[]);
    assert_eq!(run(&["--lookback-s", "2"]), reference, "2 s is the default");
    assert_eq!(
        run(&["--window-s", "2"]),
        reference,
        "the old name still works"
    );
    let short = run(&["--lookback-s", "0.05"]);
    assert!(
        short["unmatched"].as_u64().unwrap() > reference["unmatched"].as_u64().unwrap(),
        "a 50-ms look-back misses more: {short} vs {reference}"
    );
    let out = lab(&[
        "analyze",
        "--slave",
        &slave,
        "--master",
        &master,
        "--lookback-s",
        "0",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--lookback-s"));
}

#[test]
fn analyze_matches_the_independent_reference() {
    let dir = tmp();
    let e = dir.path().join("e.csv");
    let out = lab(&[
        "analyze",
        "--slave",
        &data("switch-10s.csv"),
        "--master",
        &data("master-500hz-10s.csv"),
        "--from-s",
        "1.0",
        "--output",
        e.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = std::fs::read_to_string(&e).unwrap();
    let want = std::fs::read_to_string(data("analyze-from-1s.reference.csv")).unwrap();
    assert_tables_close(&got, &want, 1e-12);
    // The k_m column is identical, matches and misses alike.
    let km = |t: &str| {
        t.lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(km(&got), km(&want));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (_, rows) = read_table(&want);
    let matched: Vec<f64> = rows.iter().filter(|r| r[1] >= 0.0).map(|r| r[2]).collect();
    let rmse = (matched.iter().map(|e| e * e).sum::<f64>() / matched.len() as f64).sqrt();
    assert_eq!(json["matched"].as_u64().unwrap() as usize, matched.len());
    assert_eq!(
        json["unmatched"].as_u64().unwrap() as usize,
        rows.len() - matched.len()
    );
    assert!((json["prediction_rmse_all_n"].as_f64().unwrap() - rmse).abs() < 1e-12);
    // A record without the `phase` column does not mark the palpation phase.
    assert!(json["prediction_rmse_palpation_n"].is_null(), "{json}");
    assert!(
        json["unmatched"].as_u64().unwrap() > 0,
        "the fixture includes misses"
    );
}

#[test]
fn synth_is_deterministic_and_physical() {
    let dir = tmp();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let args = |seed: &str, out: &str| -> Vec<String> {
        [
            "synth",
            "--env",
            "hc:k=0.08,b=1.5e-4,n=1.6",
            "--duration-s",
            "20",
            "--seed",
            seed,
            "--output",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    for (seed, name) in [("5", "a.csv"), ("5", "b.csv"), ("6", "c.csv")] {
        let a = args(seed, &p(name));
        let out = lab(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(out.status.success());
    }
    let a = std::fs::read(p("a.csv")).unwrap();
    assert_eq!(
        a,
        std::fs::read(p("b.csv")).unwrap(),
        "same seed, same bytes"
    );
    assert_ne!(
        a,
        std::fs::read(p("c.csv")).unwrap(),
        "another seed, other noise"
    );
    let (header, rows) = read_table(std::str::from_utf8(&a).unwrap());
    assert_eq!(header, "time_s,x_mm,xdot_mm_s,force_n");
    assert_eq!(rows.len(), 4000);
    assert_eq!(rows[1][0], 0.005);
    let mut resid = Vec::new();
    for r in &rows {
        assert!(r[3] >= 0.0, "force never negative");
        let q = r[3] / 0.0625;
        assert!(
            (q - q.round()).abs() < 1e-9,
            "quantised to 0.0625 N: {}",
            r[3]
        );
        let f = teleop_control::model::hc_force(0.08, 1.5e-4, 1.6, r[1], r[2]);
        if f > 0.5 {
            resid.push(r[3] - f);
        }
    }
    // Noise σ = 0.02 N plus uniform quantisation error (step²/12): σ ≈ 0.0271 N, mean ≈ 0.
    let n = resid.len() as f64;
    let mean = resid.iter().sum::<f64>() / n;
    let sd = (resid.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    let want = (0.02f64.powi(2) + 0.0625f64.powi(2) / 12.0).sqrt();
    assert!(mean.abs() < 0.003, "mean {mean}");
    assert!((sd - want).abs() < 0.003, "sd {sd} vs {want}");
}

#[test]
fn synth_switches_environment_and_fit_finds_each() {
    let dir = tmp();
    let path = dir.path().join("s.csv");
    let out = lab(&[
        "synth",
        "--env",
        "hc:k=0.08,b=1.5e-4,n=1.6",
        "--switch-at-s",
        "30",
        "--to",
        "hc:k=0.15,b=2e-4,n=1.3",
        "--noise-n",
        "0",
        "--quant-n",
        "0",
        "--seed",
        "1",
        "--output",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = std::fs::read_to_string(&path).unwrap();
    let (header, rows) = read_table(&text);
    let write = |name: &str, keep: &dyn Fn(f64) -> bool| -> PathBuf {
        let p = dir.path().join(name);
        let body: Vec<String> = text
            .lines()
            .skip(1)
            .zip(&rows)
            .filter(|(_, r)| keep(r[0]))
            .map(|(l, _)| l.to_string())
            .collect();
        std::fs::write(&p, format!("{header}\n{}\n", body.join("\n"))).unwrap();
        p
    };
    for (p, (k, b, n)) in [
        (write("before.csv", &|t| t < 30.0), (0.08, 1.5e-4, 1.6)),
        (write("after.csv", &|t| t >= 30.0), (0.15, 2e-4, 1.3)),
    ] {
        let out = lab(&["fit", "--input", p.to_str().unwrap(), "--model", "hc"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let get = |key: &str| j[key].as_f64().unwrap();
        assert!(
            (get("k") - k).abs() < 1e-9
                && (get("b") - b).abs() < 1e-11
                && (get("n") - n).abs() < 1e-9,
            "{j}"
        );
        assert!(get("rmse_n") < 1e-9 && get("r2") > 0.999_999);
    }
    let out = lab(&["fit", "--input", path.to_str().unwrap(), "--model", "kv"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        j["n"].is_null() && j["model"] == "kv" && j["r2"].as_f64().unwrap() < 0.99,
        "KV cannot fit HC exactly: {j}"
    );
}

/// Runs with bad input; asserts exit status 2, one clear message, no panic.
fn refuses(args: &[&str], needles: &[&str]) {
    let out = lab(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "args {args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "args {args:?}: {stderr:?} lacks {n:?}");
    }
}

#[test]
fn bad_input_exits_2_naming_file_line_column_found_and_expected() {
    let dir = tmp();
    let file = |name: &str, body: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, body).unwrap();
        p.to_str().unwrap().to_string()
    };
    let est = |f: &str, needles: &[&str]| {
        refuses(
            &[
                "estimate", "--input", f, "--model", "hc", "--lambda", "0.995",
            ],
            needles,
        )
    };
    est(&file("empty.csv", ""), &["empty.csv: found an empty file, expected a header line `time_s,x_mm,xdot_mm_s,force_n`"]);
    est(
        &file("hdr.csv", "time_s,x_mm,xdot_mm_s,forc_n\n0,1,1,1\n"),
        &["hdr.csv, line 1, column 4 (force_n): found header `forc_n`, expected `force_n`"],
    );
    est(
        &file("nohdr.csv", "0,1,1,1\n"),
        &["nohdr.csv, line 1, column 1 (time_s): found header `0`"],
    );
    est(
        &file(
            "num.csv",
            "time_s,x_mm,xdot_mm_s,force_n\n0,1,1,1\n0.005,1,1,x1\n",
        ),
        &["num.csv, line 3, column 4 (force_n): found `x1`, expected a number"],
    );
    est(
        &file("nan.csv", "time_s,x_mm,xdot_mm_s,force_n\n0,nan,1,1\n"),
        &["nan.csv, line 2, column 2 (x_mm): found `nan`, expected a finite number"],
    );
    est(&file("time.csv", "time_s,x_mm,xdot_mm_s,force_n\n0,1,1,1\n0.005,1,1,1\n0.004,1,1,1\n"), &["time.csv, line 4, column 1 (time_s): found 0.004, expected a time greater than 0.005 (line 3)"]);
    est(
        &file("short.csv", "time_s,x_mm,xdot_mm_s,force_n\n0,1,1\n"),
        &["short.csv, line 2: found 3 column(s)"],
    );
    est(
        dir.path().join("missing.csv").to_str().unwrap(),
        &["missing.csv: found a file that cannot be read"],
    );
    let good = file(
        "good.csv",
        "time_s,x_mm,xdot_mm_s,force_n\n0,1,1,1\n0.005,1,1,1\n",
    );
    refuses(
        &[
            "estimate", "--input", &good, "--model", "hunt", "--lambda", "0.99",
        ],
        &[
            "invalid value 'hunt' for '--model",
            "[possible values: kv, hc]",
        ],
    );
    refuses(
        &["estimate", "--input", &good, "--model", "hc"],
        &["--lambda", "--adaptive"],
    );
    refuses(
        &[
            "estimate",
            "--input",
            &good,
            "--model",
            "hc",
            "--lambda",
            "0.99",
            "--adaptive",
        ],
        &["cannot be used with"],
    );
    refuses(
        &[
            "estimate", "--input", &good, "--model", "hc", "--lambda", "1.5",
        ],
        &["--lambda: found 1.5, expected 0 < lambda <= 1"],
    );
    refuses(
        &[
            "estimate",
            "--input",
            &good,
            "--model",
            "hc",
            "--adaptive",
            "--e-max",
            "0",
        ],
        &["--e-max: found 0, expected e_max > 0"],
    );
    refuses(
        &[
            "estimate",
            "--input",
            &good,
            "--model",
            "hc",
            "--lambda",
            "0.99",
            "--filter-hz",
            "150",
        ],
        &["--filter-hz: found 150, expected a cut-off between 0 and 100 Hz"],
    );
    refuses(
        &["fit", "--input", &good, "--model", "hc"],
        &["only 2 samples are in contact"],
    );
    refuses(
        &[
            "analyze",
            "--slave",
            &good,
            "--master",
            &file("m.csv", "time_s,x_mm\n"),
        ],
        &["m.csv, line 1: found the header `time_s,x_mm`"],
    );
    refuses(
        &["synth", "--env", "hc:k=0.08,b=1.5e-4", "--seed", "1"],
        &["--env: found `hc:k=0.08,b=1.5e-4` without `n`"],
    );
    refuses(
        &[
            "synth",
            "--env",
            "hc:k=0.08,b=1.5e-4,n=1.6",
            "--seed",
            "1",
            "--noise-n",
            "-1",
        ],
        &["--noise-n: found -1"],
    );
    refuses(
        &[
            "synth",
            "--env",
            "hc:k=0.08,b=1.5e-4,n=1.6",
            "--seed",
            "1",
            "--switch-at-s",
            "3",
        ],
        &["--to"],
    );
}

#[test]
fn help_teaches() {
    let out = lab(&["--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    for w in [
        "estimate",
        "analyze",
        "fit",
        "synth",
        "time_s,x_mm,xdot_mm_s,force_n",
        "Examples:",
    ] {
        assert!(text.contains(w), "--help lacks {w}");
    }
    let out = lab(&["estimate", "--help"]);
    let text = String::from_utf8(out.stdout).unwrap();
    for w in [
        "--adaptive",
        "--e-max",
        "[default: 0.1]",
        "time_s,k,b,n,lambda,e_est_n",
        "Examples:",
    ] {
        assert!(text.contains(w), "estimate --help lacks {w}");
    }
}

#[test]
fn the_shipped_sample_is_what_synth_makes() {
    // README: data/foam-to-tissue.csv was made by this exact command; keep the claim true.
    let dir = tmp();
    let p = dir.path().join("s.csv");
    let out = lab(&[
        "synth",
        "--env",
        "hc:k=0.08,b=1.5e-4,n=1.6",
        "--switch-at-s",
        "30",
        "--to",
        "hc:k=0.15,b=2e-4,n=1.3",
        "--seed",
        "1",
        "--output",
        p.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/foam-to-tissue.csv");
    assert!(
        std::fs::read(&p).unwrap() == std::fs::read(shipped).unwrap(),
        "data/foam-to-tissue.csv differs from `teleop-lab synth … --seed 1`"
    );
}

#[test]
fn keygen_makes_a_ca_and_two_certificates_and_never_overwrites_silently() {
    let dir = tmp();
    let out = dir.path().join("certs");
    let o = lab(&[
        "keygen",
        "--out",
        out.to_str().unwrap(),
        "--san",
        "master.lab.example",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "ca.pem",
        "master.pem",
        "master.key",
        "slave.pem",
        "slave.key",
    ] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(text.starts_with("-----BEGIN "), "{f} is PEM");
    }
    // The identities load as the stations will load them.
    for role in [teleop_wire::Role::Master, teleop_wire::Role::Slave] {
        teleop_link::TlsIdentity::load_dir(&out, role).unwrap();
    }
    let again = lab(&["keygen", "--out", out.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert!(lab(&["keygen", "--out", out.to_str().unwrap(), "--force"])
        .status
        .success());
    refuses(
        &["keygen", "--out", out.to_str().unwrap(), "--days", "0"],
        &["--days: found 0"],
    );
}

/// The trial files of `run ARGS --duration-s 3 --out DIR`, read back: summary.json, master.csv.
fn short_run(args: &[&str]) -> (serde_json::Value, String) {
    let dir = tmp();
    let out = dir.path().join("run");
    let mut all = vec!["run", "--duration-s", "3", "--out", p(&out)];
    all.extend_from_slice(args);
    ok(&all);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let master = std::fs::read_to_string(out.join("master.csv")).unwrap();
    (serde_json::from_str(&summary).unwrap(), master)
}

#[test]
fn out_is_the_spelling_everywhere_and_output_stays_an_alias() {
    let dir = tmp();
    let (new, old) = (dir.path().join("new.csv"), dir.path().join("old.csv"));
    let synth = [
        "synth",
        "--env",
        "kv:k=0.5,b=0.01",
        "--seed",
        "3",
        "--duration-s",
        "1",
    ];
    ok(&[&synth[..], &["--out", p(&new)]].concat());
    ok(&[&synth[..], &["--output", p(&old)]].concat());
    assert_eq!(
        std::fs::read(&new).unwrap(),
        std::fs::read(&old).unwrap(),
        "--output is --out"
    );
    for sub in [
        "synth", "estimate", "analyze", "export", "run", "sweep", "merge", "keygen", "demo",
        "soak", "thesis",
    ] {
        let help = String::from_utf8(lab(&[sub, "--help"]).stdout).unwrap();
        assert!(
            help.contains("--out <"),
            "{sub} --help lacks --out:\n{help}"
        );
        assert!(
            !help.contains("--output"),
            "{sub} --help still shows --output"
        );
    }
}

#[test]
fn probabilities_take_percentages_as_the_relay_does() {
    let (fraction, master_fraction) = short_run(&["--loss", "0.2", "--delay-ms", "20"]);
    let (percent, master_percent) = short_run(&["--loss", "20%", "--delay-ms", "20"]);
    assert_eq!(fraction, percent);
    assert_eq!(master_fraction, master_percent);
    let (_, lossless) = short_run(&["--delay-ms", "20"]);
    assert_ne!(master_percent, lossless, "the loss is applied");
    // The relay's range and words: 0–1 or 0 %–100 %.
    refuses(
        &["run", "--out", "x", "--loss", "150%"],
        &["--loss", "150%", "[0, 1]"],
    );
    refuses(
        &["sweep", "--out", "x", "--up-reorder", "2"],
        &["--up-reorder", "'2'", "[0, 1]"],
    );
    refuses(
        &["demo", "--loss", "1.5"],
        &["--loss", "'1.5'", "(or 0%–100%)"],
    );
    refuses(&["soak", "--loss", "101%"], &["--loss", "101%", "[0, 1]"]);
}

#[test]
fn each_direction_has_its_own_options_checked_by_the_relays_code() {
    // 300 ms each way, given as the two directions over a general 0 ms, is the same trial as
    // --delay-ms 300: the per-direction options reach the impairment model.
    let (_, general) = short_run(&["--delay-ms", "300"]);
    let (_, per_direction) = short_run(&[
        "--delay-ms",
        "0",
        "--down-delay-ms",
        "300",
        "--up-delay-ms",
        "300",
    ]);
    assert_eq!(general, per_direction);
    // Only the uplink at 300 ms: another trial.
    let (_, up_only) = short_run(&["--delay-ms", "0", "--up-delay-ms", "300"]);
    assert_ne!(general, up_only);
    // The relay's other options exist here too, per direction, with the relay's ranges.
    for (args, option, value, expected) in [
        (
            vec!["--up-rate-kbit", "0"],
            "--up-rate-kbit",
            "0",
            "[1, 100000000] kbit/s",
        ),
        (
            vec!["--down-delay-ms", "60001"],
            "--down-delay-ms",
            "60001",
            "[0, 60000]",
        ),
        (vec!["--gemodel", "0.1"], "--gemodel", "0.1", "P,R"),
        (
            vec!["--down-correlation", "1"],
            "--down-correlation",
            "1",
            "[0, 1)",
        ),
        (
            vec!["--queue-limit", "0"],
            "--queue-limit",
            "0",
            "[1, 100000]",
        ),
        (
            vec!["--jitter-dist", "gamma"],
            "--jitter-dist",
            "gamma",
            "normal",
        ),
    ] {
        for sub in [
            vec!["run", "--out", "x"],
            vec!["sweep", "--out", "x"],
            vec!["demo"],
        ] {
            let all = [&sub[..], &args[..]].concat();
            refuses(&all, &[option, &format!("'{value}'"), expected]);
        }
    }
    // The sweep sweeps the delay: it has --delays-ms, no --delay-ms (but both direction forms).
    refuses(&["sweep", "--out", "x", "--delay-ms", "5"], &["--delay-ms"]);
    let help = String::from_utf8(lab(&["sweep", "--help"]).stdout).unwrap();
    for w in [
        "--down-delay-ms",
        "--up-gemodel",
        "--rate-kbit",
        "--reorder",
    ] {
        assert!(help.contains(w), "sweep --help lacks {w}");
    }
    // Bursty loss in the lab: runs, and differs from no loss.
    let (_, bursty) = short_run(&["--delay-ms", "300", "--up-gemodel", "5%,25%"]);
    assert_ne!(general, bursty);
}

#[test]
fn soak_takes_duration_s_and_still_minutes() {
    // Checked before anything starts: the name given is the one in the message.
    refuses(&["soak", "--duration-s", "0"], &["--duration-s", "0"]);
    refuses(&["soak", "--minutes", "0"], &["--minutes", "0"]);
    refuses(
        &["soak", "--minutes", "1", "--duration-s", "60"],
        &["--minutes", "--duration-s"],
    );
    let help = String::from_utf8(lab(&["soak", "--help"]).stdout).unwrap();
    assert!(
        help.contains("--duration-s") && !help.contains("--minutes"),
        "{help}"
    );
}

#[test]
fn demo_ports_and_no_build_are_options_with_ranges() {
    refuses(&["demo", "--ports", "65534"], &["--ports", "65534"]);
    refuses(&["demo", "--ports", "0"], &["--ports", "'0'"]);
    let help = String::from_utf8(lab(&["demo", "--help"]).stdout).unwrap();
    let words = help.split_whitespace().collect::<Vec<_>>().join(" ");
    for w in [
        "--ports <PORT>",
        "--no-build",
        "--down-* (master → slave)",
        "--up-delay-ms 150",
        "PATH",
    ] {
        assert!(words.contains(w), "demo --help lacks {w:?}:\n{help}");
    }
}

#[test]
fn a_sweep_takes_the_relays_options_and_records_them() {
    let dir = tmp();
    let sweep = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec![
            "sweep",
            "--modes",
            "hc",
            "--delays-ms",
            "0",
            "--duration-s",
            "3",
            "--jobs",
            "1",
            "--out",
            p(&out),
        ];
        args.extend_from_slice(extra);
        ok(&args);
        let results = std::fs::read_to_string(out.join("results.csv")).unwrap();
        let manifest = std::fs::read_to_string(out.join("sweep.json")).unwrap();
        let report = std::fs::read_to_string(out.join("report.md")).unwrap();
        (results, manifest, report)
    };
    let (plain, plain_manifest, _) = sweep("plain", &[]);
    let (slow_down, manifest, report) = sweep("down", &["--down-delay-ms", "300", "--loss", "1%"]);
    let rmse = |csv: &str| {
        csv.lines()
            .nth(1)
            .unwrap()
            .split(',')
            .nth(4)
            .unwrap()
            .to_owned()
    };
    assert_ne!(
        rmse(&plain),
        rmse(&slow_down),
        "the downlink's delay reached the trials"
    );
    let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    assert_eq!(m["settings"]["loss"].as_f64(), Some(0.01), "{m}");
    assert_eq!(
        m["settings"]["netem_options"],
        serde_json::json!(["--down-delay-ms", "300"]),
        "{m}"
    );
    assert!(
        plain_manifest.contains("\"netem_options\": []"),
        "{plain_manifest}"
    );
    assert!(
        report.contains("--jitter-ms 0 --loss 0.01 --down-delay-ms 300 --uplink every"),
        "the report's command line reproduces it:\n{report}"
    );
    // Targets whose trials a one-delay sweep does not run say so.
    assert!(report.contains("| not run |"), "{report}");
}
