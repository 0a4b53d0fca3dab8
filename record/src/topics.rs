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

/// [`TOPIC_SENT`] and [`TOPIC_RECEIVED`] share it.
const MESSAGE_SCHEMA: &str = object_schema!(
    title: "teleop.Message",
    description: "One envelope sent or received on the teleop link.",
    properties: [
        r#""t_us": {"type": "integer", "description": "When it was sent or handled, µs on this station's clock"}"#,
        r#""channel": {"type": "string", "enum": ["datagram", "stream"]}"#,
        r#""seq": {"type": "integer", "description": "The sender's sequence number"}"#,
        r#""kind": {"type": "string", "description": "The message kind, e.g. PositionCommand"}"#,
        r#""envelope": {"type": "object", "description": "The envelope: version, seq, sent_us (sender's clock, µs), body"}"#,
    ],
    required: ["t_us", "channel", "seq", "kind", "envelope"],
);

/// The shared topics, in channel order after the station's sample topic.
pub(crate) const SHARED_TOPICS: [TopicSpec; 6] = [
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
            r#""kind": {"type": "string", "description": "watchdog, estop, limit or link"}"#,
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
                TOPIC_RECORDER
            ]
        );
        for spec in SHARED_TOPICS {
            let schema: serde_json::Value = serde_json::from_str(spec.schema).expect("JSON");
            assert_eq!(schema["title"], spec.schema_name);
            assert_eq!(schema["type"], "object");
        }
    }
}
