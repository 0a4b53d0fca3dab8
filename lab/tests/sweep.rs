//! `teleop-lab sweep` and `teleop-lab merge` as a user runs them: the real binary, real files.
//! Sweeps here are small (short trials, two or three delays, one or two modes) to stay fast in
//! the debug build.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Output;

mod common;
use common::{lab, ok, p};

/// A small sweep: 2 modes × 2 delays × 2 seeds, 8 s trials, and the uplink comparison (4 more).
const SMALL: &[&str] = &[
    "sweep",
    "--modes",
    "hc,direct",
    "--delays-ms",
    "300,0",
    "--seeds",
    "2",
    "--duration-s",
    "8",
    "--jobs",
    "2",
    "--compare-uplink",
    "deadband:0.05",
];

fn small(out: &Path, extra: &[&str]) -> Output {
    let mut args = SMALL.to_vec();
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", p(out)]);
    ok(&args)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// results.csv rows without the wall_ms column (the one non-deterministic field).
fn rows_without_wall(path: &Path) -> Vec<String> {
    let text = read(path);
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.ends_with(",wall_ms"), "{header}");
    lines
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

fn svgs(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".svg"))
        .collect()
}

#[test]
fn sweep_writes_one_row_per_trial_a_report_with_targets_and_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let run = small(&out, &[]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("sweep: 12/12 trials in "), "{stderr}");
    assert!(stderr.contains("per trial on average"), "{stderr}");

    let results = read(&out.join("results.csv"));
    let mut lines = results.lines();
    assert_eq!(
        lines.next().unwrap(),
        "mode,delay_ms,seed,env,prediction_rmse_palpation_n,prediction_bias_palpation_n,prediction_rmse_all_n,estimation_rmse_n,max_force_n,rms_speed_mm_s,energy_absorbed_mj,passivity_min_mj,uplink_packets_per_s,unmodelled_peak_n,first_contact_peak_n,overshoot_mm,felt_after_s,palpation_surface_error_mm,palpation_offset_mm,insertion_e_est_max_n,wall_ms"
    );
    let keys: Vec<String> = lines
        .map(|l| l.split(',').take(4).collect::<Vec<_>>().join(","))
        .collect();
    assert_eq!(
        keys,
        [
            "direct,0,1,foam",
            "direct,0,2,foam",
            "direct,300,1,foam",
            "direct,300,2,foam",
            "hc,0,1,foam",
            "hc,0,2,foam",
            "hc,300,1,foam",
            "hc,300,2,foam",
        ],
        "one row per trial, canonical order"
    );
    // The comparison trials: hc only, with the deadband uplink (fewer packets).
    let uplink = rows_without_wall(&out.join("uplink/results.csv"));
    assert_eq!(uplink.len(), 4);
    assert!(uplink.iter().all(|r| r.starts_with("hc,")));
    // uplink_packets_per_s, the 13th column.
    let packets = |r: &str| r.split(',').nth(12).unwrap().parse::<f64>().unwrap();
    let every: Vec<f64> = rows_without_wall(&out.join("results.csv"))[4..]
        .iter()
        .map(|r| packets(r))
        .collect();
    assert!(every.iter().all(|p| *p > 150.0), "{every:?}");
    assert!(uplink.iter().all(|r| packets(r) < 100.0), "{uplink:?}");

    let md = read(&out.join("report.md"));
    assert!(md.contains("## Targets"), "{md}");
    assert!(!md.contains("wall"), "wall times stay out of the report");
    for target in [
        "hc prediction RMSE at 300 ms, `foam`",
        "ordering hc < spring < direct, mean RMSE at 300 ms, `foam` — not measured",
        "hc passive in every trial (passivity min E(t))",
        "`deadband:0.05` uplink packets vs `every`, hc, `foam`",
        "`deadband:0.05` uplink prediction RMSE vs `every`, hc, `foam`",
    ] {
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| {target} |")))
            .unwrap_or_else(|| panic!("no target {target:?} in\n{md}"));
        assert!(
            line.contains("| met |")
                || line.contains("| **MISSED** |")
                || line.contains("| not run |"),
            "{line}"
        );
    }
    assert!(md.contains("| not measured in this sweep: no `spring` trials on `foam`"));
    assert!(md.contains("| hc | 300 | 2 |"), "mean ± std over 2 seeds");

    let figures = svgs(&out);
    for want in [
        "rmse_vs_delay_foam.svg",
        "passivity_vs_delay_foam.svg",
        "force_indentation_foam_hc_300ms.svg",
        "force_indentation_foam_direct_300ms.svg",
        "force_time_foam_hc_300ms.svg",
        "force_time_foam_direct_300ms.svg",
    ] {
        assert!(figures.contains(want), "{want} not in {figures:?}");
        assert!(read(&out.join(want)).starts_with("<svg"), "{want}");
        assert!(md.contains(&format!("]({want})")), "report links {want}");
    }
    assert_eq!(figures.len(), 6, "{figures:?}");
    let timing = read(&out.join("timing.txt"));
    assert!(timing.contains("sweep wall time: "), "{timing}");
    assert!(timing.contains("per-trial wall time"), "{timing}");
    assert!(out.join("sweep.json").is_file());
}

#[test]
fn shards_are_disjoint_and_their_merge_is_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, a, b, merged) = (
        tmp.path().join("whole"),
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("merged"),
    );
    small(&whole, &[]);
    let run = small(&a, &["--shard", "1/2"]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("sweep 1/2: 6/6 trials"));
    small(&b, &["--shard", "2/2"]);

    let (ra, rb) = (
        rows_without_wall(&a.join("results.csv")),
        rows_without_wall(&b.join("results.csv")),
    );
    assert!(!ra.is_empty() && !rb.is_empty());
    let keys = |rows: &[String]| -> BTreeSet<String> {
        rows.iter()
            .map(|r| r.split(',').take(4).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert!(keys(&ra).is_disjoint(&keys(&rb)), "{ra:?} / {rb:?}");

    let run = ok(&["merge", p(&b), p(&a), "--out", p(&merged)]);
    assert!(String::from_utf8_lossy(&run.stderr).contains("merged 12 trials from 2 folders"));
    for f in ["results.csv", "uplink/results.csv"] {
        assert_eq!(
            rows_without_wall(&merged.join(f)),
            rows_without_wall(&whole.join(f)),
            "{f}"
        );
    }
    assert_eq!(
        read(&merged.join("report.md")),
        read(&whole.join("report.md")),
        "the merged report is byte-identical to the unsharded one"
    );
    assert_eq!(
        read(&merged.join("uplink/report.md")),
        read(&whole.join("uplink/report.md"))
    );
    assert_eq!(svgs(&merged), svgs(&whole));
    for f in svgs(&whole) {
        assert_eq!(
            std::fs::read(merged.join(&f)).unwrap(),
            std::fs::read(whole.join(&f)).unwrap(),
            "{f}"
        );
    }

    // A shard twice, a missing shard, an --out that is a shard.
    let e = lab(&["merge", p(&a), p(&a), "--out", p(&tmp.path().join("x"))]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("shard 1/2 again"));
    let run = ok(&["merge", p(&a), "--out", p(&tmp.path().join("half"))]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("shard 2 missing"), "{stderr}");
    let half = read(&tmp.path().join("half/report.md"));
    assert!(
        half.contains("**Partial results:** 6 of the sweep's 12 trials"),
        "{half}"
    );
    assert!(!read(&whole.join("report.md")).contains("Partial"));
    let e = lab(&["merge", p(&a), p(&b), "--out", p(&a)]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("which is also a shard to merge"));
}

#[test]
fn the_same_sweep_twice_gives_the_same_report_even_in_place() {
    let tmp = tempfile::tempdir().unwrap();
    let args = |out: &PathBuf| {
        vec![
            "sweep".to_string(),
            "--modes".into(),
            "auto".into(),
            "--delays-ms".into(),
            "100,2000".into(),
            "--duration-s".into(),
            "10".into(),
            "--env".into(),
            "foam-to-tissue".into(),
            "--jobs".into(),
            "2".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    let run = |out: &PathBuf| {
        let a = args(out);
        ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    };
    run(&one);
    run(&two);
    let report = read(&one.join("report.md"));
    assert_eq!(report, read(&two.join("report.md")));
    // On a switching environment auto also plots its estimates over time.
    let figures = svgs(&one);
    assert!(
        figures.contains("params_foam-to-tissue_auto_100ms.svg"),
        "{figures:?}"
    );
    assert!(read(&one.join("params_foam-to-tissue_auto_100ms.svg")).starts_with("<svg"));

    // Again into the same folder with other settings: the old figures go, the report is new.
    let a = [
        "sweep",
        "--modes",
        "wave",
        "--delays-ms",
        "0",
        "--duration-s",
        "8",
        "--out",
        p(&one),
    ];
    ok(&a);
    let figures = svgs(&one);
    assert!(
        figures.iter().all(|f| !f.contains("auto")),
        "stale figures removed: {figures:?}"
    );
    assert_eq!(rows_without_wall(&one.join("results.csv")).len(), 1);

    // A folder that is not a sweep's is not written into.
    let foreign = tmp.path().join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("thesis.txt"), "mine").unwrap();
    let e = lab(&["sweep", "--modes", "hc", "--out", p(&foreign)]);
    assert_eq!(e.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&e.stderr).contains("non-empty directory without sweep.json"));
}

#[test]
fn bad_arguments_exit_2_naming_the_value_and_what_was_expected() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("never");
    let o = p(&out);
    for (args, needles) in [
        (
            vec!["--shard", "3/2"],
            vec!["--shard: found `3/2`", "K between 1 and N = 2"],
        ),
        (vec!["--shard", "0/4"], vec!["`0/4`", "1-based"]),
        (vec!["--shard", "2"], vec!["--shard: found `2`", "K/N"]),
        (vec!["--shard", "1/0"], vec!["`1/0`", "N ≥ 1"]),
        (
            vec!["--modes", "hc,foo"],
            vec![
                "--modes: found the mode `foo`",
                "direct, spring, kv, hc, wave, auto",
            ],
        ),
        (
            vec!["--delays-ms", "0,abc"],
            vec!["--delays-ms: found the delay `abc`", "[0, 60000] ms"],
        ),
        (
            vec!["--delays-ms", "0,,100"],
            vec!["--delays-ms: found `0,,100`", "without empty items"],
        ),
        (vec!["--delays-ms", "100,100"], vec!["`100` twice"]),
        (vec!["--seeds", "0"], vec!["--seeds: found 0"]),
        (vec!["--jobs", "0"], vec!["--jobs: found 0"]),
        (
            vec!["--compare-uplink", "every"],
            vec!["--compare-uplink: found `every`", "deadband"],
        ),
        (
            vec!["--compare-uplink", "deadband:-1"],
            vec!["--compare-uplink: found -1", "a fraction in (0, 10)"],
        ),
        (vec!["--env", "marble"], vec!["--env: found `marble`"]),
        (
            vec!["--env", "foam,foam"],
            vec!["two environments named `foam`"],
        ),
        (vec!["--duration-s", "0"], vec!["--duration-s: found 0"]),
    ] {
        let mut a = vec!["sweep"];
        a.extend(&args);
        a.extend(["--out", o]);
        let r = lab(&a);
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("teleop-lab: error: "),
            "{args:?}: {stderr}"
        );
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: {n:?} not in {stderr}");
        }
        assert!(!out.exists(), "{args:?}: nothing written");
    }
    // merge of folders that are not sweeps, or of different sweeps.
    let r = lab(&["merge", p(tmp.path()), "--out", o]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no sweep.json"));
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let base = [
        "sweep",
        "--modes",
        "wave",
        "--delays-ms",
        "0",
        "--jobs",
        "1",
    ];
    let mut args_a = base.to_vec();
    args_a.extend(["--duration-s", "8", "--shard", "1/2", "--out", p(&a)]);
    ok(&args_a);
    let mut args_b = base.to_vec();
    args_b.extend(["--duration-s", "9", "--shard", "2/2", "--out", p(&b)]);
    let r = ok(&args_b);
    assert!(String::from_utf8_lossy(&r.stderr).contains("holds none of the 1 trials"));
    let r = lab(&["merge", p(&a), p(&b), "--out", o]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("duration_s = 9.0"), "{stderr}");
    assert!(stderr.contains("duration_s = 8.0"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn help_teaches_sharding_and_merging() {
    let h = String::from_utf8(ok(&["sweep", "--help"]).stdout).unwrap();
    for want in [
        "--shard <K/N>",
        "SLURM_ARRAY_TASK_ID",
        "JOB_COMPLETION_INDEX",
        "teleop-lab merge shards/* --out",
        "--compare-uplink <POLICY>",
        "[default: direct,spring,kv,hc,wave,auto]",
        "[default: 0,50,100,200,300,400,800,1200,2000]",
        "timing.txt",
        "Examples:",
    ] {
        assert!(h.contains(want), "{want:?} not in sweep --help:\n{h}");
    }
    let h = String::from_utf8(ok(&["merge", "--help"]).stdout).unwrap();
    assert!(h.contains("<DIR>...") && h.contains("Examples:"), "{h}");
    let h = String::from_utf8(ok(&["--help"]).stdout).unwrap();
    assert!(h.contains("sweep") && h.contains("merge"), "{h}");
}
