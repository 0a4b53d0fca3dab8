//! The live-station guards: off in reference mode, and doing their job when on.

use teleop_control::estimator::{Estimator, EstimatorConfig, Sample};
use teleop_control::forgetting::Forgetting;
use teleop_control::model::{hc_force, Model};
use teleop_control::robust::{PassivityProjection, RobustOptions};

fn hc(robust: RobustOptions, lambda: f64) -> Estimator {
    let mut cfg = EstimatorConfig::reference(Model::Hc, Forgetting::Static(lambda));
    cfg.robust = robust;
    Estimator::new(cfg).unwrap()
}

#[test]
fn reference_mode_has_every_guard_off() {
    let cfg = EstimatorConfig::reference(Model::Hc, Forgetting::Static(0.99));
    assert_eq!(cfg.robust, RobustOptions::default());
    assert_eq!(cfg.robust.covariance_trace_max, None);
    assert_eq!(cfg.robust.passivity, None);
    assert!(!cfg.robust.hc_validity_gate);
}

#[test]
fn covariance_bound_prevents_windup_while_holding_still() {
    // Holding still at one depth: φ never changes, so λ < 1 inflates P along the unexcited
    // directions every sample (the windup of thesis §6.1).
    let hold = Sample {
        x_mm: 5.0,
        xdot_mm_s: 0.0,
        force_n: hc_force(0.08, 0.0, 1.6, 5.0, 0.0),
    };
    let mut reference = hc(RobustOptions::default(), 0.985);
    let mut bounded = hc(
        RobustOptions {
            covariance_trace_max: Some(10.0),
            ..Default::default()
        },
        0.985,
    );
    for _ in 0..2000 {
        reference.step(&hold);
        bounded.step(&hold);
    }
    assert!(
        reference.covariance_trace() > 1e6,
        "reference winds up: {}",
        reference.covariance_trace()
    );
    assert!(
        bounded.covariance_trace() <= 10.0 + 1e-9,
        "bounded: {}",
        bounded.covariance_trace()
    );
    // Holding still is not evidence: the bounded estimate still sits on the held sample.
    let e = bounded.step(&hold);
    assert!(e.e_est_n.abs() < 1e-3, "{}", e.e_est_n);
}

#[test]
fn passivity_projection_publishes_only_physical_parameters() {
    // Data that drive the raw damping negative: force lagging position (as a VF filter does).
    let pp = PassivityProjection::default();
    let mut raw = hc(RobustOptions::default(), 0.99);
    let mut projected = hc(
        RobustOptions {
            passivity: Some(pp),
            ..Default::default()
        },
        0.99,
    );
    for i in 0..4000 {
        let t = i as f64 / 200.0;
        let w = std::f64::consts::TAU * 1.2;
        let x = 5.0 + 2.0 * (w * t).sin();
        let xd = 2.0 * w * (w * t).cos();
        let x_lag = 5.0 + 2.0 * (w * (t - 0.06)).sin();
        let f = hc_force(0.08, 0.0, 1.6, x_lag, 0.0);
        let s = Sample {
            x_mm: x,
            xdot_mm_s: xd,
            force_n: f,
        };
        let a = raw.step(&s);
        let b = projected.step(&s);
        assert!(b.params.b >= 0.0 && b.params.k > 0.0 && (1.0..=3.0).contains(&b.params.n));
        if i == 3999 {
            assert!(
                a.params.b < 0.0,
                "the raw estimate goes non-passive: {:?}",
                a.params
            );
            assert_eq!(b.params.b, 0.0);
            // e_est is computed with the published (projected) parameters.
            assert_eq!(b.e_est_n, f - b.params.force(x, xd));
        }
    }
    // The projection acts on what is published, not on θ̂: the raw estimates agree.
    assert_eq!(raw.raw_params(), projected.raw_params());
}

#[test]
fn validity_gate_skips_fast_samples() {
    // B/K = 0.02 s/mm (Table 4.2's initial values), believed up to 0.005 s/mm → eq. 2.22a
    // holds for |ẋ| < 20 mm/s.
    let mut gated = hc(
        RobustOptions {
            hc_validity_gate: true,
            ..Default::default()
        },
        0.995,
    );
    let slow = gated.step(&Sample {
        x_mm: 3.0,
        xdot_mm_s: 15.0,
        force_n: 1.0,
    });
    let fast = gated.step(&Sample {
        x_mm: 3.0,
        xdot_mm_s: 60.0,
        force_n: 1.0,
    });
    assert!(slow.updated);
    assert!(!fast.updated, "60 mm/s × min(B/K, 0.005) = 0.3 > 0.1");
    let mut reference = hc(RobustOptions::default(), 0.995);
    assert!(
        reference
            .step(&Sample {
                x_mm: 3.0,
                xdot_mm_s: 60.0,
                force_n: 1.0
            })
            .updated
    );
}
