//! When an estimator update may run.
//!
//! Reference mode (`docs/ESTIMATION.md`): the update at sample k runs iff x[k] > 0 and F[k] > 0.1 N,
//! both strict — the thesis's contact threshold. The live stations may add the
//! log-linearisation validity condition of eq. 2.22a.

/// The contact gate: x > `x_min_mm` and F > `f_min_n`, both strict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateGate {
    /// Minimum penetration in mm (reference: 0.0).
    pub x_min_mm: f64,
    /// Contact force threshold in N (reference: 0.1, thesis §6.1.3).
    pub f_min_n: f64,
}

impl UpdateGate {
    /// The reference gate: x > 0 mm, F > 0.1 N.
    pub const REFERENCE: UpdateGate = UpdateGate {
        x_min_mm: 0.0,
        f_min_n: 0.1,
    };

    /// True when a sample may update the estimate. Non-finite inputs never pass.
    #[inline]
    pub fn in_contact(&self, x_mm: f64, xdot_mm_s: f64, force_n: f64) -> bool {
        x_mm > self.x_min_mm
            && force_n > self.f_min_n
            && xdot_mm_s.is_finite()
            && x_mm.is_finite()
            && force_n.is_finite()
    }
}

impl Default for UpdateGate {
    fn default() -> Self {
        UpdateGate::REFERENCE
    }
}

/// The log-linearisation validity condition (eq. 2.22a): |B ẋ / K| < 0.1.
///
/// With θ = [ln K, B/K, n] this is |θ1 · ẋ| < 0.1; `b_over_k` is θ1 in s/mm.
#[inline]
pub fn hc_linearisation_holds(b_over_k: f64, xdot_mm_s: f64) -> bool {
    (b_over_k * xdot_mm_s).abs() < 0.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_gate_is_strict() {
        let g = UpdateGate::REFERENCE;
        assert!(g.in_contact(1e-9, 0.0, 0.1000001));
        assert!(!g.in_contact(0.0, 0.0, 1.0), "x = 0 fails (strict)");
        assert!(!g.in_contact(1.0, 0.0, 0.1), "F = 0.1 fails (strict)");
        assert!(!g.in_contact(-1.0, 0.0, 1.0));
        assert!(!g.in_contact(1.0, f64::NAN, 1.0));
        assert!(!g.in_contact(f64::NAN, 0.0, 1.0));
        assert!(!g.in_contact(f64::INFINITY, 0.0, 1.0));
    }

    #[test]
    fn validity_uses_b_over_k() {
        // K = 0.08, B = 1.5e-4 → B/K = 1.875e-3 s/mm; the limit is 0.1 K/B = 53.3 mm/s.
        let bk = 1.5e-4 / 0.08;
        assert!(hc_linearisation_holds(bk, 53.0));
        assert!(!hc_linearisation_holds(bk, -53.4));
        assert!(
            hc_linearisation_holds(-bk, 20.0),
            "sign of B does not matter"
        );
    }
}
