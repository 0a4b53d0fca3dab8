//! The envelope every message travels in: version, sequence number, sender time.

use crate::message::Message;
use serde::{Deserialize, Serialize};

/// The protocol version this build speaks. Bump it on any change to the wire format (a
/// field, a variant, an order); the golden-byte tests fail until you do.
pub const PROTOCOL_VERSION: u16 = 3;

/// One message on the wire.
///
/// Encoded in field order: `version` first, so a receiver can reject another version before
/// it tries to read a body it may not understand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// Protocol version; [`PROTOCOL_VERSION`] for everything this build sends or accepts.
    pub version: u16,
    /// Sender's sequence number: one counter per sender and session, incremented for every
    /// envelope on either channel. Receivers drop real-time messages older than the newest
    /// they have seen.
    pub seq: u64,
    /// When the sender sent it, µs since the sender's session start (sender's clock).
    pub sent_us: u64,
    /// The message.
    pub body: Message,
}

impl Envelope {
    /// An envelope of the current [`PROTOCOL_VERSION`].
    pub const fn new(seq: u64, sent_us: u64, body: Message) -> Self {
        Envelope {
            version: PROTOCOL_VERSION,
            seq,
            sent_us,
            body,
        }
    }
}
