//! Drift-aware forgetting: the adaptive forgetting factor (eq. 6.7) also answers a *signed*,
//! persistent estimation error — the sign that the material is changing under the tool — and
//! not only a large one. Beyond the thesis; a live option, off in the reference mode
//! (`docs/ESTIMATION.md`, "Drift-aware forgetting").
//!
//! On a softening material (the `foam` preset: air expelled as palpation goes on) the a-priori
//! error is small, a few hundredths of a newton, so eq. 6.7 keeps λ near 1 and the estimate's
//! memory long (λ = 0.9995 is 2000 samples, 10 s at 200 Hz): the estimate lags the material by
//! seconds and renders it stiffer than it is. The error is then small but of one sign. Its
//! exponentially weighted mean over the last N gated samples,
//!
//! `ē[k] = ē[k−1] + (e_est[k] − ē[k−1]) / N`,
//!
//! is zero on a stationary material up to the noise (σ/√(2N)), and about the lag's force on a
//! drifting one. The forgetting factor of the next update is eq. 6.7 at the larger of the last
//! error and the drift beyond a dead band e₀, scaled by a gain g:
//!
//! `λ[k+1] = λ(max(|e_last|, g · max(0, |ē[k]| − e₀)))`
//!
//! — so while |ē| ≤ e₀ (a stationary material) λ is exactly eq. 6.7's, and a drift makes the
//! estimator forget faster until its error is zero-mean again. λ stays within [λ_min, 1]
//! (eq. 6.8). With a static λ the drift changes nothing.

use crate::ConfigError;

/// The drift term's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftForgetting {
    /// N, the number of gated samples the mean error ē averages over (its time constant in
    /// samples; 100 = 0.5 s at 200 Hz).
    pub window_samples: f64,
    /// g, how strongly the drift drives λ down: the adaptive law sees g · (|ē| − e₀).
    pub gain: f64,
    /// e₀, the dead band, N: a mean error within it is noise, and λ is eq. 6.7's.
    pub dead_band_n: f64,
}

impl DriftForgetting {
    /// Checks the values: N ≥ 1, g ≥ 0, e₀ ≥ 0, all finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check(
            "drift window_samples",
            self.window_samples,
            self.window_samples >= 1.0 && self.window_samples.is_finite(),
            "a finite number of samples >= 1",
        )?;
        ConfigError::check(
            "drift gain",
            self.gain,
            self.gain >= 0.0 && self.gain.is_finite(),
            "a finite gain >= 0",
        )?;
        ConfigError::check(
            "drift dead_band_n",
            self.dead_band_n,
            self.dead_band_n >= 0.0 && self.dead_band_n.is_finite(),
            "a finite error >= 0 N",
        )?;
        Ok(())
    }

    /// ē after one more gated error `e_est_n` (N): ē + (e − ē)/N. A non-finite error leaves it.
    #[inline]
    pub fn step_mean(&self, mean_n: f64, e_est_n: f64) -> f64 {
        if e_est_n.is_finite() {
            mean_n + (e_est_n - mean_n) / self.window_samples
        } else {
            mean_n
        }
    }

    /// The error eq. 6.7 sees, N: max(|e_last|, g · max(0, |ē| − e₀)).
    #[inline]
    pub fn effective_error_n(&self, e_last_n: f64, mean_n: f64) -> f64 {
        let drift = self.gain * (mean_n.abs() - self.dead_band_n).max(0.0);
        // NaN in e_last stays NaN (eq. 6.7 then forgets fastest).
        if e_last_n.abs() >= drift || e_last_n.is_nan() {
            e_last_n.abs()
        } else {
            drift
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forgetting::AdaptiveLambda;

    const D: DriftForgetting = DriftForgetting {
        window_samples: 100.0,
        gain: 2.0,
        dead_band_n: 0.01,
    };

    #[test]
    fn within_the_dead_band_the_last_error_rules() {
        for e in [-0.3, -0.02, 0.0, 0.004, 0.2] {
            for m in [-0.01, -0.003, 0.0, 0.01] {
                assert_eq!(D.effective_error_n(e, m), f64::abs(e), "{e} {m}");
            }
        }
    }

    #[test]
    fn a_persistent_signed_error_lowers_lambda() {
        let a = AdaptiveLambda::default();
        // A steady −0.04 N error: the mean converges to it, the drift term to 2 · 0.03 = 0.06 N.
        let mut m = 0.0;
        for _ in 0..3000 {
            m = D.step_mean(m, -0.04);
        }
        assert!((m + 0.04).abs() < 1e-6, "{m}");
        let e = D.effective_error_n(-0.04, m);
        assert!((e - 0.06).abs() < 1e-5, "{e}");
        assert!(
            a.lambda(e) < a.lambda(0.04) - 0.004,
            "{} {}",
            a.lambda(e),
            a.lambda(0.04)
        );
        // An alternating error of the same size averages out: λ is eq. 6.7's.
        let mut m = 0.0;
        for k in 0..1000 {
            m = D.step_mean(m, if k % 2 == 0 { 0.04 } else { -0.04 });
        }
        assert_eq!(D.effective_error_n(0.04, m), 0.04);
        assert_eq!(D.step_mean(0.5, f64::NAN), 0.5);
    }

    #[test]
    fn bad_values_are_named() {
        let bad = DriftForgetting {
            window_samples: 0.5,
            ..D
        };
        assert!(bad.validate().unwrap_err().to_string().contains("window"));
        let bad = DriftForgetting { gain: -1.0, ..D };
        assert!(bad.validate().unwrap_err().to_string().contains("gain"));
        assert!(D.validate().is_ok());
    }
}
