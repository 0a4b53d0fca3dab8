//! The contact laws' transcendental functions at the cost of a polynomial.
//!
//! The slave's physics runs at the force sensor's 10 kHz (thesis §3.1.3), so a 60-s trial
//! evaluates its contact law 600 000 times; the foam's `ln`/`exp` pair per law and its air-state
//! `exp`, or the Hunt-Crossley `powf`, were most of a trial's time. Between two sub-steps the
//! penetration moves by about a micrometre, so both are evaluated near a cached value:
//!
//! - **pⁿ** ([`Power`]): at an anchor p₀ the power p₀ⁿ is computed exactly (`powf`); near it
//!   `pⁿ = p₀ⁿ (1 + u)ⁿ`, `u = (p − p₀) / p₀`, is the binomial series `Σ_{j ≤ 6} C(n, j) uʲ`,
//!   used while |u| ≤ 1/64 and re-anchored at p when the tool has moved further. The series'
//!   remainder is below `|C(n, 7)| U⁷ / (1 − U)` relative, U = 1/64 (≤ 2e-15 for 1 < n ≤ 3, the
//!   thesis's range; checked per exponent: where the bound exceeds 1e-14, every call is exact).
//!   A tool moving at 10 mm/s 5 mm deep re-anchors every ~80 sub-steps.
//! - **(1 − e⁻ᶻ)/z** ([`one_minus_exp_neg_over_z`]) for the foam's air state over one sub-step,
//!   where z = rate · dt is ~1e-5: its Taylor polynomial to z⁵ below z = 1e-2 (remainder
//!   < z⁶/5040 ≤ 2e-16), the exact expression above. It steps the state without a division.
//!
//! So a sub-step's force differs from the exact one by a few parts in 10¹⁵ — far below the
//! sensor's 0.0625 N quantum — and costs a handful of multiplications. [`Power::reference`]
//! switches a cache to the exact functions on every call: the old integration, kept as the
//! baseline for tests and the trial bench.

/// Largest |u| the series is used for.
const U_MAX: f64 = 1.0 / 64.0;
/// Series order J: terms u⁰ … u^J.
const ORDER: usize = 6;
/// Largest remainder bound (relative) accepted; above it every call is exact.
const MAX_REL_ERROR: f64 = 1e-14;
/// Below this z, (1 − e⁻ᶻ)/z is its Taylor polynomial to z⁵.
const EXP_SERIES_MAX: f64 = 1e-2;

/// pⁿ for p > 0, cached near the last anchor (module doc). The exponent is given on every
/// call, so a caller whose n changes (a public field) never reads a stale series.
#[derive(Debug, Clone, Copy)]
pub struct Power {
    /// The exponent the coefficients belong to (NaN before the first call).
    n: f64,
    /// C(n, j), j = 0 … ORDER.
    coef: [f64; ORDER + 1],
    /// Whether the series is accurate enough for this n.
    series_ok: bool,
    /// The anchor p₀ (0 = none yet).
    anchor: f64,
    /// 1 / p₀.
    inv_anchor: f64,
    /// p₀ⁿ, exact.
    anchor_pow: f64,
    /// Exact `powf` on every call (the reference path).
    reference: bool,
}

impl Default for Power {
    fn default() -> Self {
        Power {
            n: f64::NAN,
            coef: [0.0; ORDER + 1],
            series_ok: false,
            anchor: 0.0,
            inv_anchor: 0.0,
            anchor_pow: 0.0,
            reference: false,
        }
    }
}

/// A cache is not part of a material's value: two equal laws compare equal whatever they last
/// evaluated. Only the mode (cached or reference) counts.
impl PartialEq for Power {
    fn eq(&self, other: &Self) -> bool {
        self.reference == other.reference
    }
}

impl Power {
    /// `p_mm`ⁿ for `p_mm` > 0 (the caller handles p ≤ 0 and non-finite p).
    #[inline]
    pub fn pow(&mut self, p_mm: f64, n: f64) -> f64 {
        if self.reference {
            return p_mm.powf(n);
        }
        if n != self.n {
            self.set_exponent(n);
        }
        let u = (p_mm - self.anchor) * self.inv_anchor;
        if self.series_ok && self.anchor > 0.0 && u.abs() <= U_MAX {
            let c = &self.coef;
            let s =
                c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * (c[5] + u * c[6])))));
            return self.anchor_pow * s;
        }
        // Re-anchor here: the exact power, the series from now on around it.
        let pn = p_mm.powf(n);
        if p_mm.is_finite() && p_mm > 0.0 && pn.is_finite() {
            self.anchor = p_mm;
            self.inv_anchor = 1.0 / p_mm;
            self.anchor_pow = pn;
        }
        pn
    }

    /// Exact `powf` on every call when `on` (the baseline of the tests and the bench), the
    /// cached series otherwise (the default).
    pub fn set_reference(&mut self, on: bool) {
        self.reference = on;
    }

    /// Whether every call is exact.
    pub fn is_reference(&self) -> bool {
        self.reference
    }

    fn set_exponent(&mut self, n: f64) {
        self.n = n;
        self.coef[0] = 1.0;
        for j in 1..=ORDER {
            self.coef[j] = self.coef[j - 1] * (n - (j - 1) as f64) / j as f64;
        }
        // The remainder Σ_{j > J} |C(n, j)| Uʲ is geometric with ratio ≤ U once
        // |n − j| ≤ j + 1, i.e. for every j ≥ J + 1 when n ≤ 2J + 2.
        let next = self.coef[ORDER] * (n - ORDER as f64) / (ORDER + 1) as f64;
        let bound = next.abs() * U_MAX.powi(ORDER as i32 + 1) / (1.0 - U_MAX);
        self.series_ok = n.is_finite() && n <= 2.0 * ORDER as f64 + 2.0 && bound <= MAX_REL_ERROR;
        self.anchor = 0.0;
    }
}

/// (1 − e^(−z)) / z for z > 0: its Taylor polynomial to z⁵ below z = 1e-2 (relative error
/// < z⁶/5040 ≤ 2e-16), the exact expression above. A first-order state relaxing at `rate` for
/// `dt` moves by (target − state) · rate · dt · this, with z = rate · dt.
#[inline]
pub fn one_minus_exp_neg_over_z(z: f64) -> f64 {
    if z < EXP_SERIES_MAX {
        1.0 - z * (0.5 - z * (1.0 / 6.0 - z * (1.0 / 24.0 - z * (1.0 / 120.0 - z * (1.0 / 720.0)))))
    } else {
        -(-z).exp_m1() / z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn power_matches_powf_along_a_sub_step_walk() {
        // A tool path at 10 kHz: in from the surface, palpation strokes, jumps, out.
        for n in [1.1, 1.3, 1.6, 2.0, 2.7] {
            let mut pw = Power::default();
            let mut worst: f64 = 0.0;
            let mut exact_calls = 0;
            for k in 1..200_000 {
                let t = k as f64 * 1e-4;
                let p = 0.001 + 4.0 * t / 20.0 + 2.0 * (1.0 - (6.0 * t).cos());
                let before = pw.anchor;
                let got = pw.pow(p, n);
                if pw.anchor != before {
                    exact_calls += 1;
                }
                worst = worst.max(rel(got, p.powf(n)));
            }
            assert!(worst < 1e-14, "n = {n}: worst relative error {worst:e}");
            // The point of it: the exact powf is the exception.
            assert!(
                exact_calls < 200_000 / 10,
                "n = {n}: {exact_calls} re-anchors"
            );
            // A jump far from the anchor is exact, and re-anchors there.
            assert_eq!(pw.pow(9.0, n), 9f64.powf(n));
            assert_eq!(pw.anchor, 9.0);
        }
    }

    #[test]
    fn power_follows_a_changed_exponent_and_the_reference_switch() {
        let mut pw = Power::default();
        let a = pw.pow(5.0, 1.6);
        let b = pw.pow(5.001, 1.6);
        assert!(rel(b, 5.001f64.powf(1.6)) < 1e-15 && a == 5f64.powf(1.6));
        // A new exponent near the old anchor: no stale series.
        assert!(rel(pw.pow(5.001, 1.3), 5.001f64.powf(1.3)) < 1e-15);
        // A large exponent whose series bound is too loose: exact every call.
        let c = pw.pow(5.002, 40.0);
        assert_eq!(c, 5.002f64.powf(40.0));
        assert!(!pw.series_ok);
        pw.set_reference(true);
        assert!(pw.is_reference());
        for p in [0.5, 0.5000001, 3.0, 3.0000002] {
            assert_eq!(pw.pow(p, 1.6), p.powf(1.6));
        }
        assert_eq!(Power::default(), {
            let mut q = Power::default();
            q.pow(2.0, 1.5);
            q
        });
    }

    #[test]
    fn the_relaxation_factor_matches_its_exact_expression() {
        let exact = |z: f64| -(-z).exp_m1() / z;
        let mut worst: f64 = 0.0;
        for i in 1..10_000 {
            let z = i as f64 * 1.0e-6;
            worst = worst.max(rel(one_minus_exp_neg_over_z(z), exact(z)));
        }
        assert!(worst < 1e-15, "{worst:e}");
        assert_eq!(one_minus_exp_neg_over_z(0.5), exact(0.5));
        assert!(rel(one_minus_exp_neg_over_z(9.99e-3), exact(9.99e-3)) < 1e-15);
        assert!(rel(one_minus_exp_neg_over_z(1e-2), exact(1e-2)) < 1e-15);
    }
}
