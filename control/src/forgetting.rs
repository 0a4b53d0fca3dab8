//! The forgetting factor: static, or adaptive to the estimation error (eq. 6.2–6.8).

use crate::ConfigError;

/// The adaptive forgetting factor of eq. 6.7, clipped to [λ_min, 1] (eq. 6.8).
///
/// λ(e) = a1·atan(a2(|e| − a3)) + a4 with a1 = −(1−λ_min)/(2·atan SF), a2 = 2·SF/e_max,
/// a3 = e_max/2, a4 = (1+λ_min)/2 (eq. 6.3–6.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveLambda {
    /// λ_min, the floor of λ (chapter 6's best: 0.985).
    pub lambda_min: f64,
    /// e_max in N: the error at which λ reaches λ_min (chapter 6's best: 0.1 N).
    pub e_max_n: f64,
    /// SF, the steepness factor (chapter 6: 10).
    pub sf: f64,
    atan_sf: f64,
}

impl AdaptiveLambda {
    /// Chapter 6's defaults: λ_min = 0.985, e_max = 0.1 N, SF = 10.
    pub const DEFAULT_LAMBDA_MIN: f64 = 0.985;
    /// Default e_max in N.
    pub const DEFAULT_E_MAX_N: f64 = 0.1;
    /// Default steepness factor.
    pub const DEFAULT_SF: f64 = 10.0;

    /// Validates and builds the adaptor: 0 < λ_min < 1, e_max > 0, SF > 0.
    pub fn new(lambda_min: f64, e_max_n: f64, sf: f64) -> Result<Self, ConfigError> {
        ConfigError::check(
            "lambda_min",
            lambda_min,
            lambda_min > 0.0 && lambda_min < 1.0,
            "0 < lambda_min < 1",
        )?;
        ConfigError::check("e_max", e_max_n, e_max_n > 0.0, "e_max > 0 (newtons)")?;
        ConfigError::check("sf", sf, sf > 0.0, "sf > 0")?;
        Ok(AdaptiveLambda {
            lambda_min,
            e_max_n,
            sf,
            atan_sf: sf.atan(),
        })
    }

    /// λ(e) of eq. 6.7, clipped to [λ_min, 1] (eq. 6.8); `e_n` is an estimation error in N.
    ///
    /// Evaluated in the algebraically identical form λ_min + (1 − λ_min)(1 − r)/2 with
    /// r = atan(SF (2|e|/e_max − 1)) / atan SF, which makes λ(0) = 1 and λ(e_max) = λ_min exact
    /// in floating point (the a1…a4 form can miss them by an ulp).
    #[inline]
    pub fn lambda(&self, e_n: f64) -> f64 {
        let r = (self.sf * (2.0 * e_n.abs() / self.e_max_n - 1.0)).atan() / self.atan_sf;
        let lambda = self.lambda_min + (1.0 - self.lambda_min) * ((1.0 - r) * 0.5);
        if lambda.is_nan() {
            // A non-finite error means the model cannot be trusted: forget fastest.
            return self.lambda_min;
        }
        lambda.clamp(self.lambda_min, 1.0)
    }

    /// The coefficients (a1, a2, a3, a4) of eq. 6.2, for reports and cross-checks.
    pub fn coefficients(&self) -> (f64, f64, f64, f64) {
        (
            -(1.0 - self.lambda_min) / (2.0 * self.atan_sf),
            2.0 * self.sf / self.e_max_n,
            self.e_max_n / 2.0,
            (1.0 + self.lambda_min) / 2.0,
        )
    }
}

impl Default for AdaptiveLambda {
    fn default() -> Self {
        AdaptiveLambda::new(
            Self::DEFAULT_LAMBDA_MIN,
            Self::DEFAULT_E_MAX_N,
            Self::DEFAULT_SF,
        )
        .expect("defaults are valid")
    }
}

/// How λ is chosen at each update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Forgetting {
    /// A constant λ in (0, 1] (Table 4.2: 0.999; Table 5.1: 0.995).
    Static(f64),
    /// λ adapted to the most recent gated estimation error (eq. 6.7).
    Adaptive(AdaptiveLambda),
}

impl Forgetting {
    /// A validated static forgetting factor, 0 < λ ≤ 1.
    pub fn fixed(lambda: f64) -> Result<Self, ConfigError> {
        ConfigError::check(
            "lambda",
            lambda,
            lambda > 0.0 && lambda <= 1.0,
            "0 < lambda <= 1",
        )
        .map(Forgetting::Static)
    }

    /// λ for the next update, given the last gated estimation error `e_last_n` (N).
    #[inline]
    pub fn lambda(&self, e_last_n: f64) -> f64 {
        match self {
            Forgetting::Static(l) => *l,
            Forgetting::Adaptive(a) => a.lambda(e_last_n),
        }
    }
}

impl From<f64> for Forgetting {
    /// A static λ. Panics in debug builds on an invalid value; use [`Forgetting::fixed`] for input.
    fn from(lambda: f64) -> Self {
        debug_assert!(lambda > 0.0 && lambda <= 1.0);
        Forgetting::Static(lambda)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_exact() {
        for &(lmin, emax, sf) in &[
            (0.985, 0.1, 10.0),
            (0.985, 0.2, 10.0),
            (0.985, 0.3, 10.0),
            (0.98, 0.07, 3.0),
            (0.9, 1.3, 25.0),
        ] {
            let a = AdaptiveLambda::new(lmin, emax, sf).unwrap();
            assert_eq!(a.lambda(0.0), 1.0, "λ(0) for {lmin} {emax} {sf}");
            assert_eq!(a.lambda(emax), lmin, "λ(e_max) for {lmin} {emax} {sf}");
            assert_eq!(a.lambda(-emax), lmin, "λ(−e_max)");
        }
    }

    #[test]
    fn midpoint_and_coefficient_form_agree() {
        let a = AdaptiveLambda::default();
        assert!((a.lambda(0.05) - 0.9925).abs() < 1e-15);
        let (a1, a2, a3, a4) = a.coefficients();
        for i in 0..=300 {
            let e = i as f64 * 0.001;
            let direct = (a1 * (a2 * (e - a3)).atan() + a4).clamp(0.985, 1.0);
            assert!((a.lambda(e) - direct).abs() < 1e-15, "e = {e}");
        }
        // The worked coefficient values for the defaults.
        assert!((a1 - (-(1.0 - 0.985) / (2.0 * 10f64.atan()))).abs() < 1e-18);
        assert!((a2 - 200.0).abs() < 1e-12);
        assert!((a3 - 0.05).abs() < 1e-17);
        assert!((a4 - 0.9925).abs() < 1e-15);
    }

    #[test]
    fn lambda_is_monotone_and_bounded() {
        let a = AdaptiveLambda::default();
        let mut prev = 1.0;
        for i in 0..2000 {
            let l = a.lambda(i as f64 * 1e-3);
            assert!((0.985..=1.0).contains(&l));
            assert!(l <= prev);
            prev = l;
        }
        assert_eq!(a.lambda(f64::NAN), 0.985);
        assert_eq!(a.lambda(1e9), 0.985);
    }

    #[test]
    fn invalid_values_are_named() {
        let e = AdaptiveLambda::new(1.0, 0.1, 10.0).unwrap_err();
        assert_eq!(e.name, "lambda_min");
        assert!(e.to_string().contains("lambda_min = 1"));
        assert_eq!(
            AdaptiveLambda::new(0.985, 0.0, 10.0).unwrap_err().name,
            "e_max"
        );
        assert_eq!(
            AdaptiveLambda::new(0.985, 0.1, f64::NAN).unwrap_err().name,
            "sf"
        );
        assert_eq!(Forgetting::fixed(1.01).unwrap_err().name, "lambda");
        assert!(Forgetting::fixed(1.0).is_ok());
    }
}
