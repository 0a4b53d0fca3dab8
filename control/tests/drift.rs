//! Drift-aware forgetting (`teleop_control::drift`) on the live estimator, in virtual time at
//! 200 Hz: on a Hunt-Crossley material that softens while it is palpated the estimate lags
//! less (its mean error shrinks); on a stationary one λ and the estimate are exactly eq. 6.7's.

use teleop_control::drift::DriftForgetting;
use teleop_control::estimator::{Estimator, EstimatorConfig, Sample};
use teleop_control::forgetting::{AdaptiveLambda, Forgetting};
use teleop_control::model::{hc_force, Model, Params};
use teleop_control::robust::RobustOptions;

const K0: f64 = 0.2;
const B: f64 = 2e-4;
const N: f64 = 1.5;

const DRIFT: DriftForgetting = DriftForgetting {
    window_samples: 100.0,
    gain: 8.0,
    dead_band_n: 0.01,
};

/// The live estimator, started at the material's own parameters (no convergence transient:
/// from Table 4.2's K = 0.5, n = 2 the first second's error is of one sign, and the drift term
/// rightly forgets faster there).
fn estimator(drift: Option<DriftForgetting>) -> Estimator {
    let mut cfg =
        EstimatorConfig::reference(Model::Hc, Forgetting::Adaptive(AdaptiveLambda::default()));
    cfg.initial = Params::hc(K0, B, N);
    cfg.robust = RobustOptions {
        drift,
        ..RobustOptions::live()
    };
    Estimator::new(cfg).unwrap()
}

/// 1 Hz palpation strokes between 3.5 and 6.5 mm, a material K(t) p^1.5 with K decaying with
/// `tau_s` (∞: stationary), sensor noise of `noise_n` (a deterministic pseudo-random
/// sequence, zero mean). Returns every step's (λ, e_est, K) over `secs`.
fn run(
    drift: Option<DriftForgetting>,
    tau_s: f64,
    noise_n: f64,
    secs: f64,
) -> Vec<(f64, f64, f64)> {
    let mut est = estimator(drift);
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let w = 2.0 * std::f64::consts::PI;
    (0..(secs * 200.0) as usize)
        .map(|i| {
            let t = i as f64 / 200.0;
            let x = 5.0 + 1.5 * (w * t).sin();
            let xd = 1.5 * w * (w * t).cos();
            let k = K0 * (-t / tau_s).exp();
            let f = hc_force(k, B, N, x, xd) + noise_n * 2.0 * uniform();
            let e = est.step(&Sample {
                x_mm: x,
                xdot_mm_s: xd,
                force_n: f,
            });
            (e.lambda, e.e_est_n, e.params.k)
        })
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

#[test]
fn on_a_softening_material_the_estimate_lags_less() {
    // K falls 5 %/s.
    let reference = run(None, 20.0, 0.01, 20.0);
    let drift = run(Some(DRIFT), 20.0, 0.01, 20.0);
    let late = |r: &[(f64, f64, f64)]| {
        (
            mean(r[1000..].iter().map(|s| s.1)),
            mean(r[1000..].iter().map(|s| s.0)),
        )
    };
    let ((e_ref, l_ref), (e_drift, l_drift)) = (late(&reference), late(&drift));
    assert!(e_ref < -0.01, "eq. 6.7 alone lags: mean error {e_ref}");
    assert!(
        e_drift.abs() < 0.6 * e_ref.abs(),
        "the drift term forgets faster: {e_drift} against {e_ref}"
    );
    assert!(l_drift < l_ref, "λ {l_drift} against {l_ref}");
}

#[test]
fn on_a_stationary_material_lambda_is_exactly_eq_6_7() {
    let reference = run(None, f64::INFINITY, 0.02, 30.0);
    let drift = run(Some(DRIFT), f64::INFINITY, 0.02, 30.0);
    assert_eq!(reference, drift);
    // And the dead band is what keeps it so: without it the noise's mean moves λ.
    let no_band = run(
        Some(DriftForgetting {
            dead_band_n: 0.0,
            ..DRIFT
        }),
        f64::INFINITY,
        0.02,
        30.0,
    );
    assert_ne!(reference, no_band);
}
