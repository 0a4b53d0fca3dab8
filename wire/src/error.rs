//! The crate's errors: why bytes did not decode, why a value was refused, why a mode name
//! did not parse. Each variant names what it found and what it expected.

use crate::bounds::Bounds;

/// Why [`decode`](crate::decode) refused its input. Every variant means: count it, log it,
/// drop it (docs/ARCHITECTURE.md#safety-in-one-place-each).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Longer than any envelope may be; refused before reading a byte of it.
    #[error("message of {len} bytes exceeds the limit of {max} bytes")]
    Oversize {
        /// Input length in bytes.
        len: usize,
        /// [`MAX_ENCODED_LEN`](crate::MAX_ENCODED_LEN).
        max: usize,
    },
    /// The input ends before the envelope does.
    #[error("message truncated: {len} bytes end before the envelope does")]
    Truncated {
        /// Input length in bytes.
        len: usize,
    },
    /// Another protocol version: the body is not read.
    #[error("unsupported protocol version {got}, expected {expected}")]
    UnsupportedVersion {
        /// The version in the envelope.
        got: u16,
        /// [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION).
        expected: u16,
    },
    /// Bytes that are not an envelope: an unknown message or enum variant, a bool that is
    /// neither 0 nor 1, and so on.
    #[error("malformed message: {detail}")]
    Malformed {
        /// What the codec objected to, for the log line.
        detail: String,
    },
    /// A whole envelope followed by more bytes.
    #[error("{extra} trailing bytes after a {used}-byte envelope")]
    TrailingBytes {
        /// Bytes the envelope took.
        used: usize,
        /// Bytes left over.
        extra: usize,
    },
    /// A well-formed envelope carrying a value that must not be applied.
    #[error("invalid message: {0}")]
    Invalid(#[from] ValidationError),
}

impl DecodeError {
    /// A short stable name for the kind of error, for metric labels: `oversize`,
    /// `truncated`, `version`, `malformed`, `trailing` or `invalid`.
    pub const fn label(&self) -> &'static str {
        match self {
            DecodeError::Oversize { .. } => "oversize",
            DecodeError::Truncated { .. } => "truncated",
            DecodeError::UnsupportedVersion { .. } => "version",
            DecodeError::Malformed { .. } => "malformed",
            DecodeError::TrailingBytes { .. } => "trailing",
            DecodeError::Invalid(_) => "invalid",
        }
    }
}

/// Why a message's values were refused. `field` is the path of the offending field, e.g.
/// `"PositionCommand.x_mm[2]"` or `"ParameterUpdate.params.Hc.n"`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// NaN or an infinity.
    #[error("{field} is {value}, expected a finite number in {expected}")]
    NotFinite {
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The accepted range.
        expected: Bounds,
    },
    /// A finite number outside its range.
    #[error("{field} = {value} is out of range, expected {expected}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The accepted range.
        expected: Bounds,
    },
    /// Two times, on one clock, in the impossible order.
    #[error("{earlier} = {earlier_us} µs is after {later} = {later_us} µs")]
    TimeOrder {
        /// The field that must not be later.
        earlier: &'static str,
        /// Its value, µs.
        earlier_us: u64,
        /// The field that must not be earlier.
        later: &'static str,
        /// Its value, µs.
        later_us: u64,
    },
    /// A [`Hello`](crate::Hello) whose version contradicts its envelope's.
    #[error("Hello.protocol_version is {hello}, but its envelope's version is {envelope}")]
    HelloVersionMismatch {
        /// `Hello.protocol_version`.
        hello: u16,
        /// `Envelope.version`.
        envelope: u16,
    },
}

impl ValidationError {
    /// The (first) field the error is about.
    pub const fn field(&self) -> &'static str {
        match self {
            ValidationError::NotFinite { field, .. }
            | ValidationError::OutOfRange { field, .. } => field,
            ValidationError::TimeOrder { earlier, .. } => earlier,
            ValidationError::HelloVersionMismatch { .. } => "Hello.protocol_version",
        }
    }
}

/// A mode name that is not one of `direct`, `spring`, `kv`, `hc`, `wave`, `auto`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mode '{got}', expected one of direct, spring, kv, hc, wave, auto")]
pub struct ParseModeError {
    /// The text that did not parse.
    pub got: String,
}
