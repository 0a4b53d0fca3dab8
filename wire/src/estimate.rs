//! The contact model's newest estimate as both cores report it in their status: the
//! parameters, λ and e_est of the step that produced them, and the slave's confidence.

use crate::message::{ContactParams, ParameterUpdate};
use serde::Serialize;

/// An estimate in a status snapshot; NaN (confidence 0) where unknown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimateStatus {
    /// K (eq. 4.2 / 4.4).
    pub k: f64,
    /// B.
    pub b: f64,
    /// n (NaN for Kelvin-Voigt).
    pub n: f64,
    /// λ, the forgetting factor of the step (eq. 6.7).
    pub lambda: f64,
    /// e_est, the estimation error of the step, N (eq. 4.8).
    pub e_est_n: f64,
    /// How far the slave trusts the model, in [0, 1].
    pub confidence: f64,
}

impl Default for EstimateStatus {
    /// [`EstimateStatus::UNKNOWN`].
    fn default() -> Self {
        EstimateStatus::UNKNOWN
    }
}

impl EstimateStatus {
    /// Nothing known yet.
    pub const UNKNOWN: EstimateStatus = EstimateStatus {
        k: f64::NAN,
        b: f64::NAN,
        n: f64::NAN,
        lambda: f64::NAN,
        e_est_n: f64::NAN,
        confidence: 0.0,
    };

    /// K, B and n of `params` (n NaN for Kelvin-Voigt), with λ, e_est and the confidence
    /// unknown.
    pub fn of_params(params: ContactParams) -> EstimateStatus {
        let (k, b, n) = match params {
            ContactParams::Kv { k, b } => (k, b, f64::NAN),
            ContactParams::Hc { k, b, n } => (k, b, n),
        };
        EstimateStatus {
            k,
            b,
            n,
            ..EstimateStatus::UNKNOWN
        }
    }
}

impl From<&ParameterUpdate> for EstimateStatus {
    fn from(u: &ParameterUpdate) -> EstimateStatus {
        EstimateStatus {
            lambda: u.lambda,
            e_est_n: u.e_est_n,
            confidence: u.confidence,
            ..EstimateStatus::of_params(u.params)
        }
    }
}
