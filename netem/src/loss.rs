//! Loss decisions: independent (Bernoulli) or Gilbert-Elliott (two-state Markov, bursty).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::Loss;

/// The loss process of one direction: its own RNG stream and the Gilbert-Elliott state.
#[derive(Debug, Clone)]
pub(crate) struct LossProcess {
    rng: ChaCha8Rng,
    /// Gilbert-Elliott chain in the bad state. Starts good; kept across config changes.
    bad: bool,
}

impl LossProcess {
    pub(crate) fn new(rng: ChaCha8Rng) -> Self {
        Self { rng, bad: false }
    }

    /// Whether the next packet is lost. Draws two uniforms per packet whatever the model, so
    /// a sweep over loss settings sees the same underlying draws (and a higher random loss
    /// probability drops a superset of the packets a lower one drops).
    pub(crate) fn is_lost(&mut self, loss: &Loss) -> bool {
        let u_step: f64 = self.rng.random();
        let u_loss: f64 = self.rng.random();
        match loss {
            Loss::None => false,
            Loss::Random { probability } => u_loss < *probability,
            Loss::GilbertElliott(ge) => {
                // Step the chain, then lose with the new state's probability.
                self.bad = if self.bad {
                    u_step >= ge.r
                } else {
                    u_step < ge.p
                };
                let p_loss = if self.bad { ge.loss_bad } else { ge.loss_good };
                u_loss < p_loss
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GilbertElliott;
    use rand::SeedableRng;

    /// Loss fraction and mean length of runs of consecutive losses over `n` packets.
    fn run(loss: Loss, n: usize, seed: u64) -> (f64, f64) {
        let mut lp = LossProcess::new(ChaCha8Rng::seed_from_u64(seed));
        let (mut lost, mut bursts, mut prev) = (0usize, 0usize, false);
        for _ in 0..n {
            let l = lp.is_lost(&loss);
            lost += l as usize;
            bursts += (l && !prev) as usize;
            prev = l;
        }
        (lost as f64 / n as f64, lost as f64 / bursts.max(1) as f64)
    }

    #[test]
    fn random_loss_is_not_bursty() {
        let (rate, burst) = run(Loss::random(0.2), 100_000, 1);
        assert!((rate - 0.2).abs() < 0.006, "rate {rate}");
        // Geometric runs: mean 1/(1 − 0.2) = 1.25.
        assert!((burst - 1.25).abs() < 0.03, "burst {burst}");
    }

    #[test]
    fn gilbert_elliott_general_mean_loss() {
        let ge = GilbertElliott {
            p: 0.05,
            r: 0.2,
            loss_bad: 0.6,
            loss_good: 0.01,
        };
        let (rate, _) = run(Loss::GilbertElliott(ge), 200_000, 2);
        let want = 0.8 * 0.01 + 0.2 * 0.6;
        assert!((ge.mean_loss() - want).abs() < 1e-12);
        assert!((rate - want).abs() < 0.1 * want, "rate {rate}, want {want}");
    }

    #[test]
    fn no_loss_never_loses() {
        let (rate, _) = run(Loss::None, 10_000, 3);
        assert_eq!(rate, 0.0);
    }
}
