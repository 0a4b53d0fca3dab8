//! The impairment as the HTTP API reads and writes it: per direction, under the `netem`
//! command line's option names (`--delay-ms` → `delay_ms`, `--loss` → `loss`, ...).
//!
//! - [`PathImpairment`] / [`LinkImpairment`]: the full impairment, as `GET /api/netem`
//!   returns it.
//! - [`PathImpairmentPatch`] / [`LinkImpairmentPatch`]: what `PUT /api/netem` takes — the
//!   same shape, every field optional; a field left out stays as it is. What GET returns,
//!   PUT accepts (and changes nothing with).
//!
//! Values are checked by the same functions as the command line's (`options.rs`, over the
//! model's own bounds), and the result by [`LinkConfig::validate`]; an error names the field
//! (`down.loss`), the value and the range expected. The `--config` file is this patch in TOML,
//! checked the same way.
//!
//! The loss model is one of two, as on the command line, where `--loss` and `--gemodel`
//! conflict: `loss` is the probability of independent loss, `gemodel` the Gilbert-Elliott
//! parameters (or `null`). Setting `loss` > 0 replaces a `gemodel`; setting a `gemodel`
//! replaces independent loss; giving both, non-zero and non-null, is an error.

use serde::{Deserialize, Deserializer, Serialize};
use utoipa::ToSchema;

use clap::ValueEnum;
use teleop_netem::{ConfigError, GilbertElliott, JitterDistribution, LinkConfig, Loss, PathConfig};

use crate::options::{
    check_correlation, check_gemodel, check_ms, check_probability, check_queue_limit, check_rate,
};

/// Both directions' impairment (`down` = master → slave, `up` = slave → master).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PathImpairment {
    /// Master → slave (client → server).
    pub down: LinkImpairment,
    /// Slave → master (server → client).
    pub up: LinkImpairment,
}

/// One direction's impairment, under the command line's option names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkImpairment {
    /// One-way delay, ms, in [0, 60000] (`--delay-ms`).
    #[schema(minimum = 0, maximum = 60000)]
    pub delay_ms: f64,
    /// Jitter, ms, in [0, 60000]: σ, or the half-width for `uniform` (`--jitter-ms`).
    #[schema(minimum = 0, maximum = 60000)]
    pub jitter_ms: f64,
    /// Jitter distribution (`--jitter-dist`).
    pub jitter_dist: JitterDist,
    /// Correlation of successive jitter samples, in [0, 1) (`--correlation`).
    #[schema(minimum = 0, exclusive_maximum = 1)]
    pub correlation: f64,
    /// Independent loss probability, a fraction in [0, 1]; 0 when `gemodel` is in use
    /// (`--loss`).
    #[schema(minimum = 0, maximum = 1)]
    pub loss: f64,
    /// Gilbert-Elliott bursty loss, or null (`--gemodel`).
    pub gemodel: Option<GeModel>,
    /// Probability that a packet skips the delay and overtakes those in flight, in [0, 1]
    /// (`--reorder`).
    #[schema(minimum = 0, maximum = 1)]
    pub reorder: f64,
    /// Probability that a packet is delivered twice, in [0, 1] (`--duplicate`).
    #[schema(minimum = 0, maximum = 1)]
    pub duplicate: f64,
    /// Link rate, kbit/s, in [1, 100000000]; null: unlimited (`--rate-kbit`).
    #[schema(minimum = 1, maximum = 100000000)]
    pub rate_kbit: Option<f64>,
    /// Most packets held at once, in [1, 100000] (`--queue-limit`).
    #[schema(minimum = 1, maximum = 100000)]
    pub queue_limit: u64,
}

/// Gilbert-Elliott loss parameters, as `--gemodel P,R,1-H,1-K`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GeModel {
    /// P(good → bad) per packet, in [0, 1].
    #[schema(minimum = 0, maximum = 1)]
    pub p: f64,
    /// P(bad → good) per packet, in (0, 1]; mean burst length 1/r packets.
    #[schema(exclusive_minimum = 0, maximum = 1)]
    pub r: f64,
    /// Loss probability in the bad state (tc's 1-h), in [0, 1]. Default 1.
    #[serde(default = "one")]
    #[schema(minimum = 0, maximum = 1, default = 1.0)]
    pub loss_bad: f64,
    /// Loss probability in the good state (tc's 1-k), in [0, 1]. Default 0.
    #[serde(default)]
    #[schema(minimum = 0, maximum = 1, default = 0.0)]
    pub loss_good: f64,
}

fn one() -> f64 {
    1.0
}

impl From<GilbertElliott> for GeModel {
    fn from(ge: GilbertElliott) -> Self {
        Self {
            p: ge.p,
            r: ge.r,
            loss_bad: ge.loss_bad,
            loss_good: ge.loss_good,
        }
    }
}

impl From<GeModel> for GilbertElliott {
    fn from(ge: GeModel) -> Self {
        Self {
            p: ge.p,
            r: ge.r,
            loss_bad: ge.loss_bad,
            loss_good: ge.loss_good,
        }
    }
}

impl From<&LinkConfig> for LinkImpairment {
    fn from(c: &LinkConfig) -> Self {
        let (loss, gemodel) = match c.loss {
            Loss::None => (0.0, None),
            Loss::Random { probability } => (probability, None),
            Loss::GilbertElliott(ge) => (0.0, Some(ge.into())),
        };
        Self {
            delay_ms: c.delay_ms,
            jitter_ms: c.jitter_ms,
            jitter_dist: c.jitter_distribution.into(),
            correlation: c.jitter_correlation,
            loss,
            gemodel,
            reorder: c.reorder_probability,
            duplicate: c.duplicate_probability,
            rate_kbit: c.rate_kbit,
            queue_limit: c.queue_limit_packets as u64,
        }
    }
}

impl From<&PathConfig> for PathImpairment {
    fn from(c: &PathConfig) -> Self {
        Self {
            down: (&c.down).into(),
            up: (&c.up).into(),
        }
    }
}

/// A change to both directions: a direction left out stays as it is.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PathImpairmentPatch {
    /// Changes to master → slave.
    #[serde(default, deserialize_with = "present")]
    #[schema(nullable = false)]
    pub down: Option<LinkImpairmentPatch>,
    /// Changes to slave → master.
    #[serde(default, deserialize_with = "present")]
    #[schema(nullable = false)]
    pub up: Option<LinkImpairmentPatch>,
}

/// A change to one direction: every field optional, a field left out stays as it is. The
/// fields and ranges are [`LinkImpairment`]'s. `null` is accepted only where it means
/// something: `gemodel` (no Gilbert-Elliott loss) and `rate_kbit` (unlimited).
#[derive(Debug, Clone, Default, PartialEq, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkImpairmentPatch {
    /// One-way delay, ms, in [0, 60000].
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, maximum = 60000, nullable = false)]
    pub delay_ms: Option<f64>,
    /// Jitter, ms, in [0, 60000].
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, maximum = 60000, nullable = false)]
    pub jitter_ms: Option<f64>,
    /// Jitter distribution.
    #[serde(default, deserialize_with = "present")]
    #[schema(nullable = false)]
    pub jitter_dist: Option<JitterDist>,
    /// Jitter correlation, in [0, 1).
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, exclusive_maximum = 1, nullable = false)]
    pub correlation: Option<f64>,
    /// Independent loss probability, in [0, 1]; > 0 replaces a `gemodel`.
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, maximum = 1, nullable = false)]
    pub loss: Option<f64>,
    /// Gilbert-Elliott loss (replaces independent loss), or null for none.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<GeModel>)]
    pub gemodel: Option<Option<GeModel>>,
    /// Reorder probability, in [0, 1].
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, maximum = 1, nullable = false)]
    pub reorder: Option<f64>,
    /// Duplication probability, in [0, 1].
    #[serde(default, deserialize_with = "present")]
    #[schema(minimum = 0, maximum = 1, nullable = false)]
    pub duplicate: Option<f64>,
    /// Link rate, kbit/s, in [1, 100000000]; null: unlimited.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<f64>)]
    #[schema(minimum = 1, maximum = 100000000)]
    pub rate_kbit: Option<Option<f64>>,
    /// Most packets held at once, in [1, 100000].
    #[serde(default, deserialize_with = "present_whole")]
    #[schema(minimum = 1, maximum = 100000, nullable = false)]
    pub queue_limit: Option<u64>,
}

/// A field that is present: `Some(value)` (a `null` is the value's own business: an error
/// for a number, `None` for an `Option`). Absent fields are `None` through `default`.
fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

/// A present whole number (an integer, or a number without a fraction: JSON Schema's
/// `integer` includes `1.0`) as `Some`; absent is `None` through `default`.
fn present_whole<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    struct Whole;
    impl serde::de::Visitor<'_> for Whole {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a whole number")
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::custom(format!("{v}: expected a whole number ≥ 0")))
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<u64, E> {
            // 2^64 itself is not a u64; below it, a float without a fraction is exact.
            if v.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(&v) {
                Ok(v as u64)
            } else {
                Err(E::custom(format!("{v}: expected a whole number ≥ 0")))
            }
        }
    }
    d.deserialize_any(Whole).map(Some)
}

/// A bad change: which field, and why (names the value and what was expected).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImpairmentError {
    /// The body is not JSON of the expected shape (the message names the field if there is
    /// one to name).
    #[error("{0}")]
    Body(String),
    /// A field's value is out of range.
    #[error("`{field}` = {value} is invalid: {expected}")]
    Invalid {
        /// The field, with its direction: `down.loss`, `up.gemodel.r`.
        field: String,
        /// The value given, as JSON.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// `loss` and `gemodel` were both given, non-zero and non-null.
    #[error(
        "`{direction}.loss` = {loss} and `{direction}.gemodel` are both set: one loss model per \
         direction (set `loss` to 0 or `gemodel` to null)"
    )]
    TwoLossModels {
        /// `down` or `up`.
        direction: &'static str,
        /// The `loss` given.
        loss: f64,
    },
}

impl ImpairmentError {
    /// The field named, if one is (`down.loss`).
    pub fn field(&self) -> Option<&str> {
        match self {
            ImpairmentError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }
}

impl From<ConfigError> for ImpairmentError {
    fn from(err: ConfigError) -> Self {
        let ConfigError::OutOfRange {
            field,
            value,
            expected,
        } = err;
        ImpairmentError::Invalid {
            field: api_field(field).to_owned(),
            value: value.to_string(),
            expected: format!("expected {expected}"),
        }
    }
}

/// The API field that sets a [`LinkConfig`] field (as [`ConfigError::field`] names it).
fn api_field(config_field: &str) -> &str {
    match config_field {
        "jitter_correlation" => "correlation",
        "loss.probability" => "loss",
        "loss.p" => "gemodel.p",
        "loss.r" => "gemodel.r",
        "loss.loss_bad" => "gemodel.loss_bad",
        "loss.loss_good" => "gemodel.loss_good",
        "duplicate_probability" => "duplicate",
        "reorder_probability" => "reorder",
        "queue_limit_packets" => "queue_limit",
        other => other,
    }
}

impl PathImpairmentPatch {
    /// Parse a `PUT /api/netem` body. Errors name the field where serde's message does not.
    pub fn from_json(body: &[u8]) -> Result<Self, ImpairmentError> {
        let value: serde_json::Value = serde_json::from_slice(body)
            .map_err(|err| ImpairmentError::Body(format!("the body is not JSON: {err}")))?;
        let serde_json::Value::Object(map) = &value else {
            return Err(ImpairmentError::Body(format!(
                "expected a JSON object {{\"down\": {{...}}, \"up\": {{...}}}}, got {value}"
            )));
        };
        let mut patch = Self::default();
        for (key, link) in map {
            let slot = match key.as_str() {
                "down" => &mut patch.down,
                "up" => &mut patch.up,
                other => {
                    return Err(ImpairmentError::Body(format!(
                        "unknown direction `{other}`: expected `down` (master → slave) or `up` \
                         (slave → master)"
                    )))
                }
            };
            *slot = Some(parse_link(key, link)?);
        }
        Ok(patch)
    }

    /// The config after this change to `current`: each given field checked (the error names
    /// it), then both directions validated as a whole.
    pub fn apply(&self, current: &PathConfig) -> Result<PathConfig, ImpairmentError> {
        let mut new = current.clone();
        if let Some(down) = &self.down {
            new.down = down.apply("down", &current.down)?;
        }
        if let Some(up) = &self.up {
            new.up = up.apply("up", &current.up)?;
        }
        Ok(new)
    }
}

/// One direction's patch from JSON; on a type error, the first field that fails alone is
/// named.
fn parse_link(
    direction: &str,
    value: &serde_json::Value,
) -> Result<LinkImpairmentPatch, ImpairmentError> {
    serde_json::from_value(value.clone()).map_err(|err| {
        if let serde_json::Value::Object(map) = value {
            for (key, field) in map {
                let alone =
                    serde_json::Value::Object([(key.clone(), field.clone())].into_iter().collect());
                if let Err(err) = serde_json::from_value::<LinkImpairmentPatch>(alone) {
                    return ImpairmentError::Body(format!("`{direction}.{key}` = {field}: {err}"));
                }
            }
        }
        ImpairmentError::Body(format!("`{direction}`: {err}"))
    })
}

impl LinkImpairmentPatch {
    /// `current` with the given fields changed, each checked as the command line checks it;
    /// `direction` (`down`/`up`) prefixes the field names in errors.
    pub fn apply(
        &self,
        direction: &'static str,
        current: &LinkConfig,
    ) -> Result<LinkConfig, ImpairmentError> {
        let invalid = |field: &str, value: String, expected: String| ImpairmentError::Invalid {
            field: format!("{direction}.{field}"),
            value,
            expected,
        };
        let num = |field: &str, value: Option<f64>, check: fn(f64) -> Result<f64, String>| {
            value
                .map(|v| check(v).map_err(|err| invalid(field, v.to_string(), err)))
                .transpose()
        };
        let mut new = current.clone();
        if let Some(v) = num("delay_ms", self.delay_ms, check_ms)? {
            new.delay_ms = v;
        }
        if let Some(v) = num("jitter_ms", self.jitter_ms, check_ms)? {
            new.jitter_ms = v;
        }
        if let Some(d) = self.jitter_dist {
            new.jitter_distribution = d.into();
        }
        if let Some(v) = num("correlation", self.correlation, check_correlation)? {
            new.jitter_correlation = v;
        }
        if let Some(v) = num("reorder", self.reorder, check_probability)? {
            new.reorder_probability = v;
        }
        if let Some(v) = num("duplicate", self.duplicate, check_probability)? {
            new.duplicate_probability = v;
        }
        if let Some(rate) = self.rate_kbit {
            new.rate_kbit = num("rate_kbit", rate, check_rate)?;
        }
        if let Some(n) = self.queue_limit {
            new.queue_limit_packets =
                check_queue_limit(n).map_err(|err| invalid("queue_limit", n.to_string(), err))?;
        }
        let loss = num("loss", self.loss, check_probability)?;
        let gemodel = self
            .gemodel
            .map(|ge| {
                ge.map(|ge| {
                    check_gemodel(ge.into()).map_err(|(name, err)| {
                        let value = match name {
                            "p" => ge.p,
                            "r" => ge.r,
                            "loss_bad" => ge.loss_bad,
                            _ => ge.loss_good,
                        };
                        invalid(&format!("gemodel.{name}"), value.to_string(), err)
                    })
                })
                .transpose()
            })
            .transpose()?;
        new.loss = merge_loss(direction, current.loss, loss, gemodel)?;
        new.validate().map_err(|err| {
            let ConfigError::OutOfRange {
                field,
                value,
                expected,
            } = err;
            invalid(
                api_field(field),
                value.to_string(),
                format!("expected {expected}"),
            )
        })?;
        Ok(new)
    }
}

/// The loss model after a change of `loss` and/or `gemodel` (see the module docs): the one
/// given wins; `loss: 0` alone leaves a Gilbert-Elliott model (whose `loss` reads 0), and
/// `gemodel: null` alone leaves independent loss.
fn merge_loss(
    direction: &'static str,
    current: Loss,
    loss: Option<f64>,
    gemodel: Option<Option<GilbertElliott>>,
) -> Result<Loss, ImpairmentError> {
    let current_is_ge = matches!(current, Loss::GilbertElliott(_));
    Ok(match (loss, gemodel) {
        (None, None) => current,
        (Some(p), Some(Some(_))) if p > 0.0 => {
            return Err(ImpairmentError::TwoLossModels { direction, loss: p })
        }
        (_, Some(Some(ge))) => Loss::GilbertElliott(ge),
        (Some(p), _) if p > 0.0 => Loss::random(p),
        (Some(_), None) if current_is_ge => current,
        (Some(_), _) => Loss::None,
        (None, Some(None)) if current_is_ge => Loss::None,
        (None, Some(None)) => current,
    })
}

/// Jitter distribution names, as tc-netem spells them (on the command line and in the HTTP
/// API's JSON alike).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize, utoipa::ToSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum JitterDist {
    /// Gaussian, σ = jitter.
    Normal,
    /// Uniform on [−jitter, +jitter] (tc-netem's default shape).
    Uniform,
    /// Pareto (α = 3), heavy right tail, shifted to zero mean, σ = jitter.
    Pareto,
    /// ¼ normal + ¾ pareto, as tc's paretonormal table, σ = jitter.
    #[value(
        name = "paretonormal",
        alias = "pareto-normal",
        alias = "pareto_normal"
    )]
    #[serde(alias = "pareto-normal", alias = "pareto_normal")]
    ParetoNormal,
}

impl From<JitterDistribution> for JitterDist {
    fn from(d: JitterDistribution) -> Self {
        match d {
            JitterDistribution::Normal => JitterDist::Normal,
            JitterDistribution::Uniform => JitterDist::Uniform,
            JitterDistribution::Pareto => JitterDist::Pareto,
            JitterDistribution::ParetoNormal => JitterDist::ParetoNormal,
        }
    }
}

impl From<JitterDist> for JitterDistribution {
    fn from(d: JitterDist) -> Self {
        match d {
            JitterDist::Normal => JitterDistribution::Normal,
            JitterDist::Uniform => JitterDistribution::Uniform,
            JitterDist::Pareto => JitterDistribution::Pareto,
            JitterDist::ParetoNormal => JitterDistribution::ParetoNormal,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn patch(json: &str) -> Result<PathImpairmentPatch, ImpairmentError> {
        PathImpairmentPatch::from_json(json.as_bytes())
    }

    fn put(current: &PathConfig, json: &str) -> Result<PathConfig, ImpairmentError> {
        patch(json)?.apply(current)
    }

    fn sample_configs() -> Vec<PathConfig> {
        vec![
            PathConfig::default(),
            PathConfig {
                down: LinkConfig {
                    delay_ms: 20.0,
                    jitter_ms: 2.5,
                    jitter_distribution: JitterDistribution::ParetoNormal,
                    jitter_correlation: 0.25,
                    loss: Loss::random(0.01),
                    reorder_probability: 0.1,
                    duplicate_probability: 0.02,
                    rate_kbit: Some(1000.0),
                    queue_limit_packets: 50,
                },
                up: LinkConfig {
                    loss: Loss::GilbertElliott(GilbertElliott {
                        p: 0.01,
                        r: 0.25,
                        loss_bad: 0.9,
                        loss_good: 0.001,
                    }),
                    ..LinkConfig::with_delay_ms(80.0)
                },
            },
        ]
    }

    #[test]
    fn what_get_returns_put_accepts_and_changes_nothing() {
        for config in sample_configs() {
            let body = serde_json::to_string(&PathImpairment::from(&config)).unwrap();
            assert_eq!(put(&config, &body).unwrap(), config, "{body}");
            // And onto another config, it sets exactly that one.
            assert_eq!(
                put(&PathConfig::default(), &body).unwrap(),
                config,
                "{body}"
            );
            let back: PathImpairment = serde_json::from_str(&body).unwrap();
            assert_eq!(back, PathImpairment::from(&config));
        }
    }

    #[test]
    fn fields_left_out_stay_unchanged() {
        let current = sample_configs()[1].clone();
        let new = put(&current, r#"{"down": {"delay_ms": 80}}"#).unwrap();
        assert_eq!(new.down.delay_ms, 80.0);
        assert_eq!(
            LinkConfig {
                delay_ms: 20.0,
                ..new.down.clone()
            },
            current.down
        );
        assert_eq!(new.up, current.up);
        assert_eq!(put(&current, "{}").unwrap(), current);
        assert_eq!(put(&current, r#"{"up": {}}"#).unwrap(), current);
    }

    #[test]
    fn out_of_range_values_name_the_field_and_the_range() {
        let current = PathConfig::default();
        for (json, field, range) in [
            (r#"{"down": {"loss": 1.5}}"#, "down.loss", "[0, 1]"),
            (r#"{"up": {"delay_ms": -3}}"#, "up.delay_ms", "[0, 60000]"),
            (
                r#"{"up": {"delay_ms": 60001}}"#,
                "up.delay_ms",
                "[0, 60000]",
            ),
            (
                r#"{"up": {"jitter_ms": 1e6}}"#,
                "up.jitter_ms",
                "[0, 60000]",
            ),
            (
                r#"{"down": {"rate_kbit": 1e-300}}"#,
                "down.rate_kbit",
                "[1, 100000000] kbit/s",
            ),
            (
                r#"{"up": {"rate_kbit": -5}}"#,
                "up.rate_kbit",
                "[1, 100000000]",
            ),
            (
                r#"{"down": {"queue_limit": 100001}}"#,
                "down.queue_limit",
                "[1, 100000]",
            ),
            (r#"{"up": {"correlation": 1}}"#, "up.correlation", "[0, 1)"),
            (
                r#"{"down": {"rate_kbit": 0}}"#,
                "down.rate_kbit",
                "[1, 100000000]",
            ),
            (
                r#"{"down": {"queue_limit": 0}}"#,
                "down.queue_limit",
                "[1, 100000]",
            ),
            (
                r#"{"up": {"gemodel": {"p": 0.1, "r": 0}}}"#,
                "up.gemodel.r",
                "(0, 1]",
            ),
            (
                r#"{"up": {"gemodel": {"p": 1.1, "r": 0.5}}}"#,
                "up.gemodel.p",
                "[0, 1]",
            ),
        ] {
            let err = put(&current, json).unwrap_err();
            assert_eq!(err.field(), Some(field), "{json}: {err}");
            let msg = err.to_string();
            assert!(msg.contains(field) && msg.contains(range), "{json}: {msg}");
        }
    }

    #[test]
    fn malformed_bodies_say_what_is_wrong() {
        let current = PathConfig::default();
        for (json, needle) in [
            ("not json", "not JSON"),
            ("[1]", "expected a JSON object"),
            (r#"{"sideways": {}}"#, "unknown direction `sideways`"),
            (r#"{"down": {"delay": 5}}"#, "unknown field `delay`"),
            (r#"{"down": {"delay_ms": "5"}}"#, "`down.delay_ms`"),
            (r#"{"down": {"delay_ms": null}}"#, "`down.delay_ms`"),
            (r#"{"up": {"jitter_dist": "gamma"}}"#, "`up.jitter_dist`"),
            (r#"{"down": 5}"#, "`down`"),
        ] {
            let err = put(&current, json).unwrap_err().to_string();
            assert!(err.contains(needle), "{json}: {err}");
        }
    }

    #[test]
    fn nulls_mean_unlimited_and_no_gemodel() {
        let current = sample_configs()[1].clone();
        let new = put(
            &current,
            r#"{"down": {"rate_kbit": null}, "up": {"gemodel": null}}"#,
        )
        .unwrap();
        assert_eq!(new.down.rate_kbit, None);
        assert_eq!(new.up.loss, Loss::None);
    }

    #[test]
    fn one_loss_model_per_direction() {
        let ge = GilbertElliott::simple(0.01, 0.25);
        let random = PathConfig::symmetric(LinkConfig {
            loss: Loss::random(0.2),
            ..LinkConfig::default()
        });
        let with_ge = PathConfig::symmetric(LinkConfig {
            loss: Loss::GilbertElliott(ge),
            ..LinkConfig::default()
        });
        let gemodel = r#"{"down": {"gemodel": {"p": 0.01, "r": 0.25}}}"#;
        // A gemodel replaces independent loss, and loss > 0 replaces a gemodel.
        assert_eq!(
            put(&random, gemodel).unwrap().down.loss,
            Loss::GilbertElliott(ge)
        );
        let new = put(&with_ge, r#"{"down": {"loss": 0.3}}"#).unwrap();
        assert_eq!(new.down.loss, Loss::random(0.3));
        // `loss: 0` alone leaves the gemodel; `gemodel: null` alone leaves independent loss.
        assert_eq!(put(&with_ge, r#"{"down": {"loss": 0}}"#).unwrap(), with_ge);
        assert_eq!(
            put(&random, r#"{"down": {"gemodel": null}}"#).unwrap(),
            random
        );
        // Both at once, non-zero and non-null: refused, naming both.
        let err = put(
            &random,
            r#"{"down": {"loss": 0.1, "gemodel": {"p": 0.01, "r": 0.25}}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("down.loss") && err.contains("down.gemodel"),
            "{err}"
        );
        // `loss: 0` with `gemodel: null` clears either.
        let none = put(&with_ge, r#"{"down": {"loss": 0, "gemodel": null}}"#).unwrap();
        assert_eq!(none.down.loss, Loss::None);
    }

    #[test]
    fn jitter_dist_takes_the_command_line_spellings() {
        let current = PathConfig::default();
        for (name, dist) in [
            ("normal", JitterDistribution::Normal),
            ("uniform", JitterDistribution::Uniform),
            ("pareto", JitterDistribution::Pareto),
            ("paretonormal", JitterDistribution::ParetoNormal),
            ("pareto_normal", JitterDistribution::ParetoNormal),
        ] {
            let json = format!(r#"{{"up": {{"jitter_dist": "{name}"}}}}"#);
            assert_eq!(put(&current, &json).unwrap().up.jitter_distribution, dist);
        }
        let view = serde_json::to_value(LinkImpairment::from(&LinkConfig {
            jitter_distribution: JitterDistribution::ParetoNormal,
            ..LinkConfig::default()
        }))
        .unwrap();
        assert_eq!(view["jitter_dist"], "paretonormal");
    }
}
