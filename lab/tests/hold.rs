//! The hold test (issue 14): the operator inserts, moves to the palpation centre and holds
//! still there (`OperatorKind::Hold`). The rendering must hold the stylus still too — std
//! ≤ 0.01 mm over the hold and no oscillation above 10 Hz (RMS of the motion above 10 Hz
//! ≤ 1 µm, a fiftieth of the encoder's count) — and stay passive, in the modes whose rendering
//! the energy tank governs: kv, hc and auto. On `tissue` (pure Hunt-Crossley): the foam's
//! softening lets a still hand sink at ~0.04 mm/s in every mode, which is the material, not
//! the rendering (docs/BENCHMARKS.md gives the figures of every mode on both).

use teleop_lab::trial::{hold_figures, run, EnvChoice, TrialConfig};
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

/// Settling after the move to the centre before the hold is judged, s.
const SETTLE_S: f64 = 2.0;

#[test]
fn a_still_hand_stays_still_and_the_port_passive() {
    let mut failures = Vec::new();
    for mode in [Mode::Kv, Mode::Hc, Mode::Auto] {
        for delay_ms in [0.0, 300.0, 1000.0] {
            let mut c = TrialConfig::new(
                mode,
                delay_ms,
                EnvChoice::load("tissue").unwrap(),
                OperatorKind::Hold,
                1,
            );
            c.duration_s = 45.0;
            let out = run(&c).unwrap();
            let f = hold_figures(&out, SETTLE_S).expect("the operator held");
            println!(
                "hold {mode} {delay_ms} ms: std {:.5} mm, above 10 Hz {:.6} mm RMS, E min {:.4} mJ",
                f.std_mm, f.above_10_hz_rms_mm, out.energy_min_mj
            );
            assert!(f.samples > 20_000, "the hold lasted {} samples", f.samples);
            if !(f.std_mm <= 0.01 && f.above_10_hz_rms_mm <= 0.001) {
                failures.push(format!(
                    "{mode} at {delay_ms} ms: std {:.4} mm, above 10 Hz {:.5} mm",
                    f.std_mm, f.above_10_hz_rms_mm
                ));
            }
            if out.energy_min_mj < -0.05 {
                failures.push(format!(
                    "{mode} at {delay_ms} ms: E min {:.4} mJ",
                    out.energy_min_mj
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
