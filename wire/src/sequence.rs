//! Sequence numbers: one counter per sender, and "newest wins" on the receiving side.
//!
//! Real-time datagrams may arrive late, duplicated or out of order (netem does all three);
//! a receiver keeps, per message kind, the newest sequence number it has accepted and drops
//! anything not newer. That also makes replayed datagrams harmless.

use crate::envelope::Envelope;
use crate::message::Message;

/// The sender's side: numbers envelopes 0, 1, 2, … .
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqCounter {
    next: u64,
}

impl SeqCounter {
    /// Wraps `body` in an envelope with the next sequence number, sent at `now_us`.
    pub fn wrap(&mut self, now_us: u64, body: Message) -> Envelope {
        let e = Envelope::new(self.next, now_us, body);
        self.next += 1;
        e
    }

    /// The sequence number the next envelope will carry.
    pub fn peek(&self) -> u64 {
        self.next
    }
}

/// The receiver's side: accepts an envelope only if it is newer than every envelope of the
/// same message kind accepted before.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct NewestWins {
    newest: [Option<u64>; Message::KINDS],
}

impl NewestWins {
    /// True (and remembered) when `e` is the newest of its kind so far; false for stale,
    /// duplicated or replayed envelopes.
    pub fn accept(&mut self, e: &Envelope) -> bool {
        let slot = &mut self.newest[e.body.kind_index()];
        match *slot {
            Some(s) if e.seq <= s => false,
            _ => {
                *slot = Some(e.seq);
                true
            }
        }
    }

    /// The newest accepted sequence number of any kind.
    pub fn newest(&self) -> Option<u64> {
        self.newest.iter().flatten().copied().max()
    }

    /// Forgets everything (a new session).
    pub fn reset(&mut self) {
        *self = NewestWins::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{ForceSample, Message};

    fn force(seq: u64) -> Envelope {
        Envelope::new(
            seq,
            seq * 1000,
            Message::ForceSample(ForceSample {
                force_n: 1.0,
                x_s_mm: 0.0,
                xdot_s_mm_s: 0.0,
            }),
        )
    }

    #[test]
    fn older_duplicated_and_replayed_envelopes_are_dropped_per_kind() {
        let mut n = NewestWins::default();
        assert!(n.accept(&force(5)));
        assert!(!n.accept(&force(5)), "duplicate");
        assert!(!n.accept(&force(3)), "older");
        assert!(n.accept(&force(9)));
        // Another kind has its own newest.
        let reset = Envelope::new(4, 0, Message::Reset);
        assert!(n.accept(&reset));
        assert!(!n.accept(&reset), "replayed");
        assert_eq!(n.newest(), Some(9));
        let mut c = SeqCounter::default();
        assert_eq!(c.wrap(10, Message::Reset).seq, 0);
        assert_eq!(c.wrap(11, Message::Reset).seq, 1);
        assert_eq!(c.peek(), 2);
    }
}
