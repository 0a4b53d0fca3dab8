//! The estimator against a second, straightforward formulation of `docs/ESTIMATION.md`, and
//! property tests that noiseless data drive it to the true parameters.

use proptest::prelude::*;
use teleop_control::estimator::{Estimator, EstimatorConfig, Sample};
use teleop_control::forgetting::{AdaptiveLambda, Forgetting};
use teleop_control::model::{hc_force, kv_force, Model};

/// docs/ESTIMATION.md written out with plain arrays and scalar loops (no nalgebra), the a1…a4 form
/// of eq. 6.2, and the gate/λ/e_last bookkeeping spelled out. Returns (k, b, n, λ, e_est) rows.
fn second_formulation(
    model: Model,
    adaptive: bool,
    lambda_static: f64,
    data: &[Sample],
) -> Vec<[f64; 5]> {
    let n = if model == Model::Kv { 2 } else { 3 };
    let mut theta = if model == Model::Kv {
        vec![0.5, 0.01]
    } else {
        vec![0.5f64.ln(), 0.02, 2.0]
    };
    let mut p = vec![vec![0.0; n]; n];
    for (i, row) in p.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let (lmin, emax, sf) = (0.985f64, 0.1f64, 10.0f64);
    let (a1, a2, a3, a4) = (
        -(1.0 - lmin) / (2.0 * sf.atan()),
        2.0 * sf / emax,
        emax / 2.0,
        (1.0 + lmin) / 2.0,
    );
    let mut e_last = 0.0f64;
    let mut out = Vec::new();
    for s in data {
        let lambda = if adaptive {
            (a1 * (a2 * (e_last.abs() - a3)).atan() + a4).clamp(lmin, 1.0)
        } else {
            lambda_static
        };
        let gated = s.x_mm > 0.0 && s.force_n > 0.1;
        if gated {
            let (phi, y): (Vec<f64>, f64) = if model == Model::Kv {
                (vec![s.x_mm, s.xdot_mm_s], s.force_n)
            } else {
                (vec![1.0, s.xdot_mm_s, s.x_mm.ln()], s.force_n.ln())
            };
            let p_phi: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| p[i][j] * phi[j]).sum())
                .collect();
            let phi_p: Vec<f64> = (0..n)
                .map(|j| (0..n).map(|i| phi[i] * p[i][j]).sum())
                .collect();
            let denom = lambda + (0..n).map(|i| phi[i] * p_phi[i]).sum::<f64>();
            let l: Vec<f64> = p_phi.iter().map(|v| v / denom).collect();
            for i in 0..n {
                for j in 0..n {
                    p[i][j] = (p[i][j] - l[i] * phi_p[j]) / lambda;
                }
            }
            let innov = y - (0..n).map(|i| phi[i] * theta[i]).sum::<f64>();
            for i in 0..n {
                theta[i] += l[i] * innov;
            }
        }
        let (k, b, nn, f_model) = if model == Model::Kv {
            (
                theta[0],
                theta[1],
                f64::NAN,
                if s.x_mm >= 0.0 {
                    theta[0] * s.x_mm + theta[1] * s.xdot_mm_s
                } else {
                    0.0
                },
            )
        } else {
            let k = theta[0].exp();
            let b = theta[1] * k;
            let f = if s.x_mm > 0.0 {
                k * s.x_mm.powf(theta[2]) + b * s.x_mm.powf(theta[2]) * s.xdot_mm_s
            } else {
                0.0
            };
            (k, b, theta[2], f)
        };
        let e = s.force_n - f_model;
        if gated {
            e_last = e;
        }
        out.push([k, b, nn, lambda, e]);
    }
    out
}

/// A short record with contact, loss of contact, sub-threshold force and a change of material.
fn fixture() -> Vec<Sample> {
    let mut seed = 99u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    (0..600)
        .map(|i| {
            let t = i as f64 / 200.0;
            let x = 2.0 + 3.0 * (5.0 * t).sin() + 0.8 * (13.0 * t).sin();
            let xd = 15.0 * (5.0 * t).cos() + 10.4 * (13.0 * t).cos();
            let (k, b, n) = if t < 1.5 {
                (0.08, 1.5e-4, 1.6)
            } else {
                (0.15, 2e-4, 1.3)
            };
            let f = (hc_force(k, b, n, x, xd) + 0.03 * rnd()).max(0.0);
            Sample {
                x_mm: x,
                xdot_mm_s: xd,
                force_n: f,
            }
        })
        .collect()
}

fn check(model: Model, forgetting: Forgetting) {
    let data = fixture();
    let (adaptive, l) = match forgetting {
        Forgetting::Static(l) => (false, l),
        Forgetting::Adaptive(_) => (true, f64::NAN),
    };
    let want = second_formulation(model, adaptive, l, &data);
    let mut est = Estimator::new(EstimatorConfig::reference(model, forgetting)).unwrap();
    let mut gated = 0;
    for (s, w) in data.iter().zip(&want) {
        let e = est.step(s);
        gated += e.updated as usize;
        let got = [e.params.k, e.params.b, e.params.n, e.lambda, e.e_est_n];
        for c in 0..5 {
            if c == 2 && model == Model::Kv {
                assert!(got[2].is_nan());
                continue;
            }
            let tol = 1e-12 * (1.0 + w[c].abs());
            assert!(
                (got[c] - w[c]).abs() <= tol,
                "{model} column {c}: {} vs {}",
                got[c],
                w[c]
            );
        }
    }
    assert!(
        gated > 100 && gated < data.len() - 50,
        "fixture should mix gated and ungated samples: {gated}"
    );
}

#[test]
fn kv_static_matches_the_second_formulation() {
    check(Model::Kv, Forgetting::Static(0.995));
}

#[test]
fn hc_static_matches_the_second_formulation() {
    check(Model::Hc, Forgetting::Static(0.999));
}

#[test]
fn hc_adaptive_matches_the_second_formulation() {
    check(Model::Hc, Forgetting::Adaptive(AdaptiveLambda::default()));
}

#[test]
fn kv_adaptive_matches_the_second_formulation() {
    check(Model::Kv, Forgetting::Adaptive(AdaptiveLambda::default()));
}

#[test]
fn first_sample_worked_by_hand() {
    // KV, λ = 1, θ0 = [0.5, 0.01], P0 = I, sample x = 2, ẋ = 10, F = 1.2 (as in the EWRLS unit
    // test): θ = [0.5 + 0.2/105, 0.01 + 1/105]; e_est = 1.2 − (2 θ0 + 10 θ1) = 0.1 − 0.1·104/105.
    let mut est = Estimator::new(EstimatorConfig::reference(
        Model::Kv,
        Forgetting::Static(1.0),
    ))
    .unwrap();
    let e = est.step(&Sample {
        x_mm: 2.0,
        xdot_mm_s: 10.0,
        force_n: 1.2,
    });
    assert!(e.updated);
    assert!((e.params.k - (0.5 + 0.2 / 105.0)).abs() < 1e-15);
    assert!((e.params.b - (0.01 + 1.0 / 105.0)).abs() < 1e-15);
    assert!((e.e_est_n - (0.1 - 0.1 * 104.0 / 105.0)).abs() < 1e-15);
    assert_eq!(e.lambda, 1.0);
}

#[test]
fn ungated_samples_change_nothing_but_report_everything() {
    let mut est = Estimator::new(EstimatorConfig::reference(
        Model::Hc,
        Forgetting::Adaptive(AdaptiveLambda::default()),
    ))
    .unwrap();
    // The first update uses λ(e_last = 0) = 1.
    let first = est.step(&Sample {
        x_mm: 3.0,
        xdot_mm_s: 1.0,
        force_n: 1.0,
    });
    assert!(first.updated && first.lambda == 1.0);
    let before = est.clone();
    let lambda_next = est
        .clone()
        .step(&Sample {
            x_mm: 3.0,
            xdot_mm_s: 1.0,
            force_n: 1.0,
        })
        .lambda;
    // Out of contact (x < 0), at the force threshold (F = 0.1) and at x = 0: no update.
    for s in [
        Sample {
            x_mm: -1.0,
            xdot_mm_s: 5.0,
            force_n: 0.7,
        },
        Sample {
            x_mm: 2.0,
            xdot_mm_s: 5.0,
            force_n: 0.1,
        },
        Sample {
            x_mm: 0.0,
            xdot_mm_s: 5.0,
            force_n: 2.0,
        },
    ] {
        let e = est.step(&s);
        assert!(!e.updated);
        assert_eq!(
            e.lambda, lambda_next,
            "λ is still reported, from the unchanged e_last"
        );
        let f_model = e.params.force(s.x_mm, s.xdot_mm_s);
        assert_eq!(e.e_est_n, s.force_n - f_model);
    }
    assert_eq!(est.raw_params(), before.raw_params());
    assert_eq!(est.covariance_trace(), before.covariance_trace());
    // Outside (x < 0) the model force is 0, so e_est = F.
    let e = est.step(&Sample {
        x_mm: -0.5,
        xdot_mm_s: 0.0,
        force_n: 0.3,
    });
    assert_eq!(e.e_est_n, 0.3);
}

/// Eq. 4.11-like persistent excitation around `x0`.
fn excite(x0: f64, i: usize) -> (f64, f64) {
    let t = i as f64 / 200.0;
    let w = std::f64::consts::TAU;
    let x = x0 + 1.2 * (w * 0.6 * t).sin() + 0.9 * (w * 1.5 * t).sin() + 0.5 * (w * 2.4 * t).sin();
    let xd = 1.2 * w * 0.6 * (w * 0.6 * t).cos()
        + 0.9 * w * 1.5 * (w * 1.5 * t).cos()
        + 0.5 * w * 2.4 * (w * 2.4 * t).cos();
    (x, xd)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn noiseless_kv_converges_to_the_truth(k in 0.05f64..1.0, b in 0.0f64..0.02, x0 in 3.0f64..6.0, lambda in 0.98f64..0.995) {
        // With λ < 1 the prior P0 = I, θ0 is forgotten geometrically (λ^3000 < 3e-7).
        let mut est = Estimator::new(EstimatorConfig::reference(Model::Kv, Forgetting::Static(lambda))).unwrap();
        for i in 0..3000 {
            let (x, xd) = excite(x0, i);
            est.step(&Sample { x_mm: x, xdot_mm_s: xd, force_n: kv_force(k, b, x, xd) });
        }
        let p = est.params();
        prop_assert!((p.k - k).abs() < 1e-6, "k {} vs {}", p.k, k);
        prop_assert!((p.b - b).abs() < 1e-6, "b {} vs {}", p.b, b);
    }

    #[test]
    fn noiseless_hc_without_damping_is_recovered_exactly(k in 0.05f64..0.5, n in 1.0f64..2.5, x0 in 4.0f64..6.0) {
        // With B = 0 the log-linear form ln F = ln K + n ln x is exact.
        let mut est = Estimator::new(EstimatorConfig::reference(Model::Hc, Forgetting::Static(0.995))).unwrap();
        for i in 0..3000 {
            let (x, xd) = excite(x0, i);
            est.step(&Sample { x_mm: x, xdot_mm_s: xd, force_n: hc_force(k, 0.0, n, x, xd) });
        }
        prop_assert!(est.updates() > 2000, "most samples in contact: {}", est.updates());
        let p = est.params();
        prop_assert!((p.k - k).abs() < 1e-6 * k, "k {} vs {}", p.k, k);
        prop_assert!((p.n - n).abs() < 1e-6, "n {} vs {}", p.n, n);
        prop_assert!(p.b.abs() < 1e-9, "b {}", p.b);
    }

    #[test]
    fn noiseless_hc_converges_within_the_linearisation_bias(k in 0.05f64..0.3, bk in 0.0f64..2.5e-3, n in 1.2f64..2.0, x0 in 3.5f64..6.0) {
        // ln(1 + (B/K)ẋ) ≈ (B/K)ẋ with |B ẋ/K| ≤ 0.06 here: the estimate is biased by O(u²).
        let b = bk * k;
        let mut est = Estimator::new(EstimatorConfig::reference(Model::Hc, Forgetting::Static(0.995))).unwrap();
        for i in 0..4000 {
            let (x, xd) = excite(x0, i);
            est.step(&Sample { x_mm: x, xdot_mm_s: xd, force_n: hc_force(k, b, n, x, xd) });
        }
        let p = est.params();
        prop_assert!((p.k - k).abs() < 0.01 * k, "k {} vs {}", p.k, k);
        prop_assert!((p.n - n).abs() < 0.01, "n {} vs {}", p.n, n);
        prop_assert!((p.b - b).abs() < 0.05 * b + 2e-5, "b {} vs {}", p.b, b);
    }
}
