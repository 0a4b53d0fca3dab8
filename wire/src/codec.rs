//! The codec: envelopes to bytes and back. The only module that knows bincode, so that
//! replacing it (RUSTSEC-2025-0141, docs/ARCHITECTURE.md#transport) is a change to this file alone; the
//! golden-byte tests then show whether the wire format survived.
//!
//! # Wire format
//!
//! bincode 2 over serde, fixed-width little-endian integers: `u16`/`u64` as 2/8 bytes,
//! `f64` as its 8 IEEE-754 bytes, `bool` as one byte 0 or 1, `Option` as a one-byte tag
//! then the value, an enum as its `u32` variant index then the variant's fields, structs
//! and arrays as their fields in order, with no padding, lengths or field names. Every
//! message has a fixed size; the envelope header (version, seq, sent_us) is 18 bytes.

use crate::envelope::{Envelope, PROTOCOL_VERSION};
use crate::error::DecodeError;
use crate::validate::Validate;
use bincode::config::{self, Configuration, Fixint, Limit, LittleEndian};

/// The largest input [`decode`] reads, in bytes: longer input is refused unread. Every
/// envelope is far smaller (under 100 bytes) and fits in one QUIC datagram.
pub const MAX_ENCODED_LEN: usize = 1024;

/// bincode's configuration for the wire. The limit also bounds what bincode itself will
/// claim while decoding, should a variable-length field ever be added.
const WIRE: Configuration<LittleEndian, Fixint, Limit<MAX_ENCODED_LEN>> = config::standard()
    .with_fixed_int_encoding()
    .with_little_endian()
    .with_limit::<MAX_ENCODED_LEN>();

/// Encodes an envelope. Does not validate it: see [`Validate`] to check before sending.
pub fn encode(envelope: &Envelope) -> Vec<u8> {
    let mut buf = Vec::with_capacity(128);
    encode_into(envelope, &mut buf);
    buf
}

/// Appends the encoding of an envelope to `buf`, so a sender can reuse one allocation.
pub fn encode_into(envelope: &Envelope, buf: &mut Vec<u8>) {
    // Cannot fail: writing to a Vec does not fail, and every type in an envelope is plain
    // data that bincode's serde serializer supports (no maps or sequences of unknown length,
    // no custom serialize errors). The round-trip property tests cover every message kind.
    bincode::serde::encode_into_std_write(envelope, buf, WIRE)
        .expect("encoding an Envelope into a Vec is infallible");
}

/// Decodes and validates one envelope that fills `bytes` exactly.
///
/// In order: refuses input longer than [`MAX_ENCODED_LEN`]; reads the version and refuses
/// any other than [`PROTOCOL_VERSION`] before touching the body; decodes the envelope;
/// refuses trailing bytes; validates every value ([`Validate`]). So an `Ok` envelope is
/// safe to act on, and an `Err` names what was wrong.
pub fn decode(bytes: &[u8]) -> Result<Envelope, DecodeError> {
    let len = bytes.len();
    if len > MAX_ENCODED_LEN {
        return Err(DecodeError::Oversize {
            len,
            max: MAX_ENCODED_LEN,
        });
    }
    let (version, _): (u16, usize) =
        bincode::serde::decode_from_slice(bytes, WIRE).map_err(|e| from_bincode(e, len))?;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::UnsupportedVersion {
            got: version,
            expected: PROTOCOL_VERSION,
        });
    }
    let (envelope, used): (Envelope, usize) =
        bincode::serde::decode_from_slice(bytes, WIRE).map_err(|e| from_bincode(e, len))?;
    if used != len {
        return Err(DecodeError::TrailingBytes {
            used,
            extra: len - used,
        });
    }
    envelope.validate()?;
    Ok(envelope)
}

fn from_bincode(err: bincode::error::DecodeError, len: usize) -> DecodeError {
    use bincode::error::DecodeError as E;
    match err {
        E::UnexpectedEnd { .. } => DecodeError::Truncated { len },
        E::LimitExceeded => DecodeError::Oversize {
            len,
            max: MAX_ENCODED_LEN,
        },
        other => DecodeError::Malformed {
            detail: match other {
                E::UnexpectedVariant {
                    type_name, found, ..
                } => format!("{found} is not a variant of {type_name}"),
                E::InvalidBooleanValue(byte) => format!("{byte} is not a bool (0 or 1)"),
                E::OtherString(detail) => detail,
                E::Other(detail) => detail.to_owned(),
                other => format!("{other:?}"),
            },
        },
    }
}
