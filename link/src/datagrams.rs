//! The real-time channel: QUIC DATAGRAMs, latest wins (docs/ARCHITECTURE.md#transport).
//!
//! # Sending: a small send buffer
//!
//! quinn queues datagrams until congestion control and pacing let them out, and when its
//! queue is full `send_datagram` drops the **oldest** queued one (docs/ARCHITECTURE.md#known-pitfalls). A large
//! buffer (quinn's default is 1 MiB, thousands of our datagrams) would let stale commands
//! pile up and leave late; a small one means that when the path cannot keep up, old commands
//! are the ones that go. The link sizes the buffer in *slots* of [`DATAGRAM_SLOT_BYTES`]:
//! quinn counts each queued datagram as its payload plus [`QUINN_DATAGRAM_OVERHEAD`] bytes of
//! bookkeeping, so a slot holds one datagram of up to [`MAX_REALTIME_ENVELOPE_LEN`] bytes
//! (and smaller ones pack a little more densely).
//!
//! # Receiving: newest wins
//!
//! [`DatagramFilter`] decodes and validates each datagram (the codec's [`decode`]), refuses
//! control messages that arrive as datagrams (they belong on the stream), and drops any
//! envelope not newer than the newest of its kind ([`NewestWins`]): late, duplicated and
//! replayed datagrams. What it returns is safe to act on.

use crate::counters::bump;
use std::net::SocketAddr;
use std::sync::atomic::AtomicU64;
use teleop_wire::codec::decode;
use teleop_wire::envelope::Envelope;
use teleop_wire::error::DecodeError;
use teleop_wire::message::Channel;
use teleop_wire::sequence::NewestWins;
use tracing::warn;

/// An upper bound on the encoded size of every real-time envelope, bytes. The largest today
/// is a Hunt-Crossley `ParameterUpdate` at 91 bytes; a unit test keeps this bound honest.
pub const MAX_REALTIME_ENVELOPE_LEN: usize = 128;

/// quinn's per-datagram bookkeeping in its buffers, bytes (`size_of` of its `Datagram`, a
/// `Bytes` handle, on 64-bit targets).
pub const QUINN_DATAGRAM_OVERHEAD: usize = 32;

/// One slot of the datagram buffers, bytes.
pub const DATAGRAM_SLOT_BYTES: usize = MAX_REALTIME_ENVELOPE_LEN + QUINN_DATAGRAM_OVERHEAD;

/// The buffer size, bytes, that holds `slots` real-time datagrams (at least one).
pub const fn buffer_bytes(slots: usize) -> usize {
    if slots == 0 {
        DATAGRAM_SLOT_BYTES
    } else {
        slots * DATAGRAM_SLOT_BYTES
    }
}

/// Why a received datagram was not delivered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatagramRejection {
    /// It did not decode, or a value failed validation: counted as invalid and logged.
    #[error("invalid datagram: {0}")]
    Invalid(#[from] DecodeError),
    /// A control message (it belongs on the stream): counted as invalid.
    #[error("{kind} arrived as a datagram; control messages belong on the control stream")]
    WrongChannel {
        /// The message kind.
        kind: &'static str,
    },
    /// Not newer than the newest of its kind already delivered: counted as stale, not logged
    /// (late and duplicated datagrams are normal on a real path).
    #[error("stale {kind} seq {seq}")]
    Stale {
        /// The message kind.
        kind: &'static str,
        /// Its sequence number.
        seq: u64,
    },
}

/// Decode, validate, newest-wins: the receiving half of the datagram channel, sans-IO.
#[derive(Debug, Clone, Default)]
pub struct DatagramFilter {
    newest: NewestWins,
}

impl DatagramFilter {
    /// A filter that has seen nothing.
    pub fn new() -> Self {
        DatagramFilter::default()
    }

    /// The envelope in `bytes` if it is valid, a real-time message, and newer than every
    /// delivered envelope of its kind.
    pub fn accept(&mut self, bytes: &[u8]) -> Result<Envelope, DatagramRejection> {
        let envelope = decode(bytes)?;
        if envelope.body.channel() != Channel::Datagram {
            return Err(DatagramRejection::WrongChannel {
                kind: envelope.body.name(),
            });
        }
        if !self.newest.accept(&envelope) {
            return Err(DatagramRejection::Stale {
                kind: envelope.body.name(),
                seq: envelope.seq,
            });
        }
        Ok(envelope)
    }

    /// The newest delivered sequence number of any kind.
    pub fn newest(&self) -> Option<u64> {
        self.newest.newest()
    }
}

/// Whether the `count`-th occurrence of a noisy event should be logged: the 1st, 2nd, 4th,
/// 8th, …, so a flood of bad datagrams (1 kHz from a broken peer) costs a few log lines, not a
/// thousand a second, while the counters keep the exact number.
pub(crate) const fn log_this_one(count: u64) -> bool {
    count.is_power_of_two()
}

/// Where a receiver counts the filter's verdicts.
pub(crate) struct ReceiveCounters<'a> {
    pub received: &'a AtomicU64,
    pub stale: &'a AtomicU64,
    pub invalid: &'a AtomicU64,
}

impl ReceiveCounters<'_> {
    /// Counts `verdict` on the datagram of `len` bytes from `peer` (an invalid one is also
    /// logged, throttled) and gives the envelope if it was accepted.
    pub(crate) fn tally(
        &self,
        verdict: Result<Envelope, DatagramRejection>,
        peer: SocketAddr,
        len: usize,
    ) -> Option<Envelope> {
        match verdict {
            Ok(envelope) => {
                bump(self.received);
                Some(envelope)
            }
            Err(DatagramRejection::Stale { .. }) => {
                bump(self.stale);
                None
            }
            Err(rejection) => {
                let count = bump(self.invalid);
                if log_this_one(count) {
                    warn!(
                        %peer,
                        len,
                        invalid_so_far = count,
                        "dropped datagram: {rejection}"
                    );
                }
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_wire::codec::encode;
    use teleop_wire::message::{
        ContactParams, ForceSample, Message, ParameterUpdate, PositionCommand, WaveDirection,
        WaveVariable,
    };

    fn command(seq: u64) -> Envelope {
        Envelope::new(
            seq,
            seq * 1000,
            Message::PositionCommand(PositionCommand {
                x_mm: [1.0, 2.0, 3.0],
                xdot_mm_s: [0.0; 3],
                model_version: None,
            }),
        )
    }

    #[test]
    fn every_realtime_envelope_fits_a_slot() {
        let bodies = [
            command(0).body,
            Message::ParameterUpdate(ParameterUpdate {
                params: ContactParams::Hc {
                    k: 1.0,
                    b: 0.1,
                    n: 1.5,
                },
                surface_mm: 0.0,
                lambda: 0.99,
                e_est_n: 0.0,
                confidence: 1.0,
                valid: true,
                sample_us: 0,
            }),
            Message::ForceSample(ForceSample {
                force_n: 0.0,
                x_s_mm: 0.0,
                xdot_s_mm_s: 0.0,
            }),
            Message::WaveVariable(WaveVariable {
                direction: WaveDirection::U,
                value: 0.0,
                integral: 0.0,
                x_mm: 0.0,
                b_n_s_mm: 1.0,
            }),
        ];
        for body in bodies {
            assert_eq!(body.channel(), Channel::Datagram);
            let len = encode(&Envelope::new(u64::MAX, u64::MAX, body)).len();
            assert!(len <= MAX_REALTIME_ENVELOPE_LEN, "{}: {len}", body.name());
        }
    }

    #[test]
    fn stale_duplicated_invalid_and_misrouted_datagrams_are_rejected() {
        let mut f = DatagramFilter::new();
        assert_eq!(f.accept(&encode(&command(2))), Ok(command(2)));
        assert!(matches!(
            f.accept(&encode(&command(2))),
            Err(DatagramRejection::Stale { seq: 2, .. })
        ));
        assert!(matches!(
            f.accept(&encode(&command(1))),
            Err(DatagramRejection::Stale { seq: 1, .. })
        ));
        assert_eq!(f.accept(&encode(&command(3))), Ok(command(3)));
        let mut nan = command(4);
        if let Message::PositionCommand(pc) = &mut nan.body {
            pc.x_mm[0] = f64::NAN;
        }
        assert!(matches!(
            f.accept(&encode(&nan)),
            Err(DatagramRejection::Invalid(_))
        ));
        assert!(matches!(
            f.accept(&[1, 2, 3]),
            Err(DatagramRejection::Invalid(_))
        ));
        assert!(matches!(
            f.accept(&encode(&Envelope::new(9, 0, Message::Reset))),
            Err(DatagramRejection::WrongChannel { kind: "Reset" })
        ));
        assert_eq!(f.newest(), Some(3));
    }

    #[test]
    fn log_throttle_logs_powers_of_two() {
        let logged: Vec<u64> = (1..=20).filter(|&n| log_this_one(n)).collect();
        assert_eq!(logged, [1, 2, 4, 8, 16]);
    }
}
