//! What the master records: one [`MasterSample`] per haptic loop tick on its sample topic
//! ([`MasterSample::TOPIC`], `/master/sample`).

use crate::entry::{f64_or_nan, sample, Motion};
use crate::topics::{sample_topic, TopicSpec};
use serde::{Deserialize, Serialize};

/// The master's sample topic.
pub const SAMPLE_TOPIC: TopicSpec = sample_topic!("/master/sample",
    title: "teleop.MasterSample",
    description: "One 1 kHz haptic loop tick of the master station.",
    clock: "master",
    x_mm: "Stylus position along the tool axis, mm (raw: the master does not know the true surface)",
    xdot_mm_s: "Stylus velocity, mm/s",
    properties: [
        r#""predicted_n": {"type": ["number", "null"], "description": "Predicted master force before fade and saturation, N"}"#,
        r#""rendered_n": {"type": ["number", "null"], "description": "Force the device exerts on the hand (saturated), N"}"#,
        r#""mode": {"type": "string", "description": "The mode being rendered"}"#,
        r#""blend_hc": {"type": ["number", "null"], "description": "auto: the blend weight of HC (1 = pure HC)"}"#,
        r#""fade": {"type": ["number", "null"], "description": "Stale-link fade factor (1 = fresh link)"}"#,
        r#""energy_mj": {"type": ["number", "null"], "description": "Energy absorbed at the master port so far (passivity observer), mJ"}"#,
        r#""phase": {"type": ["string", "null"], "enum": ["approach", "insertion", "palpation", "retraction", "done", null], "description": "The simulated operator's protocol phase (null: a real device)"}"#,
        r#""operator_s": {"type": ["number", "null"], "minimum": 0, "description": "The simulated operator's clock (the lab's trial time), s; null with a real device and before the operator starts"}"#,
        r#""offset_mm": {"type": "number", "description": "The master-slave position offset the first contact re-indexed, mm: the stylus at x_mm is at the tissue depth x_mm - offset_mm"}"#,
        r#""rendered_surface_mm": {"type": ["number", "null"], "description": "The surface of the environment the master renders, in its own frame, mm; null while none is"}"#,
        r#""model_version": {"type": ["integer", "null"], "minimum": 0, "description": "Version (envelope sequence number) of the environment model felt now; null while none is"}"#,
    ],
    required: ["predicted_n", "rendered_n", "mode", "blend_hc", "fade", "energy_mj", "phase", "operator_s", "offset_mm", "rendered_surface_mm", "model_version"],
);

/// One haptic loop tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MasterSample {
    /// When, and where the station's device was (the stylus; the tool).
    #[serde(flatten)]
    pub motion: Motion,
    /// Predicted force before fade and saturation, N (the record's `force_n`).
    #[serde(deserialize_with = "f64_or_nan")]
    pub predicted_n: f64,
    /// Force rendered on the hand, N.
    #[serde(deserialize_with = "f64_or_nan")]
    pub rendered_n: f64,
    /// The mode being rendered.
    pub mode: String,
    /// The auto blend weight of HC.
    #[serde(deserialize_with = "f64_or_nan")]
    pub blend_hc: f64,
    /// Fade factor.
    #[serde(deserialize_with = "f64_or_nan")]
    pub fade: f64,
    /// Energy absorbed at the port so far, mJ.
    #[serde(deserialize_with = "f64_or_nan")]
    pub energy_mj: f64,
    /// The simulated operator's phase (`approach`, `insertion`, `palpation`, `retraction`,
    /// `done`); `None` with a real device, which has no protocol.
    pub phase: Option<String>,
    /// The simulated operator's clock, s (the lab's trial time); `None` with a real device and
    /// before the operator starts. Analysis aligns lab and live by it, without replaying.
    #[serde(default)]
    pub operator_s: Option<f64>,
    /// The re-indexed position offset, mm: the stylus at `x_mm` is at the tissue depth
    /// `x_mm − offset_mm` (0 in recordings made before it was recorded).
    #[serde(default)]
    pub offset_mm: f64,
    /// The rendered surface in the master's frame, mm; `None` while none is.
    #[serde(default)]
    pub rendered_surface_mm: Option<f64>,
    /// The version of the model felt now; `None` while none is.
    #[serde(default)]
    pub model_version: Option<u64>,
}

sample!(MasterSample, "master", SAMPLE_TOPIC);
