//! Correlated jitter: a latent standard-normal AR(1) process mapped onto the configured
//! distribution (a Gaussian copula), so correlation never distorts the distribution.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::config::JitterDistribution;

/// Pareto shape α used by the `pareto` and `pareto_normal` jitter (finite variance).
pub const PARETO_SHAPE: f64 = 3.0;
/// Mean of Pareto(scale 1, α = 3): α/(α−1).
const PARETO_MEAN: f64 = 1.5;
/// Standard deviation of Pareto(scale 1, α = 3): √(α/((α−1)²(α−2))) = √0.75.
const PARETO_STD: f64 = 0.866_025_403_784_438_6;
/// Mean of the comonotonic mix ¼·N + ¾·P: ¾·1.5.
const PARETO_NORMAL_MEAN: f64 = 1.125;
/// Standard deviation of ¼·N + ¾·P with N, P driven by the same uniform: √(1/16 + 9/16·0.75 +
/// 3/8·E[g·P(g)]), E[g·P(g)] ≈ 0.587 470 748 48 by quadrature (checked in the tests).
const PARETO_NORMAL_STD: f64 = 0.839_450_135_91;

/// The jitter generator of one direction: its own RNG stream and the latent AR(1) state.
#[derive(Debug, Clone)]
pub(crate) struct JitterProcess {
    rng: ChaCha8Rng,
    /// Latent standard-normal state g_(n−1); `None` before the first sample.
    latent: Option<f64>,
}

impl JitterProcess {
    pub(crate) fn new(rng: ChaCha8Rng) -> Self {
        Self { rng, latent: None }
    }

    /// Next jitter sample, in ms (zero mean). Draws exactly one normal variate whatever the
    /// config, so a sweep over jitter settings sees the same underlying draws.
    pub(crate) fn sample_ms(
        &mut self,
        jitter_ms: f64,
        distribution: JitterDistribution,
        correlation: f64,
    ) -> f64 {
        let eps: f64 = self.rng.sample(StandardNormal);
        // AR(1) with unit stationary variance: g_n = ρ g_(n−1) + √(1−ρ²) ε_n.
        let g = match self.latent {
            Some(prev) => correlation * prev + (1.0 - correlation * correlation).sqrt() * eps,
            None => eps,
        };
        self.latent = Some(g);
        if jitter_ms == 0.0 {
            return 0.0;
        }
        jitter_ms * shape(distribution, g)
    }
}

/// Map a standard-normal `g` onto the standardised shape (zero mean; unit σ, or unit
/// half-width for `uniform`) by the quantile transform.
pub(crate) fn shape(distribution: JitterDistribution, g: f64) -> f64 {
    match distribution {
        JitterDistribution::Normal => g,
        // 2Φ(g) − 1 = erf(g/√2), uniform on [−1, 1].
        JitterDistribution::Uniform => (1.0 - erfc(g / std::f64::consts::SQRT_2)).clamp(-1.0, 1.0),
        JitterDistribution::Pareto => (pareto_quantile(g) - PARETO_MEAN) / PARETO_STD,
        JitterDistribution::ParetoNormal => {
            (0.25 * g + 0.75 * pareto_quantile(g) - PARETO_NORMAL_MEAN) / PARETO_NORMAL_STD
        }
    }
}

/// Pareto(scale 1, α) quantile at u = Φ(g): (1 − u)^(−1/α), with 1 − u = Q(g) computed
/// directly for accuracy in the tail.
fn pareto_quantile(g: f64) -> f64 {
    let upper_tail = (0.5 * erfc(g / std::f64::consts::SQRT_2)).max(f64::MIN_POSITIVE);
    upper_tail.powf(-1.0 / PARETO_SHAPE)
}

/// Complementary error function, fractional error < 1.2e-7 everywhere (Chebyshev fit,
/// Numerical Recipes `erfcc`).
pub(crate) fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let ans = t * poly.exp();
    if x >= 0.0 {
        ans
    } else {
        2.0 - ans
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// ∫ f(g) φ(g) dg by the trapezoid rule over [−12, 12].
    fn expect(f: impl Fn(f64) -> f64) -> f64 {
        const N: usize = 200_000;
        let (a, b) = (-12.0_f64, 12.0_f64);
        let h = (b - a) / N as f64;
        let mut sum = 0.0;
        for i in 0..=N {
            let g = a + i as f64 * h;
            let w = if i == 0 || i == N { 0.5 } else { 1.0 };
            let phi = (-0.5 * g * g).exp() / (2.0 * std::f64::consts::PI).sqrt();
            sum += w * h * phi * f(g);
        }
        sum
    }

    #[test]
    fn erfc_matches_known_values() {
        // Reference values of erfc.
        let cases = [
            (0.0, 1.0),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_1),
            (2.0, 0.004_677_734_981_047_266),
            (-1.0, 1.842_700_792_949_715),
            (4.0, 1.541_725_790_028_002e-8),
        ];
        for (x, want) in cases {
            let got = erfc(x);
            assert!(
                ((got - want) / want).abs() < 2e-7,
                "erfc({x}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn every_shape_is_standardised() {
        for dist in [
            JitterDistribution::Normal,
            JitterDistribution::Uniform,
            JitterDistribution::Pareto,
            JitterDistribution::ParetoNormal,
        ] {
            let mean = expect(|g| shape(dist, g));
            let var = expect(|g| (shape(dist, g) - mean).powi(2));
            let want_var = if dist == JitterDistribution::Uniform {
                1.0 / 3.0
            } else {
                1.0
            };
            assert!(mean.abs() < 1e-4, "{dist:?}: mean {mean}");
            // The α = 3 Pareto tail beyond g = 12 carries a little variance; allow for it.
            assert!((var - want_var).abs() < 2e-3, "{dist:?}: var {var}");
        }
    }

    #[test]
    fn uniform_shape_is_uniform() {
        // The quantile transform of a normal is uniform: check the deciles.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut bins = [0u32; 10];
        let n = 50_000;
        for _ in 0..n {
            let g: f64 = rng.sample(StandardNormal);
            let x = shape(JitterDistribution::Uniform, g);
            assert!((-1.0..=1.0).contains(&x));
            bins[(((x + 1.0) / 2.0 * 10.0) as usize).min(9)] += 1;
        }
        for b in bins {
            assert!((b as f64 / n as f64 - 0.1).abs() < 0.01, "{bins:?}");
        }
    }

    /// Mean, variance and lag-1 autocovariance of a series.
    fn moments(xs: &[f64]) -> (f64, f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let cov = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / (n - 1.0);
        (mean, var, cov)
    }

    #[test]
    fn correlation_is_rho_and_spread_is_kept() {
        let rho = 0.8;
        let mut jp = JitterProcess::new(ChaCha8Rng::seed_from_u64(11));
        let n = 40_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| jp.sample_ms(2.0, JitterDistribution::Normal, rho))
            .collect();
        let (mean, var, cov) = moments(&xs);
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!((var.sqrt() - 2.0).abs() < 0.1, "std {}", var.sqrt());
        assert!(
            (cov / var - rho).abs() < 0.02,
            "lag-1 correlation {}",
            cov / var
        );
    }

    #[test]
    fn uncorrelated_jitter_has_no_lag_correlation() {
        let mut jp = JitterProcess::new(ChaCha8Rng::seed_from_u64(12));
        let n = 40_000;
        let xs: Vec<f64> = (0..n)
            .map(|_| jp.sample_ms(1.0, JitterDistribution::Uniform, 0.0))
            .collect();
        let (_, var, cov) = moments(&xs);
        assert!((cov / var).abs() < 0.02, "lag-1 correlation {}", cov / var);
    }
}
