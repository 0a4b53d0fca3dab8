//! The external-device bridge's packet format: what a haptic-device driver or a robot
//! controller process exchanges with a station over UDP on localhost (docs/BRIDGE.md has the
//! byte layout, units and a Python version).
//!
//! One job: the four fixed-size, little-endian, versioned packets, their encoding, and a
//! decoder that refuses anything a station must not act on — wrong length, magic, version or
//! kind, non-zero reserved bytes, a NaN, an infinity or a value outside the configured
//! [`Limits`] — with a typed [`BridgeError`] naming the field, the value and what was
//! expected. Old and duplicate sequence numbers are refused by [`endpoint::Endpoint`], which
//! holds the state; the decoder itself is pure. [`station::StationLink`] is what both
//! stations put on top of it. What the device at the other end must do when its station
//! falls silent — zero the force, hold the robot, after [`silence::SILENCE_US`] (50 ms) — is
//! [`silence`], the one rule for every driver.
//!
//! | kind | code | direction | bytes | fields after the 24-byte header |
//! |---|---|---|---|---|
//! | [`Stylus`] | 1 | haptic device → master station | 40 | `x_mm`, `v_mm_s` |
//! | [`Force`] | 2 | master station → haptic device | 32 | `f_n` |
//! | [`RobotState`] | 3 | robot controller → slave station | 48 | `x_mm`, `v_mm_s`, `f_n` |
//! | [`Command`] | 4 | slave station → robot controller | 32 | `x_cmd_mm` |
//!
//! ```
//! use teleop_wire::bridge::{decode, encode, Kind, Limits, Packet, Payload, Stylus};
//!
//! let sent = Packet { seq: 7, t_us: 1_000, payload: Payload::Stylus(Stylus { x_mm: -4.5, v_mm_s: 2.0 }) };
//! let bytes = encode(&sent);
//! assert_eq!(bytes.len(), 40);
//! assert_eq!(decode(&bytes, Kind::Stylus, &Limits::WIRE), Ok(sent));
//! ```

pub mod silence;

use crate::error::ValidationError;
use crate::validate::{self, Bounds, FORCE_N, POSITION_MM, VELOCITY_MM_S};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The first four bytes of every packet: ASCII `TLBR` (TeLeop BRidge).
pub const MAGIC: [u8; 4] = *b"TLBR";

/// The packet format's version, byte 4. A decoder refuses any other.
pub const BRIDGE_VERSION: u8 = 1;

/// Bytes before the fields: magic (4), version (1), kind (1), reserved (2, zero), sequence
/// number (u64), sender timestamp in µs (u64).
pub const HEADER_LEN: usize = 24;

/// The longest packet (a [`RobotState`]), bytes. Anything longer is refused unread.
pub const MAX_PACKET_LEN: usize = 48;

/// Which packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// [`Stylus`]: the haptic device's reading, device → master station.
    Stylus,
    /// [`Force`]: the force to render, master station → device.
    Force,
    /// [`RobotState`]: the robot's state and force sensor, robot controller → slave station.
    RobotState,
    /// [`Command`]: the position target, slave station → robot controller.
    Command,
}

impl Kind {
    /// Every kind, in code order.
    pub const ALL: [Kind; 4] = [Kind::Stylus, Kind::Force, Kind::RobotState, Kind::Command];

    /// The kind byte (offset 5).
    pub const fn code(self) -> u8 {
        match self {
            Kind::Stylus => 1,
            Kind::Force => 2,
            Kind::RobotState => 3,
            Kind::Command => 4,
        }
    }

    /// The kind with this code, if any.
    pub const fn from_code(code: u8) -> Option<Kind> {
        match code {
            1 => Some(Kind::Stylus),
            2 => Some(Kind::Force),
            3 => Some(Kind::RobotState),
            4 => Some(Kind::Command),
            _ => None,
        }
    }

    /// The packet's size, bytes: the header and 8 bytes per `f64` field.
    pub const fn packet_len(self) -> usize {
        HEADER_LEN
            + 8 * match self {
                Kind::Stylus => 2,
                Kind::Force | Kind::Command => 1,
                Kind::RobotState => 3,
            }
    }

    /// The name used in docs and errors.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Stylus => "Stylus",
            Kind::Force => "Force",
            Kind::RobotState => "RobotState",
            Kind::Command => "Command",
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The haptic device's stylus along the tool axis (what `DeviceSample` needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stylus {
    /// Stylus position, mm (positive into the virtual tissue).
    pub x_mm: f64,
    /// Stylus velocity, mm/s.
    pub v_mm_s: f64,
}

/// The force the haptic device should render, N (positive pushes the stylus back out).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force {
    /// Force, N: saturated at the master's `force_max_n` and slew-limited; finite.
    pub f_n: f64,
}

/// The robot's tool along its axis and its force sensor (what `SlaveSample` needs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Tool position, mm (positive into the tissue).
    pub x_mm: f64,
    /// Tool velocity, mm/s.
    pub v_mm_s: f64,
    /// Measured contact force, N (compressive positive).
    pub f_n: f64,
}

/// The position target for the robot's position loop (the slave core's actuation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Target, mm: finite, inside the slave's workspace, speed- and force-limited.
    pub x_cmd_mm: f64,
}

/// A packet's fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Payload {
    /// Device → master station.
    Stylus(Stylus),
    /// Master station → device.
    Force(Force),
    /// Robot controller → slave station.
    RobotState(RobotState),
    /// Slave station → robot controller.
    Command(Command),
}

impl Payload {
    /// Which kind of packet carries it.
    pub const fn kind(&self) -> Kind {
        match self {
            Payload::Stylus(_) => Kind::Stylus,
            Payload::Force(_) => Kind::Force,
            Payload::RobotState(_) => Kind::RobotState,
            Payload::Command(_) => Kind::Command,
        }
    }

    /// The fields in wire order, with their names for errors.
    fn fields(&self) -> ([(&'static str, f64); 3], usize) {
        match *self {
            Payload::Stylus(s) => (
                [
                    ("Stylus.x_mm", s.x_mm),
                    ("Stylus.v_mm_s", s.v_mm_s),
                    ("", 0.0),
                ],
                2,
            ),
            Payload::Force(f) => ([("Force.f_n", f.f_n), ("", 0.0), ("", 0.0)], 1),
            Payload::RobotState(r) => (
                [
                    ("RobotState.x_mm", r.x_mm),
                    ("RobotState.v_mm_s", r.v_mm_s),
                    ("RobotState.f_n", r.f_n),
                ],
                3,
            ),
            Payload::Command(c) => ([("Command.x_cmd_mm", c.x_cmd_mm), ("", 0.0), ("", 0.0)], 1),
        }
    }
}

/// One packet: header fields and payload.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Packet {
    /// The sender's sequence number, +1 per packet sent (the receiver refuses old and
    /// duplicate ones).
    pub seq: u64,
    /// The sender's timestamp, µs on its own clock (informational: the clocks of the two
    /// processes are not synchronised).
    pub t_us: u64,
    /// The fields.
    pub payload: Payload,
}

/// The accepted ranges of received values (a station builds them from its `[devices.udp]`
/// section). Which apply depends on the kind: positions (`x_mm`, `x_cmd_mm`), velocities
/// (`v_mm_s`) and forces (`f_n`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Positions, mm.
    pub x_mm: Bounds,
    /// Velocities, mm/s.
    pub v_mm_s: Bounds,
    /// Forces, N.
    pub f_n: Bounds,
}

impl Limits {
    /// The main protocol's sanity walls ([`POSITION_MM`], [`VELOCITY_MM_S`], [`FORCE_N`]).
    pub const WIRE: Limits = Limits {
        x_mm: POSITION_MM,
        v_mm_s: VELOCITY_MM_S,
        f_n: FORCE_N,
    };

    fn for_field(&self, field: &str) -> Bounds {
        if field.ends_with("_n") {
            self.f_n
        } else if field.ends_with("_mm_s") {
            self.v_mm_s
        } else {
            self.x_mm
        }
    }
}

/// Why a packet was refused, one counter each (see [`ReasonCounts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reason {
    /// Longer than the packet (or than any packet).
    Oversize,
    /// Shorter than the packet (or than the header).
    Truncated,
    /// Not starting with [`MAGIC`].
    Magic,
    /// Another [`BRIDGE_VERSION`].
    Version,
    /// An unknown kind byte, or a kind the receiver does not take.
    Kind,
    /// Non-zero reserved bytes.
    Reserved,
    /// A NaN or an infinity.
    NonFinite,
    /// A finite value outside its [`Limits`].
    OutOfRange,
    /// A sequence number not after the newest accepted one (old or duplicate).
    Stale,
}

impl Reason {
    /// Every reason.
    pub const ALL: [Reason; 9] = [
        Reason::Oversize,
        Reason::Truncated,
        Reason::Magic,
        Reason::Version,
        Reason::Kind,
        Reason::Reserved,
        Reason::NonFinite,
        Reason::OutOfRange,
        Reason::Stale,
    ];

    /// A short stable name, for log fields and metric labels.
    pub const fn name(self) -> &'static str {
        match self {
            Reason::Oversize => "oversize",
            Reason::Truncated => "truncated",
            Reason::Magic => "magic",
            Reason::Version => "version",
            Reason::Kind => "kind",
            Reason::Reserved => "reserved",
            Reason::NonFinite => "non_finite",
            Reason::OutOfRange => "out_of_range",
            Reason::Stale => "stale",
        }
    }
}

/// Refused packets, by [`Reason`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ReasonCounts {
    /// [`Reason::Oversize`].
    pub oversize: u64,
    /// [`Reason::Truncated`].
    pub truncated: u64,
    /// [`Reason::Magic`].
    pub magic: u64,
    /// [`Reason::Version`].
    pub version: u64,
    /// [`Reason::Kind`].
    pub kind: u64,
    /// [`Reason::Reserved`].
    pub reserved: u64,
    /// [`Reason::NonFinite`].
    pub non_finite: u64,
    /// [`Reason::OutOfRange`].
    pub out_of_range: u64,
    /// [`Reason::Stale`].
    pub stale: u64,
}

impl ReasonCounts {
    /// The counter of `reason`.
    pub fn get(&self, reason: Reason) -> u64 {
        *self.slot(reason)
    }

    /// Adds one to the counter of `reason`.
    pub fn bump(&mut self, reason: Reason) {
        *self.slot_mut(reason) += 1;
    }

    /// The sum over all reasons.
    pub fn total(&self) -> u64 {
        Reason::ALL.iter().map(|&r| self.get(r)).sum()
    }

    fn slot(&self, reason: Reason) -> &u64 {
        match reason {
            Reason::Oversize => &self.oversize,
            Reason::Truncated => &self.truncated,
            Reason::Magic => &self.magic,
            Reason::Version => &self.version,
            Reason::Kind => &self.kind,
            Reason::Reserved => &self.reserved,
            Reason::NonFinite => &self.non_finite,
            Reason::OutOfRange => &self.out_of_range,
            Reason::Stale => &self.stale,
        }
    }

    fn slot_mut(&mut self, reason: Reason) -> &mut u64 {
        match reason {
            Reason::Oversize => &mut self.oversize,
            Reason::Truncated => &mut self.truncated,
            Reason::Magic => &mut self.magic,
            Reason::Version => &mut self.version,
            Reason::Kind => &mut self.kind,
            Reason::Reserved => &mut self.reserved,
            Reason::NonFinite => &mut self.non_finite,
            Reason::OutOfRange => &mut self.out_of_range,
            Reason::Stale => &mut self.stale,
        }
    }
}

/// Why a bridge packet was refused. Every variant means: count it, log it (rate-limited),
/// drop it — the station then behaves as if no packet had arrived.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BridgeError {
    /// Longer than any bridge packet; refused unread.
    #[error("packet of {len} bytes exceeds {max} bytes, the largest bridge packet")]
    Oversize {
        /// Bytes received.
        len: usize,
        /// [`MAX_PACKET_LEN`].
        max: usize,
    },
    /// Shorter than the header.
    #[error("packet of {len} bytes is shorter than the {HEADER_LEN}-byte header")]
    Truncated {
        /// Bytes received.
        len: usize,
    },
    /// A known kind, of the wrong size.
    #[error("{kind} packet of {len} bytes, expected exactly {expected} bytes")]
    WrongLength {
        /// The kind byte's kind.
        kind: Kind,
        /// Bytes received.
        len: usize,
        /// [`Kind::packet_len`].
        expected: usize,
    },
    /// The first four bytes are not [`MAGIC`].
    #[error("magic is {}, expected \"TLBR\"", show_magic(got))]
    BadMagic {
        /// The bytes found.
        got: [u8; 4],
    },
    /// Another format version: the rest is not read.
    #[error("bridge version {got}, expected {expected}")]
    UnsupportedVersion {
        /// Byte 4.
        got: u8,
        /// [`BRIDGE_VERSION`].
        expected: u8,
    },
    /// A kind byte that is no packet kind.
    #[error("kind byte {got} is not a packet kind, expected {expected} ({})", expected.code())]
    UnknownKind {
        /// Byte 5.
        got: u8,
        /// The kind the receiver takes.
        expected: Kind,
    },
    /// A packet kind this receiver does not take (e.g. a `Force` sent to a station).
    #[error("a {got} packet, expected {expected}")]
    UnexpectedKind {
        /// The packet's kind.
        got: Kind,
        /// The kind the receiver takes.
        expected: Kind,
    },
    /// Reserved bytes 6–7 are not zero.
    #[error("reserved bytes 6-7 are {value:#06x}, expected 0")]
    Reserved {
        /// Their value, little-endian.
        value: u16,
    },
    /// A NaN, an infinity or a finite value outside its limits (`Kind.field`, the value and
    /// the accepted range), as the envelope validation words it.
    #[error(transparent)]
    Value(#[from] ValidationError),
    /// A sequence number not after the newest accepted one.
    #[error("sequence number {seq} is not after the newest accepted, {newest} (old or duplicate)")]
    StaleSequence {
        /// The packet's sequence number.
        seq: u64,
        /// The newest accepted so far.
        newest: u64,
    },
}

fn show_magic(got: &[u8; 4]) -> String {
    format!("\"{}\"", got.escape_ascii())
}

impl BridgeError {
    /// The counter this error goes to.
    pub const fn reason(&self) -> Reason {
        match self {
            BridgeError::Oversize { .. } => Reason::Oversize,
            BridgeError::Truncated { .. } => Reason::Truncated,
            BridgeError::WrongLength { len, expected, .. } => {
                if *len < *expected {
                    Reason::Truncated
                } else {
                    Reason::Oversize
                }
            }
            BridgeError::BadMagic { .. } => Reason::Magic,
            BridgeError::UnsupportedVersion { .. } => Reason::Version,
            BridgeError::UnknownKind { .. } | BridgeError::UnexpectedKind { .. } => Reason::Kind,
            BridgeError::Reserved { .. } => Reason::Reserved,
            BridgeError::Value(ValidationError::NotFinite { .. }) => Reason::NonFinite,
            BridgeError::Value(_) => Reason::OutOfRange,
            BridgeError::StaleSequence { .. } => Reason::Stale,
        }
    }
}

/// Encodes a packet (no validation: a sender's values are its own business).
pub fn encode(packet: &Packet) -> Vec<u8> {
    let mut buf = Vec::with_capacity(MAX_PACKET_LEN);
    encode_into(packet, &mut buf);
    buf
}

/// Encodes a packet into `buf`, replacing its contents, so a sender can reuse one buffer.
pub fn encode_into(packet: &Packet, buf: &mut Vec<u8>) {
    buf.clear();
    buf.extend_from_slice(&MAGIC);
    buf.push(BRIDGE_VERSION);
    buf.push(packet.payload.kind().code());
    buf.extend_from_slice(&[0, 0]);
    buf.extend_from_slice(&packet.seq.to_le_bytes());
    buf.extend_from_slice(&packet.t_us.to_le_bytes());
    let (fields, n) = packet.payload.fields();
    for (_, v) in &fields[..n] {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(buf.len(), packet.payload.kind().packet_len());
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}

fn f64_at(bytes: &[u8], at: usize) -> f64 {
    f64::from_bits(u64_at(bytes, at))
}

/// Decodes one packet of kind `expected` that fills `bytes` exactly, checking every value
/// against `limits`.
///
/// In order: the length against [`MAX_PACKET_LEN`] and [`HEADER_LEN`], the magic, the
/// version, the kind byte, the length against the kind's, the reserved bytes, then each field
/// in wire order (finite, then in range). The first failure is returned. An `Ok` packet
/// holds only finite values inside `limits`.
pub fn decode(bytes: &[u8], expected: Kind, limits: &Limits) -> Result<Packet, BridgeError> {
    let len = bytes.len();
    if len > MAX_PACKET_LEN {
        return Err(BridgeError::Oversize {
            len,
            max: MAX_PACKET_LEN,
        });
    }
    if len < HEADER_LEN {
        return Err(BridgeError::Truncated { len });
    }
    let magic = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if magic != MAGIC {
        return Err(BridgeError::BadMagic { got: magic });
    }
    if bytes[4] != BRIDGE_VERSION {
        return Err(BridgeError::UnsupportedVersion {
            got: bytes[4],
            expected: BRIDGE_VERSION,
        });
    }
    let kind = Kind::from_code(bytes[5]).ok_or(BridgeError::UnknownKind {
        got: bytes[5],
        expected,
    })?;
    if kind != expected {
        return Err(BridgeError::UnexpectedKind {
            got: kind,
            expected,
        });
    }
    if len != kind.packet_len() {
        return Err(BridgeError::WrongLength {
            kind,
            len,
            expected: kind.packet_len(),
        });
    }
    let reserved = u16::from_le_bytes([bytes[6], bytes[7]]);
    if reserved != 0 {
        return Err(BridgeError::Reserved { value: reserved });
    }
    let seq = u64_at(bytes, 8);
    let t_us = u64_at(bytes, 16);
    let mut v = [0.0; 3];
    for (i, slot) in v.iter_mut().enumerate().take((len - HEADER_LEN) / 8) {
        *slot = f64_at(bytes, HEADER_LEN + 8 * i);
    }
    let payload = match kind {
        Kind::Stylus => Payload::Stylus(Stylus {
            x_mm: v[0],
            v_mm_s: v[1],
        }),
        Kind::Force => Payload::Force(Force { f_n: v[0] }),
        Kind::RobotState => Payload::RobotState(RobotState {
            x_mm: v[0],
            v_mm_s: v[1],
            f_n: v[2],
        }),
        Kind::Command => Payload::Command(Command { x_cmd_mm: v[0] }),
    };
    check(&payload, limits)?;
    Ok(Packet { seq, t_us, payload })
}

/// Checks every field of `payload`: finite and inside `limits`.
pub fn check(payload: &Payload, limits: &Limits) -> Result<(), BridgeError> {
    let (fields, n) = payload.fields();
    for &(field, value) in &fields[..n] {
        validate::check(field, value, limits.for_field(field))?;
    }
    Ok(())
}

/// Which device a station drives: `[devices] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// The `sim` crate's simulated devices.
    #[default]
    Sim,
    /// An external device process over this bridge.
    Udp,
}

impl fmt::Display for DeviceKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DeviceKind::Sim => "sim",
            DeviceKind::Udp => "udp",
        })
    }
}

impl std::str::FromStr for DeviceKind {
    type Err = String;
    /// `sim` or `udp`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sim" => Ok(DeviceKind::Sim),
            "udp" => Ok(DeviceKind::Udp),
            other => Err(format!(
                "unknown device kind '{other}', expected sim or udp"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn stylus(seq: u64, x_mm: f64, v_mm_s: f64) -> Packet {
        Packet {
            seq,
            t_us: 5,
            payload: Payload::Stylus(Stylus { x_mm, v_mm_s }),
        }
    }

    fn limits() -> Limits {
        Limits {
            x_mm: Bounds::closed(-60.0, 60.0, "mm"),
            v_mm_s: Bounds::symmetric(1000.0, "mm/s"),
            f_n: Bounds::symmetric(100.0, "N"),
        }
    }

    #[test]
    fn golden_bytes_match_the_documented_layout() {
        let p = Packet {
            seq: 0x0102,
            t_us: 0x0A0B,
            payload: Payload::Command(Command { x_cmd_mm: 1.5 }),
        };
        let b = encode(&p);
        let mut want = b"TLBR".to_vec();
        want.extend_from_slice(&[1, 4, 0, 0]);
        want.extend_from_slice(&[2, 1, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&[0x0B, 0x0A, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&1.5f64.to_le_bytes());
        assert_eq!(b, want);
        for k in Kind::ALL {
            assert_eq!(Kind::from_code(k.code()), Some(k));
        }
        assert_eq!(
            Kind::ALL.map(Kind::packet_len),
            [40, 32, 48, 32],
            "docs/BRIDGE.md sizes"
        );
        assert_eq!(
            Kind::ALL.map(Kind::packet_len).into_iter().max(),
            Some(MAX_PACKET_LEN)
        );
    }

    #[test]
    fn every_kind_round_trips() {
        let l = limits();
        for payload in [
            Payload::Stylus(Stylus {
                x_mm: -4.25,
                v_mm_s: 12.0,
            }),
            Payload::Force(Force { f_n: 2.9 }),
            Payload::RobotState(RobotState {
                x_mm: 6.0,
                v_mm_s: -1.0,
                f_n: 3.3,
            }),
            Payload::Command(Command { x_cmd_mm: -5.0 }),
        ] {
            let p = Packet {
                seq: u64::MAX,
                t_us: 123_456_789,
                payload,
            };
            let b = encode(&p);
            assert_eq!(b.len(), payload.kind().packet_len());
            assert_eq!(decode(&b, payload.kind(), &l), Ok(p));
        }
    }

    #[test]
    fn each_malformed_class_gets_its_error() {
        let l = limits();
        let good = encode(&stylus(3, 1.0, 2.0));
        let d = |b: &[u8]| decode(b, Kind::Stylus, &l).unwrap_err();

        let e = d(&[0u8; 49]);
        assert_eq!(e, BridgeError::Oversize { len: 49, max: 48 });
        assert_eq!(e.reason(), Reason::Oversize);
        assert_eq!(d(&good[..10]), BridgeError::Truncated { len: 10 });
        assert_eq!(d(&[]), BridgeError::Truncated { len: 0 });
        let e = d(&good[..39]);
        assert_eq!(
            e,
            BridgeError::WrongLength {
                kind: Kind::Stylus,
                len: 39,
                expected: 40
            }
        );
        assert_eq!(e.reason(), Reason::Truncated);
        let mut long = good.clone();
        long.push(0);
        assert_eq!(d(&long).reason(), Reason::Oversize);
        assert!(d(&long).to_string().contains("expected exactly 40 bytes"));

        let mut b = good.clone();
        b[0] = b'X';
        let e = d(&b);
        assert_eq!(e, BridgeError::BadMagic { got: *b"XLBR" });
        assert_eq!(e.to_string(), "magic is \"XLBR\", expected \"TLBR\"");

        let mut b = good.clone();
        b[4] = 2;
        assert_eq!(
            d(&b),
            BridgeError::UnsupportedVersion {
                got: 2,
                expected: 1
            }
        );
        let mut b = good.clone();
        b[5] = 9;
        assert_eq!(d(&b).reason(), Reason::Kind);
        assert!(d(&b).to_string().contains("kind byte 9"), "{}", d(&b));
        let force = encode(&Packet {
            seq: 1,
            t_us: 0,
            payload: Payload::Force(Force { f_n: 1.0 }),
        });
        assert_eq!(
            d(&force),
            BridgeError::UnexpectedKind {
                got: Kind::Force,
                expected: Kind::Stylus
            }
        );
        let mut b = good.clone();
        b[7] = 0x80;
        assert_eq!(d(&b), BridgeError::Reserved { value: 0x8000 });

        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = d(&encode(&stylus(1, 0.0, bad)));
            assert_eq!(e.reason(), Reason::NonFinite);
            assert!(e.to_string().starts_with("Stylus.v_mm_s is"), "{e}");
        }
        let e = d(&encode(&stylus(1, 60.5, 0.0)));
        assert_eq!(
            e.to_string(),
            "Stylus.x_mm = 60.5 is out of range, expected [-60, 60] mm"
        );
        assert_eq!(e.reason(), Reason::OutOfRange);
        // Limits are inclusive at the configured ends.
        assert!(decode(&encode(&stylus(1, 60.0, -1000.0)), Kind::Stylus, &l).is_ok());
        let rs = encode(&Packet {
            seq: 1,
            t_us: 0,
            payload: Payload::RobotState(RobotState {
                x_mm: 0.0,
                v_mm_s: 0.0,
                f_n: 150.0,
            }),
        });
        let e = decode(&rs, Kind::RobotState, &l).unwrap_err();
        assert!(e.to_string().starts_with("RobotState.f_n = 150"), "{e}");
    }

    #[test]
    fn every_reason_has_a_distinct_name_and_counter() {
        let mut c = ReasonCounts::default();
        for (i, r) in Reason::ALL.into_iter().enumerate() {
            for _ in 0..=i {
                c.bump(r);
            }
        }
        for (i, r) in Reason::ALL.into_iter().enumerate() {
            assert_eq!(c.get(r), i as u64 + 1, "{}", r.name());
        }
        assert_eq!(c.total(), (1..=9).sum::<u64>());
        let mut names: Vec<_> = Reason::ALL.iter().map(|r| r.name()).collect();
        names.dedup();
        assert_eq!(names.len(), 9);
        assert_eq!("udp".parse::<DeviceKind>(), Ok(DeviceKind::Udp));
        assert!("usb"
            .parse::<DeviceKind>()
            .unwrap_err()
            .contains("sim or udp"));
    }

    proptest! {
        #[test]
        fn spoiled_valid_packets_never_panic_nor_yield_a_bad_value(
            kind in 0usize..4,
            seq in any::<u64>(),
            spoil in proptest::collection::vec((0usize..48, any::<u8>()), 1..6),
            cut in 0usize..120,
        ) {
            let kind = Kind::ALL[kind];
            let payload = match kind {
                Kind::Stylus => Payload::Stylus(Stylus { x_mm: 1.0, v_mm_s: -2.0 }),
                Kind::Force => Payload::Force(Force { f_n: 0.5 }),
                Kind::RobotState => Payload::RobotState(RobotState { x_mm: 3.0, v_mm_s: 0.0, f_n: 1.0 }),
                Kind::Command => Payload::Command(Command { x_cmd_mm: -4.0 }),
            };
            let mut b = encode(&Packet { seq, t_us: 9, payload });
            for (at, byte) in spoil {
                if at < b.len() {
                    b[at] = byte;
                }
            }
            if cut < 60 {
                b.resize(cut, 0x7f); // half the cases: another length
            }
            let l = limits();
            if let Ok(p) = decode(&b, kind, &l) {
                prop_assert_eq!(b.len(), kind.packet_len());
                prop_assert!(check(&p.payload, &l).is_ok());
                let (fields, n) = p.payload.fields();
                prop_assert!(fields[..n].iter().all(|(_, v)| v.is_finite()));
            }
        }

        #[test]
        fn random_bytes_never_panic_nor_yield_a_bad_value(
            bytes in proptest::collection::vec(any::<u8>(), 0..80),
            kind in 0usize..4,
        ) {
            let kind = Kind::ALL[kind];
            if let Ok(p) = decode(&bytes, kind, &limits()) {
                prop_assert_eq!(p.payload.kind(), kind);
                prop_assert!(check(&p.payload, &limits()).is_ok());
                let (fields, n) = p.payload.fields();
                prop_assert!(fields[..n].iter().all(|(_, v)| v.is_finite()));
            }
        }

        #[test]
        fn valid_headers_with_random_fields_are_checked(
            seq in any::<u64>(),
            raw in proptest::collection::vec(any::<u64>(), 3),
        ) {
            // Random bit patterns: NaNs, infinities, subnormals, huge values.
            let [a, b, c] = [raw[0], raw[1], raw[2]].map(f64::from_bits);
            let p = Packet { seq, t_us: 0, payload: Payload::RobotState(RobotState { x_mm: a, v_mm_s: b, f_n: c }) };
            let l = limits();
            match decode(&encode(&p), Kind::RobotState, &l) {
                Ok(got) => {
                    prop_assert_eq!(got, p);
                    prop_assert!(l.x_mm.contains(a) && l.v_mm_s.contains(b) && l.f_n.contains(c));
                }
                Err(e) => {
                    prop_assert!(matches!(e.reason(), Reason::NonFinite | Reason::OutOfRange));
                    prop_assert!(!(l.x_mm.contains(a) && l.v_mm_s.contains(b) && l.f_n.contains(c)));
                }
            }
        }

        #[test]
        fn in_range_values_round_trip(
            seq in any::<u64>(), t_us in any::<u64>(),
            x in -60.0f64..=60.0, v in -1000.0f64..=1000.0,
        ) {
            let p = stylus(seq, x, v);
            let p = Packet { t_us, ..p };
            prop_assert_eq!(decode(&encode(&p), Kind::Stylus, &limits()), Ok(p));
        }
    }
}
