//! Memoryless contact laws: Kelvin-Voigt (eq. 4.1) and Hunt-Crossley (eq. 4.2), with the force
//! clipped at zero (a real surface pushes, it never pulls). Hunt-Crossley's pⁿ comes from a
//! [`Power`] cache (see [`super::transcendental`]).

use super::transcendental::Power;
use teleop_control::model::kv_force;

/// Kelvin-Voigt environment, F = max(0, K p + B ṗ) for p ≥ 0 (eq. 4.1), p the penetration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kv {
    /// Stiffness K in N/mm.
    pub k: f64,
    /// Damping B in N·s/mm.
    pub b: f64,
    /// Surface position along the tool axis in mm (penetration p = x_tool − surface).
    pub surface_mm: f64,
}

impl Kv {
    /// Contact force in N (≥ 0) at tool position `x_tool_mm` and velocity `xdot_mm_s`.
    pub fn force_n(&self, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        kv_force(self.k, self.b, x_tool_mm - self.surface_mm, xdot_mm_s).max(0.0)
    }
}

/// Hunt-Crossley environment, F = max(0, K pⁿ + B pⁿ ṗ) for p > 0 (eq. 4.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hc {
    /// Stiffness K in N/mm^n.
    pub k: f64,
    /// Damping B in N·s/mm^(n+1).
    pub b: f64,
    /// Exponent n (dimensionless).
    pub n: f64,
    /// Surface position along the tool axis in mm.
    pub surface_mm: f64,
    /// pⁿ near the last penetration.
    pow: Power,
}

impl Hc {
    /// The law K pⁿ + B pⁿ ṗ with its surface at `surface_mm`.
    pub fn new(k: f64, b: f64, n: f64, surface_mm: f64) -> Self {
        Hc {
            k,
            b,
            n,
            surface_mm,
            pow: Power::default(),
        }
    }

    /// Contact force in N (≥ 0) at tool position `x_tool_mm` and velocity `xdot_mm_s`:
    /// `teleop_control::model::hc_force` clipped at zero, pⁿ from the cache.
    pub fn force_n(&mut self, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        let p = x_tool_mm - self.surface_mm;
        if p.is_nan() || p <= 0.0 {
            return 0.0;
        }
        let pn = self.pow.pow(p, self.n);
        (self.k * pn + self.b * pn * xdot_mm_s).max(0.0)
    }

    /// Exact `powf` at every call when `on` (the baseline), the cache otherwise.
    pub fn set_reference_physics(&mut self, on: bool) {
        self.pow.set_reference(on);
    }
}
