//! The optimal solution (thesis §4.2.3): one parameter set fitted offline to a whole record.
//!
//! The fit uses the samples that pass the reference update gate (x > 0, F > 0.1 N), the same
//! samples over which the estimation RMSE is taken, so the two are comparable.
//! - Kelvin-Voigt: linear least squares of F = K x + B ẋ.
//! - Hunt-Crossley: nonlinear least squares of F = xⁿ (K + B ẋ) *in newtons*
//!   (Levenberg–Marquardt), started from the log-linear fit of eq. 4.3.

use crate::estimator::Sample;
use crate::gate::UpdateGate;
use crate::model::{Model, Params};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use thiserror::Error;

/// Why a fit could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    /// Fewer in-contact samples than parameters (plus one).
    #[error("only {got} samples are in contact (x > 0 mm and F > 0.1 N); the {model} fit needs at least {need}")]
    TooFewSamples {
        /// In-contact samples found.
        got: usize,
        /// Samples needed.
        need: usize,
        /// The model being fitted.
        model: Model,
    },
    /// The regressors do not determine the parameters (e.g. the velocity never changes).
    #[error("the in-contact samples do not determine the {model} parameters (rank-deficient regressors: is the motion exciting enough?)")]
    RankDeficient {
        /// The model being fitted.
        model: Model,
    },
}

/// The optimal solution and how well it explains the record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// The fitted parameters.
    pub params: Params,
    /// RMSE of F − F_model over the fitted samples, N.
    pub rmse_n: f64,
    /// Coefficient of determination over the fitted samples.
    pub r2: f64,
    /// Number of samples fitted (those passing the reference gate).
    pub samples: usize,
    /// For Hunt-Crossley, the log-linear starting point; equal to `params` for Kelvin-Voigt.
    pub log_linear: Params,
}

/// Fits `model` to the in-contact samples of `samples`.
pub fn optimal_solution(samples: &[Sample], model: Model) -> Result<Fit, FitError> {
    let gate = UpdateGate::REFERENCE;
    let used: Vec<Sample> = samples
        .iter()
        .copied()
        .filter(|s| gate.in_contact(s.x_mm, s.xdot_mm_s, s.force_n))
        .collect();
    let need = match model {
        Model::Kv => 3,
        Model::Hc => 4,
    };
    if used.len() < need {
        return Err(FitError::TooFewSamples {
            got: used.len(),
            need,
            model,
        });
    }
    let (params, log_linear) = match model {
        Model::Kv => {
            let theta = least_squares(&used, |s| vec![s.x_mm, s.xdot_mm_s], |s| s.force_n)
                .ok_or(FitError::RankDeficient { model })?;
            let p = Params::kv(theta[0], theta[1]);
            (p, p)
        }
        Model::Hc => {
            let theta = least_squares(
                &used,
                |s| vec![1.0, s.xdot_mm_s, s.x_mm.ln()],
                |s| s.force_n.ln(),
            )
            .ok_or(FitError::RankDeficient { model })?;
            let k = theta[0].exp();
            let start = Params::hc(k, theta[1] * k, theta[2]);
            (levenberg_marquardt_hc(&used, start), start)
        }
    };
    let (rmse_n, r2) = goodness(&used, &params);
    Ok(Fit {
        params,
        rmse_n,
        r2,
        samples: used.len(),
        log_linear,
    })
}

/// Linear least squares by SVD: minimises Σ (y(s) − φ(s)ᵀθ)².
fn least_squares(
    used: &[Sample],
    phi: impl Fn(&Sample) -> Vec<f64>,
    y: impl Fn(&Sample) -> f64,
) -> Option<DVector<f64>> {
    let cols = phi(&used[0]).len();
    let a = DMatrix::from_row_iterator(used.len(), cols, used.iter().flat_map(&phi));
    let b = DVector::from_iterator(used.len(), used.iter().map(&y));
    let svd = a.svd(true, true);
    let smax = svd.singular_values.max();
    if smax.is_nan() || smax <= 0.0 || svd.singular_values.min() <= smax * 1e-12 {
        return None;
    }
    svd.solve(&b, smax * 1e-12).ok()
}

/// RMSE (N) and R² of `params` on `used`.
fn goodness(used: &[Sample], params: &Params) -> (f64, f64) {
    let n = used.len() as f64;
    let mean = used.iter().map(|s| s.force_n).sum::<f64>() / n;
    let ss_res: f64 = used
        .iter()
        .map(|s| (s.force_n - params.force(s.x_mm, s.xdot_mm_s)).powi(2))
        .sum();
    let ss_tot: f64 = used.iter().map(|s| (s.force_n - mean).powi(2)).sum();
    ((ss_res / n).sqrt(), 1.0 - ss_res / ss_tot)
}

/// Σ r² and the normal-equation pieces JᵀJ, Jᵀr for r = F − xⁿ(K + B ẋ), p = (K, B, n).
fn hc_normal(used: &[Sample], p: &Vector3<f64>) -> (f64, Matrix3<f64>, Vector3<f64>) {
    let mut cost = 0.0;
    let mut jtj = Matrix3::zeros();
    let mut jtr = Vector3::zeros();
    for s in used {
        let lx = s.x_mm.ln();
        let xn = (p[2] * lx).exp();
        let r = s.force_n - xn * (p[0] + p[1] * s.xdot_mm_s);
        // ∂F_model/∂(K, B, n); r's Jacobian is its negative (the sign cancels in the step).
        let g = Vector3::new(xn, xn * s.xdot_mm_s, (p[0] + p[1] * s.xdot_mm_s) * xn * lx);
        cost += r * r;
        jtj += g * g.transpose();
        jtr += g * r;
    }
    (cost, jtj, jtr)
}

/// Levenberg–Marquardt with Marquardt's diagonal scaling, from `start`.
fn levenberg_marquardt_hc(used: &[Sample], start: Params) -> Params {
    let mut p = Vector3::new(start.k, start.b, start.n);
    let (mut cost, mut jtj, mut jtr) = hc_normal(used, &p);
    let mut mu = 1e-3;
    for _ in 0..500 {
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj;
            for i in 0..3 {
                a[(i, i)] += mu * jtj[(i, i)].max(1e-300);
            }
            let Some(step) = a.lu().solve(&jtr) else {
                mu *= 10.0;
                continue;
            };
            let trial = p + step;
            let (c, jj, jr) = hc_normal(used, &trial);
            if c.is_finite() && c <= cost {
                let rel = (cost - c) / cost.max(1e-300);
                let small_step = step
                    .abs()
                    .iter()
                    .zip(p.iter())
                    .all(|(d, v)| *d <= 1e-14 * (v.abs() + 1e-12));
                p = trial;
                cost = c;
                jtj = jj;
                jtr = jr;
                mu = (mu / 3.0).max(1e-12);
                improved = !(rel < 1e-15 || small_step);
                break;
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    Params::hc(p[0], p[1], p[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trajectory(n: usize, f: impl Fn(f64, f64) -> f64) -> Vec<Sample> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 200.0;
                let w = 2.0 * std::f64::consts::PI;
                // Eq. 4.11 with x0 = 4.5 mm.
                let x = 4.5
                    + 1.2 * (w * 0.6 * t).sin()
                    + 2.3 * (w * 1.5 * t).sin()
                    + 1.6 * (w * 2.4 * t).sin();
                let xd = 1.2 * w * 0.6 * (w * 0.6 * t).cos()
                    + 2.3 * w * 1.5 * (w * 1.5 * t).cos()
                    + 1.6 * w * 2.4 * (w * 2.4 * t).cos();
                Sample {
                    x_mm: x,
                    xdot_mm_s: xd,
                    force_n: f(x, xd).max(0.0),
                }
            })
            .collect()
    }

    #[test]
    fn kv_fit_recovers_noiseless_parameters() {
        let data = trajectory(
            4000,
            |x, xd| if x >= 0.0 { 0.2 * x + 0.004 * xd } else { 0.0 },
        );
        let fit = optimal_solution(&data, Model::Kv).unwrap();
        // Where the force clips at zero the model is not exact, so only gated samples are fitted:
        // those have F > 0.1 and hence are unclipped.
        assert!((fit.params.k - 0.2).abs() < 1e-9, "{:?}", fit.params);
        assert!((fit.params.b - 0.004).abs() < 1e-9);
        assert!(fit.rmse_n < 1e-9 && (fit.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn hc_fit_recovers_noiseless_parameters() {
        let (k, b, n) = (0.08, 1.5e-4, 1.6);
        let data = trajectory(4000, |x, xd| crate::model::hc_force(k, b, n, x, xd));
        let fit = optimal_solution(&data, Model::Hc).unwrap();
        assert!(
            (fit.params.k - k).abs() < 1e-9 * k.max(1.0),
            "{:?}",
            fit.params
        );
        assert!((fit.params.b - b).abs() < 1e-10);
        assert!((fit.params.n - n).abs() < 1e-9);
        assert!(fit.rmse_n < 1e-10);
    }

    #[test]
    fn nonlinear_fit_beats_the_log_linear_start_on_noisy_data() {
        // Deterministic "noise": a fixed pattern that the log transform weights unevenly.
        let (k, b, n) = (0.08, 1.5e-4, 1.6);
        let data: Vec<Sample> = trajectory(6000, |x, xd| crate::model::hc_force(k, b, n, x, xd))
            .into_iter()
            .enumerate()
            .map(|(i, mut s)| {
                s.force_n += 0.05 * ((i * 7919 % 1000) as f64 / 500.0 - 1.0);
                s
            })
            .collect();
        let fit = optimal_solution(&data, Model::Hc).unwrap();
        let used: Vec<Sample> = data
            .iter()
            .copied()
            .filter(|s| UpdateGate::REFERENCE.in_contact(s.x_mm, s.xdot_mm_s, s.force_n))
            .collect();
        let (rmse_start, _) = goodness(&used, &fit.log_linear);
        assert!(fit.rmse_n < rmse_start, "{} vs {}", fit.rmse_n, rmse_start);
        // At the optimum the gradient Jᵀr vanishes (relative to its scale).
        let p = Vector3::new(fit.params.k, fit.params.b, fit.params.n);
        let (_, jtj, jtr) = hc_normal(&used, &p);
        for i in 0..3 {
            assert!(
                jtr[i].abs() <= 1e-7 * (jtj[(i, i)].sqrt() * (used.len() as f64).sqrt()),
                "grad {i} = {}",
                jtr[i]
            );
        }
        assert!((fit.params.n - n).abs() < 0.05 && fit.r2 > 0.98);
    }

    #[test]
    fn too_little_contact_is_an_error() {
        let data = vec![
            Sample {
                x_mm: 1.0,
                xdot_mm_s: 0.0,
                force_n: 0.5
            };
            2
        ];
        let e = optimal_solution(&data, Model::Hc).unwrap_err();
        assert!(matches!(
            e,
            FitError::TooFewSamples {
                got: 2,
                need: 4,
                ..
            }
        ));
        assert!(e.to_string().contains("only 2 samples"));
        let flat = vec![
            Sample {
                x_mm: 1.0,
                xdot_mm_s: 0.0,
                force_n: 0.5
            };
            20
        ];
        assert!(matches!(
            optimal_solution(&flat, Model::Kv),
            Err(FitError::RankDeficient { .. })
        ));
    }
}
