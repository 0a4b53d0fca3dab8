//! Contact force models and their linear regressors (thesis §4.1.1, Table 4.1).
//!
//! Penetration `x` is in mm (positive inside the environment), velocity `xdot` in mm/s, force
//! in N (compressive, positive).

use nalgebra::SVector;

/// Which contact model the estimator fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Model {
    /// Kelvin-Voigt, F = K x + B ẋ (eq. 4.1); θ = [K, B].
    Kv,
    /// Hunt-Crossley, F = K xⁿ + B xⁿ ẋ (eq. 4.2), estimated log-linearised (eq. 4.3);
    /// θ = [ln K, B/K, n].
    Hc,
}

impl Model {
    /// The lower-case name used on the command line and in files: `kv` or `hc`.
    pub fn name(self) -> &'static str {
        match self {
            Model::Kv => "kv",
            Model::Hc => "hc",
        }
    }
}

impl std::str::FromStr for Model {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "kv" => Ok(Model::Kv),
            "hc" => Ok(Model::Hc),
            other => Err(format!(
                "unknown model '{other}': expected 'kv' (Kelvin-Voigt) or 'hc' (Hunt-Crossley)"
            )),
        }
    }
}

impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Kelvin-Voigt force in N (eq. 4.1): K x + B ẋ for x ≥ 0, else 0.
///
/// `k` in N/mm, `b` in N·s/mm, `x_mm` in mm, `xdot_mm_s` in mm/s. Not clipped at zero: a
/// retracting tool may see a negative (adhesive) model force, as the thesis's Fig. 4.2 shows.
#[inline]
pub fn kv_force(k: f64, b: f64, x_mm: f64, xdot_mm_s: f64) -> f64 {
    if x_mm >= 0.0 {
        k * x_mm + b * xdot_mm_s
    } else {
        0.0
    }
}

/// Hunt-Crossley force in N (eq. 4.2): K xⁿ + B xⁿ ẋ for x > 0, else 0.
///
/// `k` in N/mm^n, `b` in N·s/mm^(n+1). Not clipped at zero.
#[inline]
pub fn hc_force(k: f64, b: f64, n: f64, x_mm: f64, xdot_mm_s: f64) -> f64 {
    if x_mm > 0.0 {
        let xn = x_mm.powf(n);
        k * xn + b * xn * xdot_mm_s
    } else {
        0.0
    }
}

/// Physical parameters of a contact model, as reported and published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// The model these parameters belong to.
    pub model: Model,
    /// Stiffness K: N/mm (KV) or N/mm^n (HC).
    pub k: f64,
    /// Damping B: N·s/mm (KV) or N·s/mm^(n+1) (HC).
    pub b: f64,
    /// Hunt-Crossley exponent n (dimensionless); NaN for Kelvin-Voigt.
    pub n: f64,
}

impl Params {
    /// Kelvin-Voigt parameters.
    pub fn kv(k: f64, b: f64) -> Self {
        Params {
            model: Model::Kv,
            k,
            b,
            n: f64::NAN,
        }
    }

    /// Hunt-Crossley parameters.
    pub fn hc(k: f64, b: f64, n: f64) -> Self {
        Params {
            model: Model::Hc,
            k,
            b,
            n,
        }
    }

    /// The thesis's initial values (Table 4.2): K = 0.5, B = 0.01, n = 2.
    pub fn initial(model: Model) -> Self {
        match model {
            Model::Kv => Params::kv(0.5, 0.01),
            Model::Hc => Params::hc(0.5, 0.01, 2.0),
        }
    }

    /// The model force in N at penetration `x_mm` and velocity `xdot_mm_s` (eq. 4.1 / 4.2).
    #[inline]
    pub fn force(&self, x_mm: f64, xdot_mm_s: f64) -> f64 {
        match self.model {
            Model::Kv => kv_force(self.k, self.b, x_mm, xdot_mm_s),
            Model::Hc => hc_force(self.k, self.b, self.n, x_mm, xdot_mm_s),
        }
    }

    /// True when every parameter the model uses is finite.
    pub fn is_finite(&self) -> bool {
        self.k.is_finite() && self.b.is_finite() && (self.model == Model::Kv || self.n.is_finite())
    }
}

/// Kelvin-Voigt regression (Table 4.1): y = F, φ = [x, ẋ].
#[inline]
pub fn kv_regressor(x_mm: f64, xdot_mm_s: f64, force_n: f64) -> (SVector<f64, 2>, f64) {
    (SVector::<f64, 2>::new(x_mm, xdot_mm_s), force_n)
}

/// Log-linearised Hunt-Crossley regression (eq. 4.3, Table 4.1): y = ln F, φ = [1, ẋ, ln x].
///
/// Defined for x > 0 and F > 0 only; the update gate guarantees both.
#[inline]
pub fn hc_regressor(x_mm: f64, xdot_mm_s: f64, force_n: f64) -> (SVector<f64, 3>, f64) {
    (
        SVector::<f64, 3>::new(1.0, xdot_mm_s, x_mm.ln()),
        force_n.ln(),
    )
}

/// θ = [K, B] → Kelvin-Voigt parameters (Table 4.1).
#[inline]
pub fn kv_params(theta: &SVector<f64, 2>) -> Params {
    Params::kv(theta[0], theta[1])
}

/// θ = [ln K, B/K, n] → Hunt-Crossley parameters: K = exp θ0, B = θ1 · exp θ0, n = θ2.
#[inline]
pub fn hc_params(theta: &SVector<f64, 3>) -> Params {
    let k = theta[0].exp();
    Params::hc(k, theta[1] * k, theta[2])
}

/// Hunt-Crossley parameters → θ = [ln K, B/K, n].
#[inline]
pub fn hc_theta(p: &Params) -> SVector<f64, 3> {
    SVector::<f64, 3>::new(p.k.ln(), p.b / p.k, p.n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kv_force_is_spring_plus_damper_inside_and_zero_outside() {
        assert_eq!(kv_force(0.2, 0.01, 3.0, 10.0), 0.2 * 3.0 + 0.01 * 10.0);
        // At the boundary KV gives the "shock" B ẋ (Fig. 4.2 point A).
        assert_eq!(kv_force(0.2, 0.01, 0.0, 10.0), 0.1);
        assert_eq!(kv_force(0.2, 0.01, -0.5, 10.0), 0.0);
    }

    #[test]
    fn hc_force_vanishes_at_the_boundary() {
        let f = hc_force(0.08, 1.5e-4, 1.6, 4.0, 20.0);
        let xn = 4.0f64.powf(1.6);
        assert!((f - (0.08 * xn + 1.5e-4 * xn * 20.0)).abs() < 1e-15);
        assert_eq!(hc_force(0.08, 1.5e-4, 1.6, 0.0, 50.0), 0.0);
        assert_eq!(hc_force(0.08, 1.5e-4, 1.6, -1.0, 50.0), 0.0);
    }

    #[test]
    fn hc_theta_round_trips() {
        let p = Params::hc(0.08, 1.5e-4, 1.6);
        let q = hc_params(&hc_theta(&p));
        assert!((q.k - p.k).abs() < 1e-15 && (q.b - p.b).abs() < 1e-18 && q.n == p.n);
        // Table 4.2 → θ0_HC = [ln 0.5, 0.02, 2] (docs/ESTIMATION.md).
        let t0 = hc_theta(&Params::initial(Model::Hc));
        assert_eq!(t0[0], 0.5f64.ln());
        assert!((t0[1] - 0.02).abs() < 1e-17);
        assert_eq!(t0[2], 2.0);
    }

    #[test]
    fn hc_regressor_is_the_log_linear_form() {
        let (phi, y) = hc_regressor(4.0, -3.0, 1.5);
        assert_eq!(phi.as_slice(), &[1.0, -3.0, 4.0f64.ln()]);
        assert_eq!(y, 1.5f64.ln());
    }

    #[test]
    fn model_names_parse() {
        assert_eq!("kv".parse::<Model>().unwrap(), Model::Kv);
        assert_eq!("hc".parse::<Model>().unwrap(), Model::Hc);
        let e = "HC2".parse::<Model>().unwrap_err();
        assert!(e.contains("HC2") && e.contains("'kv'"));
    }
}
