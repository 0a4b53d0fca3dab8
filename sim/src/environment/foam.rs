//! Polyurethane foam with trapped air (thesis §5.1.2): stiffer and more linear on the first
//! insertion, softer and more non-linear once palpation has squeezed the air out, and a slow
//! recovery when released.
//!
//! The thesis explains its Fig. 5.2: "the air contained within the foam being expelled during
//! the initial compression. Once palpation begins, and the compressive force is relieved, air has
//! to be drawn back into the foam for restitution to occur. This action is driven by the
//! relatively weak internal stresses of the foam, and takes a comparably longer time." Chapter 6
//! adds that "as palpation continues, more air or fluid is expelled out of the palpation region".
//!
//! ## Model (ours; the thesis gives the behaviour, not equations)
//! One state, the air fraction `a` ∈ [0, 1] of the compressed region (1 = fresh foam). The force
//! blends two Hunt-Crossley laws (eq. 4.2), each ≥ 0, so the blend is ≥ 0 and vanishes at the
//! surface:
//!
//! `F = a · HC(k_air, b_air, n_air; p, ṗ) + (1 − a) · HC(k, b, n; p, ṗ)`
//!
//! with `(k, b, n)` the air-expelled foam that palpation sees and `(k_air, b_air, n_air)` the
//! aerated foam of a first insertion (stiffer, smaller exponent = more linear). The air fraction
//! follows
//!
//! `ȧ = −a · (p₊ / p_e) · (1/τ_e + |ṗ| / d_e) + (1 − a) · max(0, 1 − p₊ / p_e) / τ_r`
//!
//! — compression squeezes air out at a rate that grows with depth (`p_e` = `expel_depth_mm`),
//! slowly while held (`τ_e` = `expel_tau_s`) and faster while the tool moves (`d_e` =
//! `expel_travel_mm` of travel at depth p_e expels a fraction 1 − 1/e): each palpation stroke
//! pumps air out, because on release "air has to be drawn back into the foam", which the relief
//! term does only slowly (`τ_r` = `recover_tau_s`), and fully only when the tool is out. For a
//! penetration and velocity held over a step the equation is linear in `a` and is integrated
//! exactly, so any step size is stable.
//!
//! Both laws' pⁿ come from caches and the air state's step from a polynomial without a division
//! ([`super::transcendental`]): a few parts in 10¹⁵ from the exact functions, at the cost of a
//! handful of multiplications per 10 kHz sub-step.
//!
//! With the defaults (preset `foam`): a gradual ~1 mm/s insertion keeps `a` ≈ 0.75 and reaches
//! 2.9 N near 7 mm; ten seconds of palpation strokes near that depth bring `a` to ≈ 0.15 and the
//! force at the same depth drops by about a third (to ≈ 2 N), so the operator presses deeper
//! (≈ 9 mm) to feel the same force; out of contact the air returns with a 20 s time constant.

use super::transcendental::{one_minus_exp_neg_over_z, Power};

/// Foam parameters. Units: K in N/mm^n, B in N·s/mm^(n+1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoamParams {
    /// Air-expelled (palpation) stiffness K in N/mm^n.
    pub k: f64,
    /// Air-expelled damping B in N·s/mm^(n+1).
    pub b: f64,
    /// Air-expelled exponent n.
    pub n: f64,
    /// Aerated (first-insertion) stiffness in N/mm^n_air.
    pub k_air: f64,
    /// Aerated damping in N·s/mm^(n_air+1).
    pub b_air: f64,
    /// Aerated exponent (smaller = more linear).
    pub n_air: f64,
    /// Penetration p_e in mm at which air is expelled at the rate 1/τ_e (and recovery stops).
    pub expel_depth_mm: f64,
    /// Expulsion time constant τ_e in s, tool held still at depth p_e.
    pub expel_tau_s: f64,
    /// Tool travel d_e in mm at depth p_e that expels a fraction 1 − 1/e of the air.
    pub expel_travel_mm: f64,
    /// Recovery (restitution) time constant τ_r in s.
    pub recover_tau_s: f64,
    /// Surface position along the tool axis in mm.
    pub surface_mm: f64,
}

/// Foam environment: [`FoamParams`] plus the air state.
#[derive(Debug, Clone, PartialEq)]
pub struct Foam {
    /// The parameters.
    pub params: FoamParams,
    air: f64,
    t_last_s: Option<f64>,
    /// The caches, boxed (a few hundred bytes, allocated once): the foam stays small inside
    /// an `Environment`.
    caches: Box<Caches>,
}

/// p^n_air and pⁿ near the last penetration, and the inverses of the rate constants.
#[derive(Debug, Clone, PartialEq)]
struct Caches {
    pow_air: Power,
    pow: Power,
    inverses: Inverses,
}

/// 1/p_e, 1/τ_e, 1/d_e, 1/τ_r, computed once per parameter set (the fields are public, so
/// they are checked on every use). Like [`Power`], not part of the foam's value.
#[derive(Debug, Clone, Copy)]
struct Inverses {
    of: [f64; 4],
    inv: [f64; 4],
}

impl PartialEq for Inverses {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Inverses {
    fn of(&mut self, q: &FoamParams) -> [f64; 4] {
        let now = [
            q.expel_depth_mm,
            q.expel_tau_s,
            q.expel_travel_mm,
            q.recover_tau_s,
        ];
        if now != self.of {
            self.of = now;
            self.inv = now.map(|v| 1.0 / v);
        }
        self.inv
    }
}

impl Foam {
    /// Fresh foam (air fraction 1).
    pub fn new(params: FoamParams) -> Self {
        Foam {
            params,
            air: 1.0,
            t_last_s: None,
            caches: Box::new(Caches {
                pow_air: Power::default(),
                pow: Power::default(),
                inverses: Inverses {
                    of: [f64::NAN; 4],
                    inv: [f64::NAN; 4],
                },
            }),
        }
    }

    /// Every transcendental function exact at every call when `on` (the baseline), the caches
    /// otherwise.
    pub fn set_reference_physics(&mut self, on: bool) {
        self.caches.pow_air.set_reference(on);
        self.caches.pow.set_reference(on);
    }

    /// The air fraction a ∈ [0, 1] (1 = fresh).
    pub fn air(&self) -> f64 {
        self.air
    }

    /// Advance the air state to `t_s` with penetration `p_mm` and velocity `pdot_mm_s` held
    /// since the last call.
    fn advance(&mut self, t_s: f64, p_mm: f64, pdot_mm_s: f64) {
        let dt = match self.t_last_s {
            Some(t0) if t_s > t0 => t_s - t0,
            _ => 0.0,
        };
        self.t_last_s = Some(match self.t_last_s {
            Some(t0) => t0.max(t_s),
            None => t_s,
        });
        if dt <= 0.0 {
            return;
        }
        let q = &self.params;
        let speed = pdot_mm_s.abs().min(1e3);
        if self.caches.pow.is_reference() {
            let rel = p_mm.max(0.0) / q.expel_depth_mm;
            let alpha = rel * (1.0 / q.expel_tau_s + speed / q.expel_travel_mm);
            let beta = (1.0 - rel).max(0.0) / q.recover_tau_s;
            let rate = alpha + beta;
            if rate > 0.0 {
                let a_eq = beta / rate;
                self.air = (a_eq + (self.air - a_eq) * (-rate * dt).exp()).clamp(0.0, 1.0);
            }
            return;
        }
        // The same exact solution without a division: with ȧ = β − rate · a held over dt,
        // a(dt) = a + (β − rate · a) · dt · (1 − e^(−z)) / z,  z = rate · dt.
        let [inv_pe, inv_tau_e, inv_de, inv_tau_r] = self.caches.inverses.of(q);
        let rel = p_mm.max(0.0) * inv_pe;
        let alpha = rel * (inv_tau_e + speed * inv_de);
        let beta = (1.0 - rel).max(0.0) * inv_tau_r;
        let rate = alpha + beta;
        if rate > 0.0 {
            let step = dt * one_minus_exp_neg_over_z(rate * dt);
            self.air = (self.air + (beta - rate * self.air) * step).clamp(0.0, 1.0);
        }
    }

    /// Contact force in N (≥ 0) at time `t_s`; updates the air state first.
    pub fn force_n(&mut self, t_s: f64, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        let p = x_tool_mm - self.params.surface_mm;
        if p.is_finite() && t_s.is_finite() && xdot_mm_s.is_finite() {
            self.advance(t_s, p, xdot_mm_s);
        }
        let q = &self.params;
        if p.is_nan() || p <= 0.0 {
            return 0.0;
        }
        // Both Hunt-Crossley laws (eq. 4.2).
        let law = |k: f64, b: f64, pn: f64| (k * pn + b * pn * xdot_mm_s).max(0.0);
        let f_air = law(q.k_air, q.b_air, self.caches.pow_air.pow(p, q.n_air));
        let f_exp = law(q.k, q.b, self.caches.pow.pow(p, q.n));
        let f = self.air * f_air + (1.0 - self.air) * f_exp;
        if f.is_finite() {
            f
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::presets::foam_params;

    const DT: f64 = 0.005;

    /// Drive the foam along `x(t)` from `t0` for `secs`; returns the last time.
    fn drive(foam: &mut Foam, t0: f64, secs: f64, x: impl Fn(f64) -> f64) -> f64 {
        let n = (secs / DT).round() as usize;
        let mut t = t0;
        for i in 1..=n {
            t = t0 + i as f64 * DT;
            let xd = (x(t + 1e-6) - x(t - 1e-6)) / 2e-6;
            let f = foam.force_n(t, x(t), xd);
            assert!(f >= 0.0);
        }
        t
    }

    #[test]
    fn force_is_the_air_weighted_blend_of_the_two_hunt_crossley_laws() {
        use teleop_control::model::hc_force;
        let q = foam_params();
        let mut foam = Foam::new(q);
        let (p, v) = (5.0, -12.0);
        let f = foam.force_n(0.0, q.surface_mm + p, v);
        let a = foam.air();
        let want = a * hc_force(q.k_air, q.b_air, q.n_air, p, v).max(0.0)
            + (1.0 - a) * hc_force(q.k, q.b, q.n, p, v).max(0.0);
        assert!((f - want).abs() < 1e-12, "{f} vs {want}");
        // Along a 10 kHz walk the cached powers stay within 1e-12 of the exact ones (air state included).
        let (mut cached, mut exact) = (Foam::new(q), Foam::new(q));
        exact.set_reference_physics(true);
        for k in 1..20_000 {
            let t = k as f64 * 1e-4;
            let x = q.surface_mm + 5.0 + 2.0 * (3.0 * t).sin();
            let v = 6.0 * (3.0 * t).cos();
            let (a, b) = (cached.force_n(t, x, v), exact.force_n(t, x, v));
            assert!((a - b).abs() <= 1e-12 * b, "{t}: {a} vs {b}");
        }
        assert!((cached.air() - exact.air()).abs() < 1e-12 && cached.air() < 0.99);
        assert_eq!(foam.force_n(0.0, q.surface_mm - 1.0, 5.0), 0.0);
    }

    #[test]
    fn first_insertion_is_stiffer_than_palpation_and_recovers() {
        let mut foam = Foam::new(foam_params());
        // Gradual insertion at 1 mm/s to 7 mm.
        let t = drive(&mut foam, 0.0, 7.0, |t| t);
        let f_insert = foam.force_n(t, 7.0, 0.0);
        assert!(
            (2.8..=3.6).contains(&f_insert),
            "insertion force {f_insert}"
        );
        let a_insert = foam.air();
        // 10 s of 1 Hz palpation strokes between 4.5 and 7 mm.
        let t = drive(&mut foam, t, 10.0, |t| {
            7.0 - 1.25 * (1.0 - (2.0 * std::f64::consts::PI * (t - 7.0)).cos())
        });
        let f_palp = foam.force_n(t, 7.0, 0.0);
        assert!(foam.air() < a_insert);
        assert!(
            f_palp < 0.75 * f_insert,
            "palpation {f_palp} vs insertion {f_insert}"
        );
        // At shallow depth the relative drop is larger: more non-linear during palpation.
        let mut fresh = Foam::new(foam_params());
        let ratio_fresh = fresh.force_n(0.0, 3.0, 0.0) / fresh.force_n(0.0, 7.0, 0.0);
        let ratio_palp = foam.force_n(t, 3.0, 0.0) / foam.force_n(t, 7.0, 0.0);
        assert!(ratio_palp < ratio_fresh, "{ratio_palp} {ratio_fresh}");
        // Released: slow recovery. After 5 s out of contact little has come back, after 80 s most.
        let a0 = foam.air();
        let t = drive(&mut foam, t, 5.0, |_| -2.0);
        let a5 = foam.air();
        assert!(a5 > a0 && a5 < a0 + 0.5 * (1.0 - a0), "{a0} {a5}");
        let t = drive(&mut foam, t, 75.0, |_| -2.0);
        assert!(foam.air() > 0.95);
        let f_back = foam.force_n(t, 7.0, 0.0);
        assert!(f_back > 0.95 * fresh.force_n(0.0, 7.0, 0.0));
    }

    #[test]
    fn force_is_non_negative_and_zero_outside() {
        let mut foam = Foam::new(foam_params());
        assert_eq!(foam.force_n(0.0, -1.0, 100.0), 0.0);
        assert_eq!(foam.force_n(0.01, 0.0, 100.0), 0.0);
        // Fast retraction: damping would pull; the force is clipped at zero.
        assert_eq!(foam.force_n(0.02, 1.0, -1e5), 0.0);
        // Time going backwards does not break the state.
        let f = foam.force_n(-5.0, 2.0, 0.0);
        assert!(f > 0.0 && foam.air() <= 1.0);
    }
}
