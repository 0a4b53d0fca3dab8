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

const MESSAGE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.Message",
  "description": "One envelope sent or received on the teleop link.",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "When it was sent or handled, µs on this station's clock"},
    "channel": {"type": "string", "enum": ["datagram", "stream"]},
    "seq": {"type": "integer", "description": "The sender's sequence number"},
    "kind": {"type": "string", "description": "The message kind, e.g. PositionCommand"},
    "envelope": {"type": "object", "description": "The envelope: version, seq, sent_us (sender's clock, µs), body"}
  },
  "required": ["t_us", "channel", "seq", "kind", "envelope"]
}"#;

const MODE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.ModeChange",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "mode": {"type": "string", "description": "The mode now in force"},
    "requested": {"type": ["string", "null"], "description": "The mode asked for, if another"}
  },
  "required": ["t_us", "mode"]
}"#;

const SAFETY_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.SafetyEvent",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "kind": {"type": "string", "description": "watchdog, estop, limit or link"},
    "state": {"type": "string", "description": "The new state, e.g. holding, latched, force"},
    "detail": {"type": "string"}
  },
  "required": ["t_us", "kind", "state", "detail"]
}"#;

const CLOCK_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.ClockSample",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "clock_offset_us": {"type": "integer", "description": "Peer clock minus this station's clock, µs"},
    "rtt_us": {"type": "integer", "description": "Round-trip time, µs"}
  },
  "required": ["t_us", "clock_offset_us", "rtt_us"]
}"#;

const RECORDER_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.RecorderStats",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "written": {"type": "integer", "description": "Messages written so far"},
    "dropped": {"type": "integer", "description": "Entries dropped so far because the queue was full"}
  },
  "required": ["t_us", "written", "dropped"]
}"#;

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
    TopicSpec {
        topic: TOPIC_MODE,
        schema_name: "teleop.ModeChange",
        schema: MODE_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_SAFETY,
        schema_name: "teleop.SafetyEvent",
        schema: SAFETY_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_CLOCK,
        schema_name: "teleop.ClockSample",
        schema: CLOCK_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_RECORDER,
        schema_name: "teleop.RecorderStats",
        schema: RECORDER_SCHEMA,
    },
];
