//! The sans-IO wire of a station core: numbering and encoding what it sends, decoding,
//! validating and de-duplicating what it receives, and counting both. Both station cores own
//! one; the live binaries and the lab move its bytes.

use crate::codec::{decode, encode};
use crate::error::DecodeError;
use crate::message::{Channel, Message};
use crate::sequence::{NewestWins, SeqCounter};
use crate::Envelope;
use serde::Serialize;
use std::collections::VecDeque;

/// Bytes to send, and on which channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transmit {
    /// Datagram (real-time, unreliable) or the control stream (reliable, ordered).
    pub channel: Channel,
    /// One encoded envelope.
    pub bytes: Vec<u8>,
}

/// What crossed the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct WireCounters {
    /// Envelopes received and accepted.
    pub received: u64,
    /// Envelopes that failed to decode or validate (dropped).
    pub invalid: u64,
    /// Datagrams not newer than the newest of their kind: late, duplicated or replayed (dropped).
    pub stale: u64,
    /// Envelopes sent.
    pub sent: u64,
}

/// One station's side of the wire.
#[derive(Debug, Clone, Default)]
pub struct Wire {
    seq: SeqCounter,
    newest: NewestWins,
    outbox: VecDeque<Transmit>,
    counters: WireCounters,
    last_error: Option<DecodeError>,
}

impl Wire {
    /// Decodes and validates `bytes` that arrived on `channel`; datagrams must also be the
    /// newest of their kind. Returns the envelope, or `None` (counted) when it is dropped.
    pub fn receive(&mut self, bytes: &[u8], channel: Channel) -> Option<Envelope> {
        let env = match decode(bytes) {
            Ok(e) => e,
            Err(e) => {
                self.counters.invalid += 1;
                self.last_error = Some(e);
                return None;
            }
        };
        if channel == Channel::Datagram && !self.newest.accept(&env) {
            self.counters.stale += 1;
            return None;
        }
        self.counters.received += 1;
        Some(env)
    }

    /// Numbers, encodes and queues `body` for `channel`, sent at `now_us`.
    pub fn send(&mut self, now_us: u64, channel: Channel, body: Message) {
        let env = self.seq.wrap(now_us, body);
        self.counters.sent += 1;
        self.outbox.push_back(Transmit {
            channel,
            bytes: encode(&env),
        });
    }

    /// The next queued transmit.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    /// The sequence number the next envelope will carry.
    pub fn next_seq(&self) -> u64 {
        self.seq.peek()
    }

    /// The counters.
    pub fn counters(&self) -> WireCounters {
        self.counters
    }

    /// The last decode or validation error, for logs.
    pub fn last_error(&self) -> Option<&DecodeError> {
        self.last_error.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::ForceSample;

    #[test]
    fn receives_sends_and_counts() {
        let mut a = Wire::default();
        let mut b = Wire::default();
        let body = Message::ForceSample(ForceSample {
            force_n: 1.0,
            x_s_mm: 2.0,
            xdot_s_mm_s: 0.0,
        });
        a.send(10, Channel::Datagram, body);
        a.send(11, Channel::Datagram, body);
        let t0 = a.poll_transmit().unwrap();
        let t1 = a.poll_transmit().unwrap();
        assert!(a.poll_transmit().is_none());
        assert_eq!(a.next_seq(), 2);
        assert_eq!(b.receive(&t1.bytes, Channel::Datagram).unwrap().seq, 1);
        assert!(
            b.receive(&t0.bytes, Channel::Datagram).is_none(),
            "older datagram"
        );
        assert!(
            b.receive(&t0.bytes, Channel::Stream).is_some(),
            "the stream is ordered: no newest-wins"
        );
        assert!(b.receive(b"junk", Channel::Datagram).is_none());
        assert_eq!(
            b.counters(),
            WireCounters {
                received: 2,
                invalid: 1,
                stale: 1,
                sent: 0
            }
        );
        assert!(b.last_error().is_some());
        assert_eq!(a.counters().sent, 2);
    }
}
