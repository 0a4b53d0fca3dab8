//! The operator's hand holding the stylus: a mass on a spring-damper around the intended motion.
//!
//! `m ẍ = K_h (x_d − x) + B_h (ẋ_d − ẋ) − F_felt`
//!
//! `x_d`, `ẋ_d` are what the operator means to do, `F_felt` the force the device renders on the
//! stylus (positive resisting penetration, i.e. pushing the stylus back along −x). Defaults:
//! K_h = 0.3 N/mm and B_h = 0.008 N·s/mm, a relaxed grasp at the soft end of measured human arm
//! impedance (a few hundred N/m); m = 0.25 kg for the hand, fingers and stylus. Free hand: 5.5 Hz,
//! damping ratio 0.46. The soft grasp matters: holding 2.9 N takes the intention ~10 mm past the
//! stylus, and direct force feedback with delay is expected to go unstable with a soft hand
//! (docs/ARCHITECTURE.md#algorithms-beyond-the-thesis). Integrated by semi-implicit Euler at `substep_s` (default 0.5 ms).

use serde::{Deserialize, Serialize};

use crate::error::{in_range, non_negative, positive, ConfigError};

/// Hand + stylus impedance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Grasp stiffness K_h in N/mm (default 0.3).
    pub stiffness_n_mm: f64,
    /// Grasp damping B_h in N·s/mm (default 0.008).
    pub damping_n_s_mm: f64,
    /// Hand + stylus mass in kg (default 0.25).
    pub mass_kg: f64,
    /// Integration step in s (default 5e-4).
    pub substep_s: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        HandParams {
            stiffness_n_mm: 0.3,
            damping_n_s_mm: 0.008,
            mass_kg: 0.25,
            substep_s: 5e-4,
        }
    }
}

impl HandParams {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("hand.stiffness_n_mm", self.stiffness_n_mm)?;
        non_negative("hand.damping_n_s_mm", self.damping_n_s_mm)?;
        positive("hand.mass_kg", self.mass_kg)?;
        in_range("hand.substep_s", self.substep_s, 1e-6, 1e-2)
    }
}

/// The hand's state: stylus position and velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hand {
    p: HandParams,
    pub x_mm: f64,
    pub xdot_mm_s: f64,
}

impl Hand {
    pub fn new(p: HandParams, x0_mm: f64) -> Self {
        Hand {
            p,
            x_mm: x0_mm,
            xdot_mm_s: 0.0,
        }
    }

    /// Advance `dt_s` with the intention (`x_d_mm`, `xdot_d_mm_s`) and felt force held.
    pub fn step(&mut self, dt_s: f64, x_d_mm: f64, xdot_d_mm_s: f64, f_felt_n: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let f_felt = if f_felt_n.is_finite() { f_felt_n } else { 0.0 };
        let n = (dt_s / self.p.substep_s).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let m = self.p.mass_kg * 1e-3; // kg → N·s²/mm
        for _ in 0..n {
            let f = self.p.stiffness_n_mm * (x_d_mm - self.x_mm)
                + self.p.damping_n_s_mm * (xdot_d_mm_s - self.xdot_mm_s)
                - f_felt;
            self.xdot_mm_s += f / m * h;
            self.x_mm += self.xdot_mm_s * h;
        }
    }
}
