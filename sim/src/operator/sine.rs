//! The open-loop trajectory of thesis §4.3.2, eq. 4.11, which replaced the master's input in the
//! estimation experiments (no hand, no force feedback):
//!
//! `x(t) = x0 + 1.2 sin(2π·0.6 t) + 2.3 sin(2π·1.5 t) + 1.6 sin(2π·2.4 t)` (mm),
//!
//! with the analytic velocity `ẋ(t) = Σ 2π f_i A_i cos(2π f_i t)`. x0 defaults to 4.5 mm, so the
//! motion spans about −0.6 … 9.6 mm (the thesis does not print x0; 4.5 mm keeps the tool mostly
//! in the foam and reaches ~3 N at the deepest point).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::HandOutput;
use crate::error::{finite, ConfigError};

/// (amplitude mm, frequency Hz) of the three components of eq. 4.11.
pub const COMPONENTS: [(f64, f64); 3] = [(1.2, 0.6), (2.3, 1.5), (1.6, 2.4)];

/// Parameters of the eq. 4.11 trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SineParams {
    /// Offset x0 in mm (default 4.5).
    pub x0_mm: f64,
}

impl Default for SineParams {
    fn default() -> Self {
        SineParams { x0_mm: 4.5 }
    }
}

impl SineParams {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("sine.x0_mm", self.x0_mm)
    }
}

/// Eq. 4.11 as an operator: position and velocity are functions of `t_s` only.
#[derive(Debug, Clone, PartialEq)]
pub struct SineOperator {
    /// The parameters.
    pub params: SineParams,
}

impl SineOperator {
    /// The trajectory at `t_s`.
    pub fn at(&self, t_s: f64) -> HandOutput {
        let (mut x, mut v) = (self.params.x0_mm, 0.0);
        for (a, f) in COMPONENTS {
            let w = 2.0 * PI * f;
            x += a * (w * t_s).sin();
            v += a * w * (w * t_s).cos();
        }
        HandOutput {
            x_mm: x,
            xdot_mm_s: v,
            x_intent_mm: x,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_eq_4_11_and_its_derivative() {
        let op = SineOperator {
            params: SineParams::default(),
        };
        for i in 0..500 {
            let t = i as f64 * 0.013;
            let x = 4.5
                + 1.2 * (2.0 * PI * 0.6 * t).sin()
                + 2.3 * (2.0 * PI * 1.5 * t).sin()
                + 1.6 * (2.0 * PI * 2.4 * t).sin();
            let o = op.at(t);
            assert!((o.x_mm - x).abs() < 1e-12);
            let h = 1e-6;
            let fd = (op.at(t + h).x_mm - op.at(t - h).x_mm) / (2.0 * h);
            assert!((o.xdot_mm_s - fd).abs() < 1e-5);
        }
        assert_eq!(op.at(0.0).x_mm, 4.5);
    }
}
