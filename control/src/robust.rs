//! Guards for the live stations, beyond the thesis (docs/ARCHITECTURE.md#algorithms-beyond-the-thesis). All are off in reference
//! mode, so `teleop-lab estimate` reproduces `docs/ESTIMATION.md` exactly.
//!
//! - A **covariance bound**: when excitation is poor (holding still, §6.1), λ < 1 divides P by λ
//!   every sample and P winds up; bounding its trace keeps the next contact from producing a
//!   violent jump in θ̂.
//! - A **passivity projection**: only physical parameters are published (K > 0, B ≥ 0, n in a
//!   configured range), so the master's virtual environment never injects energy.
//! - The **validity gate** of eq. 2.22a lives in [`crate::gate`].
//! - **Drift-aware forgetting**: λ also answers a persistent signed error, the sign of a
//!   changing material ([`crate::drift`]).

use crate::drift::DriftForgetting;
use crate::model::{Model, Params};
use crate::ConfigError;
use nalgebra::SMatrix;

/// Options that harden the estimator for live use. `RobustOptions::default()` is all off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustOptions {
    /// Upper bound on trace(P); P is scaled down to it after an update that exceeds it.
    pub covariance_trace_max: Option<f64>,
    /// Project published parameters onto the passive set.
    pub passivity: Option<PassivityProjection>,
    /// Update only where the Hunt-Crossley log-linearisation holds (eq. 2.22a).
    pub hc_validity_gate: bool,
    /// The largest B/K (s/mm) the validity gate believes, so that a wild early estimate of
    /// θ1 = B/K cannot shut the gate on every sample (and so freeze the estimate that is
    /// wrong). With 0.005 s/mm, motions slower than 20 mm/s always pass.
    pub hc_validity_bk_max_s_mm: f64,
    /// Drift-aware forgetting ([`crate::drift`]): the adaptive λ also answers the mean error.
    pub drift: Option<DriftForgetting>,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions {
            covariance_trace_max: None,
            passivity: None,
            hc_validity_gate: false,
            hc_validity_bk_max_s_mm: 0.005,
            drift: None,
        }
    }
}

impl RobustOptions {
    /// Defaults for the live stations: trace(P) ≤ 10 (P₀ = I has trace 2 or 3), B ≥ 0,
    /// 1 ≤ n ≤ 3, and the validity gate on.
    pub fn live() -> Self {
        RobustOptions {
            covariance_trace_max: Some(10.0),
            passivity: Some(PassivityProjection::default()),
            hc_validity_gate: true,
            hc_validity_bk_max_s_mm: 0.005,
            drift: None,
        }
    }

    /// Checks the options' values.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(t) = self.covariance_trace_max {
            ConfigError::check("covariance_trace_max", t, t > 0.0, "> 0")?;
        }
        if let Some(p) = self.passivity {
            p.validate()?;
        }
        ConfigError::check(
            "hc_validity_bk_max_s_mm",
            self.hc_validity_bk_max_s_mm,
            self.hc_validity_bk_max_s_mm > 0.0,
            "> 0 s/mm",
        )?;
        if let Some(d) = self.drift {
            d.validate()?;
        }
        Ok(())
    }
}

/// Scales P so that trace(P) ≤ `trace_max`; returns true when it did.
#[inline]
pub fn bound_covariance<const N: usize>(p: &mut SMatrix<f64, N, N>, trace_max: f64) -> bool {
    let trace = p.trace();
    if trace > trace_max {
        *p *= trace_max / trace;
        true
    } else {
        false
    }
}

/// The passive set that published parameters are projected onto.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassivityProjection {
    /// Smallest stiffness published (N/mm or N/mm^n); keeps K strictly positive.
    pub k_min: f64,
    /// Smallest Hunt-Crossley exponent published.
    pub n_min: f64,
    /// Largest Hunt-Crossley exponent published.
    pub n_max: f64,
}

impl Default for PassivityProjection {
    fn default() -> Self {
        PassivityProjection {
            k_min: 1e-6,
            n_min: 1.0,
            n_max: 3.0,
        }
    }
}

impl PassivityProjection {
    /// Checks k_min > 0 and 0 < n_min ≤ n_max.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check("k_min", self.k_min, self.k_min > 0.0, "> 0")?;
        ConfigError::check("n_min", self.n_min, self.n_min > 0.0, "> 0")?;
        ConfigError::check("n_max", self.n_max, self.n_max >= self.n_min, ">= n_min")?;
        Ok(())
    }

    /// K ≥ k_min, B ≥ 0, n clamped to [n_min, n_max] (Hunt-Crossley).
    #[inline]
    pub fn project(&self, p: Params) -> Params {
        let k = if p.k.is_nan() {
            self.k_min
        } else {
            p.k.max(self.k_min)
        };
        let b = if p.b.is_nan() { 0.0 } else { p.b.max(0.0) };
        match p.model {
            Model::Kv => Params::kv(k, b),
            Model::Hc => {
                let n = if p.n.is_nan() {
                    self.n_min
                } else {
                    p.n.clamp(self.n_min, self.n_max)
                };
                Params::hc(k, b, n)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_makes_parameters_passive() {
        let pp = PassivityProjection::default();
        let q = pp.project(Params::hc(0.1, -2e-4, 4.2));
        assert_eq!((q.k, q.b, q.n), (0.1, 0.0, 3.0));
        let q = pp.project(Params::kv(-0.3, 0.01));
        assert_eq!((q.k, q.b), (1e-6, 0.01));
        assert!(q.n.is_nan());
        let q = pp.project(Params::hc(f64::NAN, f64::NAN, f64::NAN));
        assert!(q.is_finite());
    }

    #[test]
    fn covariance_bound_scales_down_only() {
        let mut p = SMatrix::<f64, 3, 3>::identity() * 20.0;
        assert!(bound_covariance(&mut p, 10.0));
        assert!((p.trace() - 10.0).abs() < 1e-12);
        assert!(!bound_covariance(&mut p, 10.0 + 1e-9));
    }

    #[test]
    fn invalid_options_are_named() {
        let mut o = RobustOptions::live();
        o.passivity = Some(PassivityProjection {
            n_min: 2.0,
            n_max: 1.0,
            ..Default::default()
        });
        assert_eq!(o.validate().unwrap_err().name, "n_max");
    }
}
