//! What the slave records (`--record FILE.mcap`, `[record] path`): one [`SlaveSample`] per
//! control tick on [`SAMPLE_TOPIC`], positions relative to the true surface of the simulated
//! environment, plus the shared topics of [`crate::recorder`] (messages sent and
//! received, mode changes, safety events). `teleop-lab export` turns it into the record CSV.

use super::config_file::SlaveFile;
use crate::recorder::{f64_or_nan, Manifest, RecordSink, Recorder, Sample, TopicSpec};
use crate::StationClock;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The slave's sample topic.
pub const SAMPLE_TOPIC: TopicSpec = TopicSpec {
    topic: "/slave/sample",
    schema_name: "teleop.SlaveSample",
    schema: r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.SlaveSample",
  "description": "One 200 Hz control tick of the slave station.",
  "$comment": "null stands for NaN",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "The tick's deadline, µs on the slave's clock"},
    "x_mm": {"type": ["number", "null"], "description": "Tool penetration: position minus the simulated environment's true surface, mm"},
    "xdot_mm_s": {"type": ["number", "null"], "description": "Tool velocity, mm/s"},
    "force_n": {"type": ["number", "null"], "description": "Measured force, N"},
    "target_mm": {"type": ["number", "null"], "description": "The robot's position target relative to the true surface, mm"},
    "surface_mm": {"type": ["number", "null"], "description": "The true surface, mm (tool-axis coordinate)"},
    "in_contact": {"type": "boolean", "description": "In contact per the slave's detector"},
    "k": {"type": ["number", "null"], "description": "Estimated K (N/mm^n; N/mm for kv)"},
    "b": {"type": ["number", "null"], "description": "Estimated B (N s/mm^(n+1); N s/mm for kv)"},
    "n": {"type": ["number", "null"], "description": "Estimated n (null for kv)"},
    "lambda": {"type": ["number", "null"], "description": "Forgetting factor of the last estimator sample"},
    "e_est_n": {"type": ["number", "null"], "description": "Estimation error of the last estimator sample, N"},
    "confidence": {"type": ["number", "null"], "description": "Model confidence in [0, 1]"}
  },
  "required": ["t_us", "x_mm", "xdot_mm_s", "force_n", "target_mm", "surface_mm", "in_contact", "k", "b", "n", "lambda", "e_est_n", "confidence"]
}"#,
};

/// One control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlaveSample {
    /// The tick's deadline, µs on the slave's clock.
    pub t_us: u64,
    /// Tool penetration (position − true surface), mm.
    #[serde(deserialize_with = "f64_or_nan")]
    pub x_mm: f64,
    /// Tool velocity, mm/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub xdot_mm_s: f64,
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
}

impl Sample for SlaveSample {
    fn t_us(&self) -> u64 {
        self.t_us
    }
}

/// Starts the recorder for `path`: the manifest holds the configuration, the sensor seed and
/// the versions.
pub fn start(
    path: &Path,
    settings: &SlaveFile,
    clock: &StationClock,
) -> anyhow::Result<(Recorder, RecordSink<SlaveSample>)> {
    let config_toml = toml::to_string(settings)?;
    let mut manifest = Manifest::new("slave", config_toml);
    manifest
        .seeds
        .insert("sensor".into(), settings.devices.seed);
    manifest
        .versions
        .insert("slave-station".into(), env!("CARGO_PKG_VERSION").into());
    Recorder::start(path, SAMPLE_TOPIC, manifest, clock.epoch())
}
