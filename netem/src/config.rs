//! Per-direction impairment configuration: what one direction of a path does to its packets.
//!
//! All fields have defaults (an ideal link: no delay, no loss, no limit but the queue), so a
//! config file names only what it changes. Unknown keys are rejected. [`LinkConfig::validate`]
//! checks every range (the ranges are in `bounds.rs`) and names the offending field.

use serde::{Deserialize, Serialize};

use crate::bounds::{self, Bound};
use crate::error::ConfigError;

/// Default `queue_limit_packets`.
///
/// tc-netem's default is 1000, which at our 1 kHz haptic rate silently drops packets as soon as
/// the one-way delay exceeds 1 s; 10 000 holds 1 kHz traffic at up to ~10 s one-way.
pub const DEFAULT_QUEUE_LIMIT_PACKETS: usize = 10_000;

/// The impairment applied to one direction of a path.
///
/// Order of operations for each packet handed in (see [`Netem`](crate::Netem)):
/// 1. **loss** (`loss`): the packet may be dropped;
/// 2. **duplication** (`duplicate_probability`): a survivor may be copied once; each copy is
///    then scheduled on its own (own jitter, own reorder draw);
/// 3. **queue limit** (`queue_limit_packets`): a copy arriving when the model already holds
///    that many packets is dropped;
/// 4. **rate** (`rate_kbit`): the copy is serialised onto the link after the copies before it
///    (`wire_len * 8 / rate` each);
/// 5. **delay + jitter** (`delay_ms`, `jitter_*`): propagation, added after serialisation;
/// 6. **order**: a copy is never released before the previous in-order copy (jitter alone
///    never reorders), unless **reorder** (`reorder_probability`) picks it: then it skips the
///    delay, the jitter and the FIFO hold and is released as soon as it is serialised.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// Mean one-way delay, in ms. Default 0. Range `[0, 60_000]`
    /// ([`MAX_DELAY_MS`](crate::MAX_DELAY_MS)).
    pub delay_ms: f64,
    /// Jitter scale, in ms: the standard deviation for `normal`, `pareto` and `pareto_normal`;
    /// the half-width for `uniform` (delay in `[delay − jitter, delay + jitter]`, σ =
    /// jitter/√3, as tc-netem without a table). Default 0. Range `[0, 60_000]`.
    ///
    /// The jitter has zero mean, so `delay_ms` stays the mean delay, except where
    /// `delay + jitter` would go negative (clamped to 0) or the FIFO hold delays a packet
    /// behind a later-scheduled predecessor.
    pub jitter_ms: f64,
    /// Shape of the jitter distribution. Default `normal`.
    pub jitter_distribution: JitterDistribution,
    /// Correlation ρ of successive jitter samples, in `[0, 1)`. Default 0.
    ///
    /// A latent standard-normal AR(1) process g_n = ρ g_(n−1) + √(1−ρ²) ε_n is mapped onto the
    /// chosen distribution through its quantile function (a Gaussian copula). Unlike
    /// tc-netem's mixing, which shrinks the spread as ρ grows, this keeps the configured
    /// distribution exactly, whatever ρ; for `normal` the lag-1 correlation of the jitter is
    /// exactly ρ, for the others slightly less.
    pub jitter_correlation: f64,
    /// Loss model. Default none.
    pub loss: Loss,
    /// Probability that a surviving packet is sent twice, in `[0, 1]`. Default 0.
    pub duplicate_probability: f64,
    /// Probability that a copy skips the queue, in `[0, 1]`. Default 0 (no reordering).
    ///
    /// As tc-netem's `reorder`: a chosen copy is released as soon as it has been serialised
    /// (immediately without a rate limit), ignoring `delay_ms`, the jitter and the FIFO hold,
    /// so it overtakes the packets still in flight. It reorders only when the delay exceeds
    /// the packet spacing.
    pub reorder_probability: f64,
    /// Link rate limit, in kbit/s (1 kbit = 1000 bit). `None` (default): unlimited.
    ///
    /// A packet of L bytes occupies the link for L·8/rate; packets queue behind each other
    /// (serialisation delay), then travel `delay_ms` + jitter. Range `[1, 100_000_000]`
    /// ([`MIN_RATE_KBIT`](crate::MIN_RATE_KBIT), [`MAX_RATE_KBIT`](crate::MAX_RATE_KBIT)).
    pub rate_kbit: Option<f64>,
    /// Maximum number of packets the model holds at once (serialising or in flight), as
    /// tc-netem's `limit`. A copy arriving when full is dropped and counted in
    /// `dropped_queue`. Default [`DEFAULT_QUEUE_LIMIT_PACKETS`]. Range `[1, 100_000]`
    /// ([`MAX_QUEUE_LIMIT_PACKETS`](crate::MAX_QUEUE_LIMIT_PACKETS)).
    pub queue_limit_packets: usize,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            delay_ms: 0.0,
            jitter_ms: 0.0,
            jitter_distribution: JitterDistribution::Normal,
            jitter_correlation: 0.0,
            loss: Loss::None,
            duplicate_probability: 0.0,
            reorder_probability: 0.0,
            rate_kbit: None,
            queue_limit_packets: DEFAULT_QUEUE_LIMIT_PACKETS,
        }
    }
}

impl LinkConfig {
    /// An ideal link with a constant one-way delay, in ms.
    pub fn with_delay_ms(delay_ms: f64) -> Self {
        Self {
            delay_ms,
            ..Self::default()
        }
    }

    /// Check every field against its [`Bound`](crate::Bound); the error names the first bad
    /// one, its value and the range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        bounds::DELAY_MS.check("delay_ms", self.delay_ms)?;
        bounds::DELAY_MS.check("jitter_ms", self.jitter_ms)?;
        bounds::CORRELATION.check("jitter_correlation", self.jitter_correlation)?;
        self.loss.validate()?;
        bounds::PROBABILITY.check("duplicate_probability", self.duplicate_probability)?;
        bounds::PROBABILITY.check("reorder_probability", self.reorder_probability)?;
        if let Some(rate) = self.rate_kbit {
            bounds::RATE_KBIT.check("rate_kbit", rate)?;
        }
        bounds::check_queue_limit("queue_limit_packets", self.queue_limit_packets as u64)?;
        Ok(())
    }
}

/// Shape of the jitter distribution (see [`LinkConfig::jitter_ms`] for the scale).
///
/// Every shape is shifted to zero mean, so `delay_ms` is the mean delay.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JitterDistribution {
    /// Gaussian, σ = `jitter_ms`.
    #[default]
    Normal,
    /// Uniform on `[−jitter_ms, +jitter_ms]` (σ = `jitter_ms`/√3), as tc-netem's default.
    Uniform,
    /// Pareto with shape α = 3 (finite variance, heavy right tail: few but very late
    /// packets), shifted to zero mean and scaled to σ = `jitter_ms`.
    Pareto,
    /// As tc-netem's `paretonormal` table: the quantile mix ¼·normal + ¾·pareto (both driven
    /// by the same uniform draw), shifted to zero mean and scaled to σ = `jitter_ms`.
    ParetoNormal,
}

/// Loss model.
///
/// In TOML: `loss = { model = "random", probability = 0.01 }` or
/// `loss = { model = "gilbert_elliott", p = 0.01, r = 0.25 }`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum Loss {
    /// No loss (default).
    #[default]
    None,
    /// Independent loss: each packet is dropped with `probability`, in `[0, 1]`.
    Random {
        /// Loss probability per packet, in `[0, 1]`.
        probability: f64,
    },
    /// Two-state Markov (bursty) loss; see [`GilbertElliott`].
    GilbertElliott(GilbertElliott),
}

impl Loss {
    /// Independent loss with the given probability.
    pub fn random(probability: f64) -> Self {
        Loss::Random { probability }
    }

    /// Long-run fraction of packets lost.
    pub fn mean_loss(&self) -> f64 {
        match self {
            Loss::None => 0.0,
            Loss::Random { probability } => *probability,
            Loss::GilbertElliott(ge) => ge.mean_loss(),
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Loss::None => Ok(()),
            Loss::Random { probability } => bounds::PROBABILITY
                .check("loss.probability", *probability)
                .map(drop),
            Loss::GilbertElliott(ge) => ge.validate(),
        }
    }
}

/// Gilbert-Elliott loss: a Markov chain with a good and a bad state, stepped once per packet.
///
/// Parameter names follow tc-netem's `loss gemodel p r 1-h 1-k`:
/// `p` = P(good → bad), `r` = P(bad → good), `loss_bad` = 1−h = loss probability in the bad
/// state, `loss_good` = 1−k = loss probability in the good state. For each packet the chain
/// first steps, then the packet is lost with the new state's loss probability.
///
/// Stationary P(bad) = p/(p+r); mean loss = (r·loss_good + p·loss_bad)/(p+r). With the
/// defaults `loss_bad = 1`, `loss_good = 0` (the simple Gilbert model), losses come in bursts
/// of mean length 1/r.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GilbertElliott {
    /// P(good → bad) per packet, in `[0, 1]`. Default 0.
    pub p: f64,
    /// P(bad → good) per packet, in `(0, 1]`. Default 1.
    pub r: f64,
    /// Loss probability in the bad state (tc's 1−h), in `[0, 1]`. Default 1.
    pub loss_bad: f64,
    /// Loss probability in the good state (tc's 1−k), in `[0, 1]`. Default 0.
    pub loss_good: f64,
}

impl Default for GilbertElliott {
    fn default() -> Self {
        Self {
            p: 0.0,
            r: 1.0,
            loss_bad: 1.0,
            loss_good: 0.0,
        }
    }
}

impl GilbertElliott {
    /// The simple Gilbert model: every packet in the bad state is lost, none in the good.
    pub fn simple(p: f64, r: f64) -> Self {
        Self {
            p,
            r,
            ..Self::default()
        }
    }

    /// Stationary probability of the bad state, p/(p+r).
    pub fn stationary_bad(&self) -> f64 {
        self.p / (self.p + self.r)
    }

    /// Long-run fraction of packets lost: π_good·loss_good + π_bad·loss_bad.
    pub fn mean_loss(&self) -> f64 {
        let pi_bad = self.stationary_bad();
        (1.0 - pi_bad) * self.loss_good + pi_bad * self.loss_bad
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let p: Bound = bounds::PROBABILITY;
        p.check("loss.p", self.p)?;
        bounds::GE_R.check("loss.r", self.r)?;
        p.check("loss.loss_bad", self.loss_bad)?;
        p.check("loss.loss_good", self.loss_good)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::MAX_DELAY_MS;

    fn field_of(cfg: LinkConfig) -> &'static str {
        cfg.validate()
            .expect_err("config should be rejected")
            .field()
    }

    #[test]
    fn default_is_valid_and_ideal() {
        let cfg = LinkConfig::default();
        cfg.validate().unwrap();
        assert_eq!(cfg.delay_ms, 0.0);
        assert_eq!(cfg.loss, Loss::None);
        assert_eq!(cfg.rate_kbit, None);
        assert_eq!(cfg.queue_limit_packets, DEFAULT_QUEUE_LIMIT_PACKETS);
    }

    #[test]
    fn each_bad_field_is_named() {
        let d = LinkConfig::default;
        let cases: Vec<(LinkConfig, &str)> = vec![
            (
                LinkConfig {
                    delay_ms: -1.0,
                    ..d()
                },
                "delay_ms",
            ),
            (
                LinkConfig {
                    delay_ms: f64::NAN,
                    ..d()
                },
                "delay_ms",
            ),
            (
                LinkConfig {
                    delay_ms: f64::INFINITY,
                    ..d()
                },
                "delay_ms",
            ),
            (
                LinkConfig {
                    jitter_ms: -0.5,
                    ..d()
                },
                "jitter_ms",
            ),
            (
                LinkConfig {
                    jitter_correlation: 1.0,
                    ..d()
                },
                "jitter_correlation",
            ),
            (
                LinkConfig {
                    jitter_correlation: -0.1,
                    ..d()
                },
                "jitter_correlation",
            ),
            (
                LinkConfig {
                    loss: Loss::random(1.5),
                    ..d()
                },
                "loss.probability",
            ),
            (
                LinkConfig {
                    loss: Loss::GilbertElliott(GilbertElliott::simple(-0.1, 0.5)),
                    ..d()
                },
                "loss.p",
            ),
            (
                LinkConfig {
                    loss: Loss::GilbertElliott(GilbertElliott::simple(0.1, 0.0)),
                    ..d()
                },
                "loss.r",
            ),
            (
                LinkConfig {
                    loss: Loss::GilbertElliott(GilbertElliott {
                        loss_bad: 2.0,
                        ..Default::default()
                    }),
                    ..d()
                },
                "loss.loss_bad",
            ),
            (
                LinkConfig {
                    loss: Loss::GilbertElliott(GilbertElliott {
                        loss_good: f64::NAN,
                        ..Default::default()
                    }),
                    ..d()
                },
                "loss.loss_good",
            ),
            (
                LinkConfig {
                    duplicate_probability: 1.01,
                    ..d()
                },
                "duplicate_probability",
            ),
            (
                LinkConfig {
                    reorder_probability: -1e-9,
                    ..d()
                },
                "reorder_probability",
            ),
            (
                LinkConfig {
                    rate_kbit: Some(0.0),
                    ..d()
                },
                "rate_kbit",
            ),
            (
                LinkConfig {
                    rate_kbit: Some(f64::INFINITY),
                    ..d()
                },
                "rate_kbit",
            ),
            (
                LinkConfig {
                    queue_limit_packets: 0,
                    ..d()
                },
                "queue_limit_packets",
            ),
        ];
        // The values of issue 11: a rate that wedged the queue, and a delay beyond a minute.
        let cases = cases.into_iter().chain(
            [1e-300, 0.0, -5.0, f64::NAN, 0.5, 1e9]
                .map(|rate| {
                    (
                        LinkConfig {
                            rate_kbit: Some(rate),
                            ..d()
                        },
                        "rate_kbit",
                    )
                })
                .into_iter()
                .chain([
                    (LinkConfig::with_delay_ms(60_000.001), "delay_ms"),
                    (
                        LinkConfig {
                            jitter_ms: 61_000.0,
                            ..d()
                        },
                        "jitter_ms",
                    ),
                    (
                        LinkConfig {
                            queue_limit_packets: 100_001,
                            ..d()
                        },
                        "queue_limit_packets",
                    ),
                ]),
        );
        for (cfg, field) in cases {
            assert_eq!(field_of(cfg), field);
        }
    }

    #[test]
    fn message_names_field_value_and_range() {
        let err = LinkConfig {
            jitter_correlation: 1.2,
            ..LinkConfig::default()
        }
        .validate()
        .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("`jitter_correlation`"), "{msg}");
        assert!(msg.contains("1.2"), "{msg}");
        assert!(msg.contains("[0, 1)"), "{msg}");
    }

    #[test]
    fn boundaries_are_accepted() {
        let cfg = LinkConfig {
            delay_ms: MAX_DELAY_MS,
            jitter_ms: MAX_DELAY_MS,
            jitter_correlation: 0.999,
            loss: Loss::GilbertElliott(GilbertElliott {
                p: 1.0,
                r: 1.0,
                loss_bad: 1.0,
                loss_good: 1.0,
            }),
            duplicate_probability: 1.0,
            reorder_probability: 1.0,
            rate_kbit: Some(1.0),
            queue_limit_packets: 1,
            ..LinkConfig::default()
        };
        cfg.validate().unwrap();
    }

    #[test]
    fn gilbert_elliott_formulas() {
        let ge = GilbertElliott::simple(0.01, 0.24);
        assert!((ge.stationary_bad() - 0.04).abs() < 1e-12);
        assert!((ge.mean_loss() - 0.04).abs() < 1e-12);
        let ge = GilbertElliott {
            p: 0.1,
            r: 0.3,
            loss_bad: 0.5,
            loss_good: 0.02,
        };
        assert!((ge.mean_loss() - (0.75 * 0.02 + 0.25 * 0.5)).abs() < 1e-12);
    }

    #[test]
    fn serde_defaults_and_round_trip() {
        let cfg: LinkConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(cfg, LinkConfig::default());

        let cfg: LinkConfig = serde_json::from_str(
            r#"{"delay_ms": 50, "jitter_ms": 5, "jitter_distribution": "pareto_normal",
                "loss": {"model": "gilbert_elliott", "p": 0.01, "r": 0.25},
                "rate_kbit": 1000}"#,
        )
        .unwrap();
        assert_eq!(cfg.delay_ms, 50.0);
        assert_eq!(cfg.jitter_distribution, JitterDistribution::ParetoNormal);
        assert_eq!(
            cfg.loss,
            Loss::GilbertElliott(GilbertElliott::simple(0.01, 0.25))
        );
        assert_eq!(cfg.rate_kbit, Some(1000.0));
        cfg.validate().unwrap();

        let text = serde_json::to_string(&cfg).unwrap();
        let back: LinkConfig = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cfg);

        let random: LinkConfig =
            serde_json::from_str(r#"{"loss": {"model": "random", "probability": 0.1}}"#).unwrap();
        assert_eq!(random.loss, Loss::random(0.1));
    }

    #[test]
    fn serde_rejects_unknown_keys() {
        let err = serde_json::from_str::<LinkConfig>(r#"{"delay": 5}"#).unwrap_err();
        assert!(err.to_string().contains("delay"), "{err}");
        let err = serde_json::from_str::<LinkConfig>(
            r#"{"loss": {"model": "gilbert_elliott", "h": 0.5}}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains('h'), "{err}");
    }
}
