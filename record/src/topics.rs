//! The topics every recording has besides the station's sample topic, and their JSON
//! Schemas (draft 2020-12). Every message carries `t_us`, µs on the station clock.

/// Messages the station sent: `{t_us, channel, seq, kind, envelope}`.
pub const TOPIC_SENT: &str = "/messages/sent";
/// Messages the station received (after the link's validation), same schema.
pub const TOPIC_RECEIVED: &str = "/messages/received";
/// Mode changes: `{t_us, mode, requested}`.
pub const TOPIC_MODE: &str = "/mode";
/// Safety events: `{t_us, kind, state, detail}`.
pub const TOPIC_SAFETY: &str = "/safety";
/// Clock offset (peer − local) and round trip from the heartbeats: `{t_us, clock_offset_us,
/// rtt_us}`.
pub const TOPIC_CLOCK: &str = "/clock";
/// The recorder's own counters, at each flush: `{t_us, written, dropped}`.
pub const TOPIC_RECORDER: &str = "/recorder";
/// Safety events, mode changes, contact and session events and errors as Foxglove's
/// `foxglove.Log` (its published schema, `record/schemas/foxglove.Log.json`), so they show in
/// Foxglove's Log panel: `{timestamp: {sec, nsec}, level, message, name, file, line}`.
pub const TOPIC_LOG: &str = "/log";
/// Contact onsets and releases as the station's detector sees them: `{t_us, in_contact,
/// first, x_mm, force_n}` (`first`: the station's first contact).
pub const TOPIC_CONTACT: &str = "/contact";

/// Foxglove's published JSON Schema of `foxglove.Log`, vendored unchanged
/// (`record/schemas/README.md` names its source).
pub const FOXGLOVE_LOG_SCHEMA: &str = include_str!("../schemas/foxglove.Log.json");

/// One topic of a recording: its name and the JSON Schema of its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// The MCAP topic, e.g. `/master/sample`.
    pub topic: &'static str,
    /// The schema's name, e.g. `teleop.MasterSample`.
    pub schema_name: &'static str,
    /// The JSON Schema (draft 2020-12) text.
    pub schema: &'static str,
}

/// The JSON Schema (draft 2020-12) text of an object, from what differs between schemas:
/// its title, optional description and `$comment`, its properties (each `"name": {…}`) and
/// the required names. Every recording's schema is written with it.
macro_rules! object_schema {
    (
        title: $title:literal,
        $(description: $description:literal,)?
        $(comment: $comment:literal,)?
        properties: [$first:expr $(, $property:expr)* $(,)?],
        required: [$required_first:literal $(, $required:literal)* $(,)?] $(,)?
    ) => {
        concat!(
            "{\n",
            "  \"$schema\": \"https://json-schema.org/draft/2020-12/schema\",\n",
            "  \"title\": \"", $title, "\",\n",
            $("  \"description\": \"", $description, "\",\n",)?
            $("  \"$comment\": \"", $comment, "\",\n",)?
            "  \"type\": \"object\",\n",
            "  \"properties\": {\n",
            "    ", $first, $(",\n    ", $property,)* "\n",
            "  },\n",
            "  \"required\": [\"", $required_first, "\"", $(", \"", $required, "\"",)* "]\n",
            "}"
        )
    };
}
pub(crate) use object_schema;

/// A [`TopicSpec`] whose schema's name is its title: `topic_spec!("/topic", title: …, …)`
/// with the rest as [`object_schema!`] takes it.
macro_rules! topic_spec {
    ($topic:expr, title: $title:literal, $($schema:tt)*) => {
        $crate::topics::TopicSpec {
            topic: $topic,
            schema_name: $title,
            schema: $crate::topics::object_schema!(title: $title, $($schema)*),
        }
    };
}
pub(crate) use topic_spec;

/// A station's sample topic: the [`Motion`](crate::Motion) every sample opens with (`t_us`
/// on the `clock` station's clock, `x_mm` and `xdot_mm_s` as the role means them), then the
/// role's own properties; floats may be `null` (NaN).
macro_rules! sample_topic {
    (
        $topic:literal,
        title: $title:literal,
        description: $description:literal,
        clock: $clock:literal,
        x_mm: $x:literal,
        xdot_mm_s: $xdot:literal,
        properties: [$($property:expr),* $(,)?],
        required: [$($required:literal),* $(,)?] $(,)?
    ) => {
        $crate::topics::topic_spec!($topic,
            title: $title,
            description: $description,
            comment: "null stands for NaN",
            properties: [
                concat!(r#""t_us": {"type": "integer", "description": "The tick's deadline, µs on the "#, $clock, r#"'s clock"}"#),
                concat!(r#""x_mm": {"type": ["number", "null"], "description": ""#, $x, r#""}"#),
                concat!(r#""xdot_mm_s": {"type": ["number", "null"], "description": ""#, $xdot, r#""}"#),
                $($property),*
            ],
            required: ["t_us", "x_mm", "xdot_mm_s", $($required),*],
        )
    };
}
pub(crate) use sample_topic;

/// `t_us` as the shared topics' schemas describe it.
macro_rules! t_us {
    () => {
        r#""t_us": {"type": "integer", "description": "µs on this station's clock"}"#
    };
}

/// [`TOPIC_SENT`] and [`TOPIC_RECEIVED`] share it: the envelope and every message body,
/// typed (`record/schemas/teleop.Message.json`).
pub const MESSAGE_SCHEMA: &str = include_str!("../schemas/teleop.Message.json");

/// The shared topics, in order after the station's sample topic. A channel is written with
/// its first message: a recording has no empty channels.
pub(crate) const SHARED_TOPICS: [TopicSpec; 8] = [
    TopicSpec {
        topic: TOPIC_SENT,
        schema_name: "teleop.Message",
        schema: MESSAGE_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_RECEIVED,
        schema_name: "teleop.Message",
        schema: MESSAGE_SCHEMA,
    },
    topic_spec!(TOPIC_MODE,
        title: "teleop.ModeChange",
        properties: [
            t_us!(),
            r#""mode": {"type": "string", "description": "The mode now in force"}"#,
            r#""requested": {"type": ["string", "null"], "description": "The mode asked for, if another"}"#,
        ],
        required: ["t_us", "mode"],
    ),
    topic_spec!(TOPIC_SAFETY,
        title: "teleop.SafetyEvent",
        properties: [
            t_us!(),
            r#""kind": {"type": "string", "enum": ["watchdog", "estop", "limit", "link"]}"#,
            r#""state": {"type": "string", "description": "The new state, e.g. holding, latched, force"}"#,
            r#""detail": {"type": "string"}"#,
        ],
        required: ["t_us", "kind", "state", "detail"],
    ),
    topic_spec!(TOPIC_CLOCK,
        title: "teleop.ClockSample",
        properties: [
            t_us!(),
            r#""clock_offset_us": {"type": "integer", "description": "Peer clock minus this station's clock, µs"}"#,
            r#""rtt_us": {"type": "integer", "description": "Round-trip time, µs"}"#,
        ],
        required: ["t_us", "clock_offset_us", "rtt_us"],
    ),
    topic_spec!(TOPIC_RECORDER,
        title: "teleop.RecorderStats",
        properties: [
            t_us!(),
            r#""written": {"type": "integer", "description": "Messages written so far"}"#,
            r#""dropped": {"type": "integer", "description": "Entries dropped so far because the queue was full"}"#,
        ],
        required: ["t_us", "written", "dropped"],
    ),
    TopicSpec {
        topic: TOPIC_LOG,
        schema_name: "foxglove.Log",
        schema: FOXGLOVE_LOG_SCHEMA,
    },
    topic_spec!(TOPIC_CONTACT,
        title: "teleop.Contact",
        properties: [
            t_us!(),
            r#""in_contact": {"type": "boolean", "description": "In contact from now on (false: released)"}"#,
            r#""first": {"type": "boolean", "description": "The station's first contact"}"#,
            r#""x_mm": {"type": ["number", "null"], "description": "Tool penetration past the true surface, mm"}"#,
            r#""force_n": {"type": ["number", "null"], "description": "Measured force, N"}"#,
        ],
        required: ["t_us", "in_contact", "first", "x_mm", "force_n"],
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_topics_are_the_named_ones_with_json_schemas_titled_as_named() {
        let topics: Vec<_> = SHARED_TOPICS.iter().map(|t| t.topic).collect();
        assert_eq!(
            topics,
            [
                TOPIC_SENT,
                TOPIC_RECEIVED,
                TOPIC_MODE,
                TOPIC_SAFETY,
                TOPIC_CLOCK,
                TOPIC_RECORDER,
                TOPIC_LOG,
                TOPIC_CONTACT
            ]
        );
        for spec in SHARED_TOPICS {
            let schema: serde_json::Value = serde_json::from_str(spec.schema).expect("JSON");
            assert_eq!(schema["title"], spec.schema_name);
            assert_eq!(schema["type"], "object");
            // Typed: every schema names its properties (no bare `object`), and so does
            // every object inside it.
            assert!(schema["properties"]
                .as_object()
                .is_some_and(|p| !p.is_empty()));
            let mut stack = vec![&schema];
            while let Some(v) = stack.pop() {
                if v["type"] == "object" {
                    assert!(
                        v.get("properties").is_some(),
                        "{}: untyped object {v}",
                        spec.topic
                    );
                }
                match v {
                    serde_json::Value::Object(m) => stack.extend(m.values()),
                    serde_json::Value::Array(a) => stack.extend(a.iter()),
                    _ => {}
                }
            }
        }
    }
}

#[cfg(test)]
mod layout_tests {
    use super::*;
    use crate::{MasterSample, Sample, SlaveSample};

    /// Every topic path the shipped Foxglove layout (`docs/foxglove-layout.json`) plots or
    /// shows names a topic the recordings have and, where it names a field, a property of
    /// that topic's schema.
    #[test]
    fn the_foxglove_layout_shows_only_recorded_topics_and_fields() {
        let text = include_str!("../../docs/foxglove-layout.json");
        let layout: serde_json::Value = serde_json::from_str(text).expect("the layout is JSON");
        let specs: Vec<TopicSpec> = [MasterSample::TOPIC, SlaveSample::TOPIC]
            .into_iter()
            .chain(SHARED_TOPICS)
            .collect();
        let mut paths = Vec::new();
        for panel in layout["configById"].as_object().expect("panels").values() {
            for p in panel["paths"].as_array().into_iter().flatten() {
                paths.push(p["value"].as_str().expect("a path").to_string());
            }
            for key in ["topicPath", "topicToRender"] {
                if let Some(t) = panel[key].as_str() {
                    paths.push(t.to_string());
                }
            }
        }
        assert!(paths.len() >= 10, "{paths:?}");
        for path in paths {
            let (topic, field) = match path.split_once('.') {
                Some((t, f)) => (t, Some(f)),
                None => (path.as_str(), None),
            };
            let spec = specs
                .iter()
                .find(|s| s.topic == topic)
                .unwrap_or_else(|| panic!("{path}: no topic {topic}"));
            if let Some(field) = field {
                let schema: serde_json::Value = serde_json::from_str(spec.schema).unwrap();
                assert!(
                    schema["properties"].get(field).is_some(),
                    "{path}: {topic} has no field {field}"
                );
            }
        }
        // Every panel the mosaic places is configured.
        let mut stack = vec![&layout["layout"]];
        while let Some(node) = stack.pop() {
            match node {
                serde_json::Value::String(id) => {
                    assert!(
                        layout["configById"].get(id).is_some(),
                        "{id} not configured"
                    )
                }
                _ => stack.extend([&node["first"], &node["second"]]),
            }
        }
    }
}
