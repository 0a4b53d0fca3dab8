//! What the slave records: one [`SlaveSample`] per control tick on its sample topic
//! ([`SlaveSample::TOPIC`], `/slave/sample`), positions relative to the true surface of the
//! simulated environment.

use crate::entry::{f64_or_nan, sample, Motion};
use crate::topics::{sample_topic, TopicSpec};
use serde::{Deserialize, Serialize};

/// The slave's sample topic.
pub const SAMPLE_TOPIC: TopicSpec = sample_topic!("/slave/sample",
    title: "teleop.SlaveSample",
    description: "One 200 Hz control tick of the slave station.",
    clock: "slave",
    x_mm: "Tool penetration: position minus the simulated environment's true surface, mm",
    xdot_mm_s: "Tool velocity, mm/s",
    properties: [
        r#""force_n": {"type": ["number", "null"], "description": "Measured force, N"}"#,
        r#""target_mm": {"type": ["number", "null"], "description": "The robot's position target relative to the true surface, mm"}"#,
        r#""surface_mm": {"type": ["number", "null"], "description": "The true surface, mm (tool-axis coordinate)"}"#,
        r#""in_contact": {"type": "boolean", "description": "In contact per the slave's detector"}"#,
        r#""k": {"type": ["number", "null"], "description": "Estimated K (N/mm^n; N/mm for kv)"}"#,
        r#""b": {"type": ["number", "null"], "description": "Estimated B (N s/mm^(n+1); N s/mm for kv)"}"#,
        r#""n": {"type": ["number", "null"], "description": "Estimated n (null for kv)"}"#,
        r#""lambda": {"type": ["number", "null"], "description": "Forgetting factor of the last estimator sample"}"#,
        r#""e_est_n": {"type": ["number", "null"], "description": "Estimation error of the last estimator sample, N"}"#,
        r#""confidence": {"type": ["number", "null"], "description": "Model confidence in [0, 1]"}"#,
        r#""model_version": {"type": "integer", "minimum": 0, "description": "The model's version: estimator updates so far (it grows on the ticks that updated the estimate)"}"#,
    ],
    required: ["force_n", "target_mm", "surface_mm", "in_contact", "k", "b", "n", "lambda", "e_est_n", "confidence", "model_version"],
);

/// One control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlaveSample {
    /// When, and where the station's device was (the stylus; the tool).
    #[serde(flatten)]
    pub motion: Motion,
    /// Measured force, N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub force_n: f64,
    /// The position target − true surface, mm.
    #[serde(deserialize_with = "f64_or_nan")]
    pub target_mm: f64,
    /// The true surface, mm.
    #[serde(deserialize_with = "f64_or_nan")]
    pub surface_mm: f64,
    /// In contact per the detector.
    pub in_contact: bool,
    /// Estimated K.
    #[serde(deserialize_with = "f64_or_nan")]
    pub k: f64,
    /// Estimated B.
    #[serde(deserialize_with = "f64_or_nan")]
    pub b: f64,
    /// Estimated n (NaN for KV).
    #[serde(deserialize_with = "f64_or_nan")]
    pub n: f64,
    /// λ.
    #[serde(deserialize_with = "f64_or_nan")]
    pub lambda: f64,
    /// e_est, N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub e_est_n: f64,
    /// Confidence.
    #[serde(deserialize_with = "f64_or_nan")]
    pub confidence: f64,
    /// Estimator updates so far: the model's version.
    pub model_version: u64,
}

sample!(SlaveSample, "slave", SAMPLE_TOPIC);
