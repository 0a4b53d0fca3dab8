//! # teleop-wire — what travels between the stations
//!
//! One job: the wire messages (position commands downstream; parameters, forces and wave
//! variables upstream; control messages on a reliable stream), their envelope (version,
//! sequence number, sender timestamp), the one codec module (bincode 2, fixed-width
//! little-endian), validation of every received value, the sans-IO send/receive half both
//! cores use (`Wire`, the session half in `session`), and the external-device bridge's packet
//! format (`bridge`). Pure: no sockets, no clock, no async — the QUIC transport is `teleop-link`.
//!
//! - [`message`]: the messages, their fields and units ([`Message`]);
//! - [`mode`]: the feedback [`Mode`];
//! - [`safety`]: the e-stop [`Latches`] by origin and the slave's [`SafetyState`];
//! - [`envelope`]: the [`Envelope`] and [`PROTOCOL_VERSION`];
//! - [`codec`]: [`encode`] and [`decode`], the only code that knows the byte format;
//! - [`bounds`]: an interval of accepted values with its unit ([`Bounds`]);
//! - [`validate`]: the accepted ranges, as constants, and the [`Validate`] checks;
//! - [`session`]: a core's [`Session`] (id, wire, lifecycle) and its bounded [`EventQueue`];
//! - [`error`]: [`DecodeError`], [`ValidationError`], [`ParseModeError`].
//!
//! [`decode`] returns only validated envelopes: a NaN, an infinity, an out-of-range value,
//! another version or a malformed datagram comes back as a typed error that names the field,
//! the value and what was expected, so nothing invalid can reach an actuator.
//!
//! ```
//! use teleop_wire::{decode, encode, Envelope, ForceSample, Message};
//!
//! let sent = Envelope::new(7, 1_250, Message::ForceSample(ForceSample {
//!     force_n: 0.8,
//!     x_s_mm: 12.5,
//!     xdot_s_mm_s: -3.0,
//! }));
//! let bytes = encode(&sent);
//! assert_eq!(decode(&bytes), Ok(sent));
//! ```

#![warn(missing_docs)]

pub mod bounds;
pub mod bridge;
pub mod codec;
pub mod envelope;
pub mod error;
pub mod estimate;
pub mod estop;
pub mod message;
pub mod mode;
pub mod role;
pub mod safety;
pub mod sequence;
pub mod session;
pub mod session_core;
pub mod validate;
pub mod wire;

pub use bounds::Bounds;
pub use codec::{decode, encode, encode_into, MAX_ENCODED_LEN};
pub use envelope::{Envelope, PROTOCOL_VERSION};
pub use error::{DecodeError, ParseModeError, ValidationError};
pub use estimate::EstimateStatus;
pub use message::{
    Channel, ClockSample, ContactParams, EStop, EStopOrigin, EStopReason, ForceSample, Heartbeat,
    HeartbeatEcho, Hello, Message, ModeAck, ModeSwitch, ParameterUpdate, PositionCommand, Role,
    SessionId, WaveDirection, WaveVariable, TOOL_AXIS,
};
pub use mode::Mode;
pub use safety::{Alignment, Latches, SafetyState};
pub use sequence::{NewestWins, SeqCounter};
pub use session::{EventQueue, Session, SessionEvent, EVENTS_MAX};
pub use session_core::SessionCore;
pub use validate::Validate;
pub use wire::{Transmit, Wire, WireCounters};
