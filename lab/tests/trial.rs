//! Virtual-time trials of the real station cores: determinism, the thesis's central result
//! (model-mediated feedback beats direct feedback under delay), and mode switches without jumps.

mod common;
use common::{ok, p};
use teleop_lab::trial::{run, summarize, EnvChoice, TrialConfig};
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

fn trial(mode: Mode, delay_ms: f64, seconds: f64) -> TrialConfig {
    let mut c = TrialConfig::new(
        mode,
        delay_ms,
        EnvChoice::load("foam").unwrap(),
        OperatorKind::Palpation,
        3,
    );
    c.duration_s = seconds;
    c
}

#[test]
fn the_same_seed_gives_byte_identical_summary_json() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["a", "b"] {
        ok(&[
            "run",
            "--mode",
            "hc",
            "--delay-ms",
            "100",
            "--jitter-ms",
            "5",
            "--loss",
            "0.02",
            "--duration-s",
            "12",
            "--seed",
            "9",
            "--out",
            p(&dir.path().join(name)),
        ]);
    }
    let a = std::fs::read(dir.path().join("a/summary.json")).unwrap();
    assert_eq!(a, std::fs::read(dir.path().join("b/summary.json")).unwrap());
    assert_eq!(
        std::fs::read(dir.path().join("a/master.csv")).unwrap(),
        std::fs::read(dir.path().join("b/master.csv")).unwrap()
    );
    let json: serde_json::Value = serde_json::from_slice(&a).unwrap();
    for key in [
        "mode",
        "delay_ms",
        "seed",
        "env",
        "prediction_rmse_palpation_n",
        "prediction_rmse_all_n",
        "estimation_rmse_n",
        "max_force_n",
        "rms_speed_mm_s",
        "energy_absorbed_mj",
        "passivity_min_mj",
        "uplink_packets_per_s",
    ] {
        assert!(json.get(key).is_some(), "summary.json lacks {key}");
    }
    assert!(
        json.get("wall_ms").is_none(),
        "wall time is not part of the deterministic summary"
    );
    // The network it ran over, every option of the relay per direction.
    for d in ["down", "up"] {
        assert_eq!(
            json["network"][d]["delay_ms"].as_f64(),
            Some(100.0),
            "{json}"
        );
        assert_eq!(
            json["network"][d]["jitter_ms"].as_f64(),
            Some(5.0),
            "{json}"
        );
    }
    assert_eq!(json["scoring"]["shift_s"].as_f64(), Some(0.1), "{json}");
    // analyze names its figures by their windows, as summary.json does; the palpation window
    // comes from master.csv's `phase` column; with the trial's one-way delay it scores as the
    // lab does (delay-aware, tissue frame), so it reproduces summary.json's figures.
    let out = ok(&[
        "analyze",
        "--slave",
        p(&dir.path().join("a/slave.csv")),
        "--master",
        p(&dir.path().join("a/master.csv")),
        "--delay-ms",
        "100",
    ]);
    let analyzed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["prediction_rmse_palpation_n", "prediction_rmse_all_n"] {
        let (a, b) = (json[key].as_f64().unwrap(), analyzed[key].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9 * a, "{key}: run {a}, analyze {b}");
    }
    assert_eq!(analyzed["scoring"], json["scoring"]);
    assert!(
        analyzed["prediction_rmse_all_n"]
            .as_f64()
            .is_some_and(f64::is_finite),
        "{analyzed}"
    );
    let window = analyzed["palpation_s"]
        .as_array()
        .expect("the phase is marked");
    assert!(window[0].as_f64() < window[1].as_f64(), "{analyzed}");
}

#[test]
fn hc_beats_direct_at_300_ms() {
    let hc = trial(Mode::Hc, 300.0, 30.0);
    let direct = trial(Mode::Direct, 300.0, 30.0);
    let s_hc = summarize(&hc, &run(&hc).unwrap(), 0.0);
    let s_direct = summarize(&direct, &run(&direct).unwrap(), 0.0);
    assert!(
        s_hc.prediction_rmse_palpation_n.is_finite()
            && s_direct.prediction_rmse_palpation_n.is_finite()
    );
    assert!(
        s_hc.prediction_rmse_palpation_n * 3.0 < s_direct.prediction_rmse_palpation_n,
        "hc {} N vs direct {} N",
        s_hc.prediction_rmse_palpation_n,
        s_direct.prediction_rmse_palpation_n
    );
    // The operator palpated: forces in the thesis's range, not a runaway.
    assert!(
        s_hc.max_force_n > 2.0 && s_hc.max_force_n < 4.0,
        "max force {}",
        s_hc.max_force_n
    );
}

#[test]
fn mode_switches_while_running_never_jump_the_force() {
    let mut c = trial(Mode::Hc, 100.0, 24.0);
    c.switches = vec![(12.0, Mode::Direct), (16.0, Mode::Kv), (20.0, Mode::Hc)];
    let out = run(&c).unwrap();
    let m = &out.records.master;
    let mut max_jump: f64 = 0.0;
    for w in m.windows(2) {
        max_jump = max_jump.max((w[1].rendered_n - w[0].rendered_n).abs());
    }
    assert!(
        max_jump <= 0.5 + 1e-9,
        "largest change in 1 ms: {max_jump} N"
    );
    // The force was non-trivial around the switches (the stylus was in contact).
    let at = |t: f64| m.iter().find(|r| r.time_s >= t).unwrap().rendered_n;
    assert!(
        at(12.5) > 0.5 && at(16.5) > 0.5 && at(20.5) > 0.5,
        "{} {} {}",
        at(12.5),
        at(16.5),
        at(20.5)
    );
    assert_eq!(out.invalid, 0, "every message decoded and validated");
}

#[test]
fn the_palpation_metric_follows_the_slave_at_long_delays() {
    // At 2 s one-way the slave shows the palpation D later, and the master's matching crossing
    // lies more than 2 s back: the reference scoring (no shift, 2-s look-back) leaves some
    // 8 % of the samples unmatched (7.7 % since the trend renders the softening foam: the
    // hand's strokes differ; 8 %+ without it), the lab's delay-aware scoring none but turning
    // points.
    use teleop_control::metrics::prediction::Scoring;
    use teleop_lab::trial::{lab_scoring, prediction_over};
    let c = trial(Mode::Hc, 2000.0, 45.0);
    let out = run(&c).unwrap();
    let window = out.palpation_s.expect("the operator palpated");
    let reference = prediction_over(&out, window, Scoring::REFERENCE);
    let aware = prediction_over(&out, window, lab_scoring(c.delay_ms));
    let frac = |p: &teleop_control::metrics::prediction::PredictionError| {
        p.unmatched as f64 / (p.matched + p.unmatched) as f64
    };
    assert!(frac(&reference) > 0.05, "reference {}", frac(&reference));
    assert!(frac(&aware) < 0.01, "delay-aware {}", frac(&aware));
    // The summary is scored the lab's way.
    let s = summarize(&c, &out, 0.0);
    assert_eq!(s.prediction_rmse_palpation_n, aware.rmse_n);
}

#[test]
fn cached_physics_gives_the_figures_of_the_exact_integration() {
    // The contact laws' cached transcendental functions (issue 13) against every one exact at
    // every 10 kHz sub-step, the integration before them: the same trial, the same figures.
    for env in ["foam", "foam-to-tissue"] {
        let mut cached = trial(Mode::Hc, 300.0, 20.0);
        cached.env = EnvChoice::load(env).unwrap();
        let mut exact = cached.clone();
        exact.reference_physics = true;
        let (a, b) = (run(&cached).unwrap(), run(&exact).unwrap());
        let (sa, sb) = (summarize(&cached, &a, 0.0), summarize(&exact, &b, 0.0));
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * y.abs().max(1e-3);
        for (name, x, y) in [
            (
                "prediction",
                sa.prediction_rmse_palpation_n,
                sb.prediction_rmse_palpation_n,
            ),
            ("estimation", sa.estimation_rmse_n, sb.estimation_rmse_n),
            ("max force", sa.max_force_n, sb.max_force_n),
            ("energy", sa.energy_absorbed_mj, sb.energy_absorbed_mj),
            ("passivity", sa.passivity_min_mj, sb.passivity_min_mj),
        ] {
            assert!(close(x, y), "{env} {name}: cached {x} vs exact {y}");
        }
        // The readings themselves: the same 0.0625 N levels, sample by sample.
        let same = (a.records.slave.iter().zip(&b.records.slave))
            .filter(|(x, y)| x.force_n == y.force_n)
            .count();
        assert_eq!(same, b.records.slave.len(), "{env}");
        assert!(sb.max_force_n > 1.0, "{env}: the tool pressed in");
    }
}
