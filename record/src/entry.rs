//! What a station's loop hands to the recorder: an [`Entry`] — a loop [`Sample`], a message,
//! a mode change, a safety event or a clock sample.

use crate::TopicSpec;
use serde::Serialize;
use teleop_wire::Channel;

/// A safety event's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SafetyKind {
    /// The slave's command watchdog changed state.
    Watchdog,
    /// The e-stop latched or cleared.
    Estop,
    /// A limit held the target back (force, workspace, speed).
    Limit,
    /// The master's link went silent or was heard again (force fade).
    Link,
}

/// A `foxglove.Log` level (Foxglove's `foxglove.LogLevel`: the numbers are its values).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum LogLevel {
    /// 1.
    Debug = 1,
    /// 2: a mode change, a contact, a session that began, a latch that cleared.
    Info = 2,
    /// 3: a watchdog hold, a limit, a stale link, a session that ended.
    Warning = 3,
    /// 4: an e-stop, a lost link.
    Error = 4,
    /// 5.
    Fatal = 5,
}

impl Serialize for LogLevel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*self as u8)
    }
}

/// What the loop hands to the recorder. `S` is the station's loop sample.
#[derive(Debug, Clone)]
pub enum Entry<S> {
    /// One loop sample, on the station's sample topic.
    Sample(S),
    /// An envelope the station sent (`sent = true`) or received, as encoded bytes.
    Message {
        /// µs on the station clock.
        t_us: u64,
        /// Sent or received.
        sent: bool,
        /// Datagram or control stream.
        channel: Channel,
        /// The encoded envelope (decoded on the recorder thread).
        bytes: Vec<u8>,
    },
    /// The mode in force changed.
    Mode {
        /// µs on the station clock.
        t_us: u64,
        /// The mode now in force.
        mode: String,
        /// The mode requested, when it differs.
        requested: Option<String>,
    },
    /// A safety event.
    Safety {
        /// µs on the station clock.
        t_us: u64,
        /// What kind.
        kind: SafetyKind,
        /// The new state.
        state: String,
        /// Details for a reader.
        detail: String,
    },
    /// A line for Foxglove's Log panel ([`crate::TOPIC_LOG`]); its timestamp is `t_us` on
    /// the wall clock.
    Log {
        /// µs on the station clock.
        t_us: u64,
        /// How serious.
        level: LogLevel,
        /// What speaks: `<role>/<part>`, e.g. `slave/safety`.
        name: String,
        /// The line.
        message: String,
        /// The source file that logged it.
        file: &'static str,
        /// Its line.
        line: u32,
    },
    /// The station's contact detector changed state ([`crate::TOPIC_CONTACT`]).
    Contact {
        /// µs on the station clock.
        t_us: u64,
        /// In contact from now on.
        in_contact: bool,
        /// The station's first contact.
        first: bool,
        /// Penetration past the true surface, mm.
        x_mm: f64,
        /// Measured force, N.
        force_n: f64,
    },
    /// A clock sample from the heartbeats.
    Clock {
        /// µs on the station clock.
        t_us: u64,
        /// Peer clock − this station's clock, µs.
        clock_offset_us: i64,
        /// Round trip, µs.
        rtt_us: u64,
    },
}

/// Deserialises an `f64` that JSON may hold as `null` (serde_json writes NaN and the
/// infinities as `null`): `null` reads back as NaN. For `#[serde(deserialize_with = …)]` on
/// the sample types' float fields.
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// What every loop sample starts with: the tick's time and the station's device along the
/// tool axis (the master's stylus, raw; the slave's tool, as penetration past the true
/// surface).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Motion {
    /// The tick's deadline, µs on the station's clock.
    pub t_us: u64,
    /// Position, mm (master: the stylus, raw; slave: the tool's penetration, position − true
    /// surface).
    #[serde(deserialize_with = "f64_or_nan")]
    pub x_mm: f64,
    /// Velocity, mm/s.
    #[serde(deserialize_with = "f64_or_nan")]
    pub xdot_mm_s: f64,
}

/// A loop sample: it knows its time, and which station records it on which topic.
pub trait Sample: Serialize + Send + 'static {
    /// The role that records it: `master` or `slave` (the manifest's `role`).
    const ROLE: &'static str;
    /// Its topic and JSON Schema.
    const TOPIC: TopicSpec;

    /// µs on the station clock.
    fn t_us(&self) -> u64;
}

/// `impl Sample` for a sample struct with a `motion: Motion` field: `sample!(Type, "role", TOPIC)`.
macro_rules! sample {
    ($sample:ty, $role:literal, $topic:expr) => {
        impl $crate::entry::Sample for $sample {
            const ROLE: &'static str = $role;
            const TOPIC: $crate::topics::TopicSpec = $topic;

            fn t_us(&self) -> u64 {
                self.motion.t_us
            }
        }
    };
}
pub(crate) use sample;
