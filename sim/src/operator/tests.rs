//! Closed-loop behaviour of the operators.

use super::*;
use crate::environment::{Environment, Hc};

/// One tick of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tick {
    t: f64,
    phase: Phase,
    stroke: usize,
    x: f64,
    f: f64,
}

/// Run an operator against a local environment rendered as the felt force (saturated at the
/// Omni's 3.3 N) at 1 kHz, until done or `max_s`.
fn run(op: &mut Operator, env: &mut Environment, max_s: f64) -> Vec<Tick> {
    let dt = 1e-3;
    let mut f = 0.0;
    let mut out = Vec::new();
    for k in 1..=(max_s / dt) as usize {
        let t = k as f64 * dt;
        let h = op.step(t, dt, f);
        f = env.force_n(t, h.x_mm, h.xdot_mm_s).min(3.3);
        out.push(Tick {
            t,
            phase: op.phase(),
            stroke: op.strokes_done(),
            x: h.x_mm,
            f,
        });
        if op.phase() == Phase::Done {
            break;
        }
    }
    out
}

fn params(palpation_s: f64) -> OperatorParams {
    OperatorParams {
        palpation: PalpationParams {
            palpation_s,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn local_hc() -> Environment {
    Environment::Hc(Hc::new(0.08, 1.5e-4, 1.6, 0.0))
}

/// Check the protocol on one run; returns the per-stroke peak forces.
fn check_protocol(rec: &[Tick], palpation_s: f64) -> Vec<f64> {
    // Phases in order, each present.
    let mut order = vec![rec[0].phase];
    for r in rec {
        if *order.last().unwrap() != r.phase {
            order.push(r.phase);
        }
    }
    use Phase::*;
    assert_eq!(
        order,
        vec![Approach, Insertion, Palpation, Retraction, Done]
    );
    // Insertion stops at ≈ 2.9 N.
    let first_palp = rec.iter().position(|r| r.phase == Palpation).unwrap();
    let f_ins = rec[first_palp].f;
    assert!(
        (2.75..=3.1).contains(&f_ins),
        "insertion ended at {f_ins} N"
    );
    let max_ins = rec[..first_palp].iter().map(|r| r.f).fold(0.0, f64::max);
    assert!(max_ins < 3.1, "insertion overshoot {max_ins}");
    // Palpation lasts about palpation_s (plus the last stroke, ≤ 2 s).
    let palp: Vec<&Tick> = rec.iter().filter(|r| r.phase == Palpation).collect();
    let dur = palp.last().unwrap().t - palp[0].t;
    assert!(dur >= palpation_s && dur <= palpation_s + 2.0, "{dur}");
    // Per-stroke peaks and lifts.
    let n_strokes = palp.last().unwrap().stroke - palp[0].stroke + 1;
    let mut peaks = Vec::new();
    let mut lifts = Vec::new();
    for k in palp[0].stroke..palp[0].stroke + n_strokes {
        let s: Vec<&&Tick> = palp.iter().filter(|r| r.stroke == k).collect();
        if s.len() < 100 {
            continue;
        }
        peaks.push(s.iter().map(|r| r.f).fold(0.0, f64::max));
        let hi = s.iter().map(|r| r.x).fold(f64::MIN, f64::max);
        let lo = s.iter().map(|r| r.x).fold(f64::MAX, f64::min);
        lifts.push(hi - lo);
    }
    // Mean frequency 1.25 Hz → roughly 1.25 strokes per second.
    let rate = peaks.len() as f64 / dur;
    assert!((0.7..=1.9).contains(&rate), "{rate} strokes/s");
    for p in &peaks {
        assert!((2.3..=3.4).contains(p), "stroke peak {p} N in {peaks:?}");
    }
    let mean_lift = lifts.iter().sum::<f64>() / lifts.len() as f64;
    assert!(
        (1.5..=3.5).contains(&mean_lift),
        "mean lift {mean_lift} mm in {lifts:?}"
    );
    assert!(lifts.iter().all(|l| (0.5..=5.0).contains(l)), "{lifts:?}");
    // Forces stay near the target through the palpation: never lifted off.
    assert!(palp.iter().all(|r| r.f > 0.2));
    // Retraction ends with zero force, back at the start.
    let last = rec.last().unwrap();
    assert_eq!(last.f, 0.0);
    assert!((last.x - (-5.0)).abs() < 0.2);
    peaks
}

#[test]
fn palpation_in_closed_loop_with_a_local_hunt_crossley() {
    let mut op = Operator::new(OperatorKind::Palpation, 1, params(12.0)).unwrap();
    let rec = run(&mut op, &mut local_hc(), 60.0);
    let peaks = check_protocol(&rec, 12.0);
    // Peaks vary from stroke to stroke (seeded aim and stroke shape).
    let spread = peaks.iter().fold(0.0, |a: f64, &b| a.max(b))
        - peaks.iter().fold(9.0, |a: f64, &b| a.min(b));
    assert!(spread > 0.05, "{peaks:?}");
}

#[test]
fn palpation_tracks_a_softening_foam_by_pressing_deeper() {
    let mut op = Operator::new(OperatorKind::Palpation, 2, params(12.0)).unwrap();
    let rec = run(&mut op, &mut Environment::preset("foam").unwrap(), 60.0);
    check_protocol(&rec, 12.0);
    let palp: Vec<&Tick> = rec.iter().filter(|r| r.phase == Phase::Palpation).collect();
    let deepest = |w: &[&Tick]| w.iter().map(|r| r.x).fold(f64::MIN, f64::max);
    let n = palp.len();
    assert!(
        deepest(&palp[n - 3000..]) > deepest(&palp[..2000]) + 0.3,
        "the operator should follow the softening foam deeper"
    );
}

#[test]
fn stiffer_material_stops_the_insertion_shallower() {
    let depth_at_target = |env: &mut Environment| {
        let mut op = Operator::new(OperatorKind::Palpation, 3, params(2.0)).unwrap();
        let rec = run(&mut op, env, 30.0);
        rec.iter().find(|r| r.phase == Phase::Palpation).unwrap().x
    };
    let soft = depth_at_target(&mut local_hc());
    let stiff = depth_at_target(&mut Environment::preset("tissue").unwrap());
    assert!(stiff < soft - 1.0, "tissue {stiff} mm vs foam {soft} mm");
}

#[test]
fn seeded_determinism() {
    let rec = |seed| {
        let mut op = Operator::new(OperatorKind::Palpation, seed, params(5.0)).unwrap();
        run(&mut op, &mut local_hc(), 30.0)
    };
    let a = rec(11);
    assert_eq!(a, rec(11));
    assert_ne!(a, rec(12));
}

#[test]
fn cycles_repeat_the_protocol() {
    let mut p = params(3.0);
    p.palpation.cycles = 2;
    p.palpation.rest_s = 1.0;
    let mut op = Operator::new(OperatorKind::Palpation, 5, p).unwrap();
    let rec = run(&mut op, &mut local_hc(), 80.0);
    let entries = rec
        .windows(2)
        .filter(|w| w[0].phase != Phase::Palpation && w[1].phase == Phase::Palpation)
        .count();
    assert_eq!(entries, 2);
    assert_eq!(rec.last().unwrap().phase, Phase::Done);
}

#[test]
fn unreachable_target_and_missing_surface_are_bounded() {
    // Target above the device's 3.3 N: insertion gives up after max_insertion_s.
    let mut p = params(1.0);
    p.palpation.target_force_n = 4.0;
    p.palpation.max_insertion_s = 5.0;
    let mut op = Operator::new(OperatorKind::Palpation, 1, p).unwrap();
    let rec = run(&mut op, &mut local_hc(), 40.0);
    assert_eq!(rec.last().unwrap().phase, Phase::Done);
    // No surface at all: the intention stops at start + max_travel_mm.
    let mut op = Operator::new(OperatorKind::Palpation, 1, params(1.0)).unwrap();
    let mut h = op.step(0.0, 1e-3, 0.0);
    for k in 1..=40_000 {
        h = op.step(k as f64 * 1e-3, 1e-3, 0.0);
    }
    assert!(
        (h.x_intent_mm - 55.0).abs() < 1e-9 && (h.x_mm - 55.0).abs() < 0.1,
        "{h:?}"
    );
}

#[test]
fn no_contact_means_no_insertion() {
    let mut op = Operator::new(OperatorKind::Palpation, 1, params(5.0)).unwrap();
    let mut x = 0.0;
    for k in 1..=2000 {
        x = op.step(k as f64 * 1e-3, 1e-3, 0.0).x_mm;
    }
    assert_eq!(op.phase(), Phase::Approach);
    assert!(x > 1.0, "still approaching: {x}");
}

#[test]
fn sine_operator_is_open_loop_eq_4_11() {
    let mut op = Operator::new(OperatorKind::Sine, 0, OperatorParams::default()).unwrap();
    let a = op.step(0.25, 1e-3, 0.0);
    let b = op.step(0.25, 1e-3, 3.0);
    assert_eq!(a, b);
    assert_eq!(op.phase(), Phase::Palpation);
    let s = SineOperator {
        params: SineParams::default(),
    };
    assert_eq!(a, s.at(0.25));
}

#[test]
fn kinds_parse_and_params_validate() {
    assert_eq!(
        "palpation".parse::<OperatorKind>().unwrap(),
        OperatorKind::Palpation
    );
    assert_eq!("sine".parse::<OperatorKind>().unwrap(), OperatorKind::Sine);
    let e = "wave".parse::<OperatorKind>().unwrap_err().to_string();
    assert!(
        e.contains("wave") && e.contains("palpation, sine, hold"),
        "{e}"
    );
    assert_eq!(OperatorKind::Sine.to_string(), "sine");
    assert_eq!("hold".parse::<OperatorKind>().unwrap(), OperatorKind::Hold);
    assert_eq!(OperatorKind::Hold.to_string(), "hold");
    let mut p = OperatorParams::default();
    p.palpation.amplitude_mm = [4.0, 1.0];
    let e = Operator::new(OperatorKind::Palpation, 0, p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("palpation.amplitude_mm"), "{e}");
    let mut p = OperatorParams::default();
    p.hand.stiffness_n_mm = 0.0;
    let e = Operator::new(OperatorKind::Palpation, 0, p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("hand.stiffness_n_mm"), "{e}");
    // Params load from TOML with unknown keys rejected.
    let p: OperatorParams = toml::from_str("[palpation]\npalpation_s = 20.0\n").unwrap();
    assert_eq!(p.palpation.palpation_s, 20.0);
    assert!(
        toml::from_str::<OperatorParams>("[palpation]\npalp_s = 20.0\n")
            .unwrap_err()
            .to_string()
            .contains("palp_s")
    );
}

#[test]
fn the_holding_operator_inserts_then_holds_still_at_the_palpation_centre() {
    let mut op = Operator::new(OperatorKind::Hold, 4, params(10.0)).unwrap();
    assert_eq!(op.kind(), OperatorKind::Hold);
    let rec = run(&mut op, &mut local_hc(), 60.0);
    let hold: Vec<&Tick> = rec.iter().filter(|k| k.phase == Phase::Palpation).collect();
    assert!(
        (hold.len() as f64 - 10_000.0).abs() <= 2.0,
        "{} ms held",
        hold.len()
    );
    assert_eq!(rec.last().unwrap().phase, Phase::Done, "and retracts");
    assert_eq!(op.strokes_done(), 0, "no strokes");
    // Inserted to about the target force, then lifted to the centre: less force, held still
    // (the hand settles within a second of reaching it).
    let peak = rec.iter().map(|k| k.f).fold(0.0, f64::max);
    assert!(peak > 2.5, "inserted to {peak} N");
    let still: Vec<f64> = hold.iter().skip(1000).map(|k| k.x).collect();
    let mean = still.iter().sum::<f64>() / still.len() as f64;
    let spread = still.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
    assert!(spread < 1e-3, "the stylus moved {spread} mm while held");
    assert!(
        hold[0].f < peak - 0.3,
        "held at {} N, peak {peak} N",
        hold[0].f
    );
}
