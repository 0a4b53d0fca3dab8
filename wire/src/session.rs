//! The session half of a station core: which session is up, its [`Wire`] (restarted with
//! every new session), whether the peer's Hello has arrived, and the core's bounded
//! [`EventQueue`]. Both cores own one of each, so the lifecycle they share is written once.

use crate::message::{Channel, Hello, Message, Role, SessionId};
use crate::wire::{Transmit, Wire};
use crate::{DecodeError, Envelope, PROTOCOL_VERSION};
use std::collections::VecDeque;

/// Events kept for the shell before the oldest are dropped (a shell that never drains them,
/// like the lab's trials, stays bounded).
pub const EVENTS_MAX: usize = 1024;

/// A core's events for its shell, oldest first, at most [`EVENTS_MAX`]: when full, the oldest
/// is dropped and counted.
#[derive(Debug, Clone)]
pub struct EventQueue<E> {
    events: VecDeque<E>,
    dropped: u64,
}

impl<E> Default for EventQueue<E> {
    fn default() -> Self {
        EventQueue {
            events: VecDeque::new(),
            dropped: 0,
        }
    }
}

impl<E> EventQueue<E> {
    /// Queues `e`, dropping (and counting) the oldest when full.
    pub fn push(&mut self, e: E) {
        if self.events.len() >= EVENTS_MAX {
            self.events.pop_front();
            self.dropped += 1;
        }
        self.events.push_back(e);
    }

    /// The oldest event, if any.
    pub fn pop(&mut self) -> Option<E> {
        self.events.pop_front()
    }

    /// Events dropped because the shell did not drain them.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// What [`Session::receive`] made of received bytes.
#[derive(Debug, Clone, PartialEq)]
pub enum Received {
    /// A valid envelope, new enough to act on.
    Envelope(Envelope),
    /// The bytes failed to decode or validate; `invalid` such envelopes this session so far.
    Refused {
        /// Invalid envelopes this session so far.
        invalid: u64,
    },
    /// A datagram not newer than the newest of its kind (counted as stale).
    Stale,
}

/// One station's session with its peer: the id, the wire, whether it is up (`linked`) and
/// whether the peer's Hello has arrived (`connected`).
#[derive(Debug, Clone)]
pub struct Session {
    id: SessionId,
    wire: Wire,
    linked: bool,
    connected: bool,
}

impl Session {
    /// A session that is up at once (the lab's one-session trials).
    pub fn live(id: SessionId) -> Self {
        Session {
            id,
            wire: Wire::default(),
            linked: true,
            connected: false,
        }
    }

    /// No session yet: nothing is sent until [`Session::connect`].
    pub fn idle() -> Self {
        Session {
            linked: false,
            ..Session::live(SessionId(0))
        }
    }

    /// A new session is up: the wire restarts (sequence numbers, newest-wins, counters) and
    /// the peer has not said Hello yet.
    pub fn connect(&mut self, id: SessionId) {
        *self = Session::live(id);
    }

    /// The session ended: queued messages are dropped and nothing is sent until the next
    /// [`Session::connect`]. Returns whether one was up (false: nothing changed).
    pub fn disconnect(&mut self) -> bool {
        if !self.linked {
            return false;
        }
        self.linked = false;
        self.connected = false;
        while self.wire.poll_transmit().is_some() {}
        true
    }

    /// Decodes, validates and de-duplicates `bytes` that arrived on `channel`.
    pub fn receive(&mut self, bytes: &[u8], channel: Channel) -> Received {
        let invalid = self.wire.counters().invalid;
        match self.wire.receive(bytes, channel) {
            Some(env) => Received::Envelope(env),
            None => {
                let now = self.wire.counters().invalid;
                if now > invalid {
                    Received::Refused { invalid: now }
                } else {
                    Received::Stale
                }
            }
        }
    }

    /// Queues `body`; without a session it has nowhere to go and is dropped.
    pub fn send(&mut self, now_us: u64, channel: Channel, body: Message) {
        if self.linked {
            self.wire.send(now_us, channel, body);
        }
    }

    /// Queues this station's Hello (as `role`) on the control stream.
    pub fn send_hello(&mut self, now_us: u64, role: Role) {
        let hello = Message::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            session_id: self.id,
            role,
        });
        self.send(now_us, Channel::Stream, hello);
    }

    /// The peer's Hello arrived.
    pub fn peer_hello(&mut self) {
        self.connected = true;
    }

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.wire.poll_transmit()
    }

    /// The current session's id.
    pub fn id(&self) -> SessionId {
        self.id
    }

    /// Whether a session is up.
    pub fn linked(&self) -> bool {
        self.linked
    }

    /// Whether the peer's Hello has arrived this session.
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// The wire (counters, the next sequence number).
    pub fn wire(&self) -> &Wire {
        &self.wire
    }

    /// The last decode error, for logs.
    pub fn last_decode_error(&self) -> Option<&DecodeError> {
        self.wire.last_error()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_event_queue_drops_the_oldest_when_full() {
        let mut q = EventQueue::default();
        for i in 0..EVENTS_MAX + 2 {
            q.push(i);
        }
        assert_eq!(q.dropped(), 2);
        assert_eq!(q.pop(), Some(2));
    }

    #[test]
    fn an_idle_session_sends_nothing_until_connected() {
        let mut s = Session::idle();
        s.send_hello(0, Role::Master);
        assert!(s.poll_transmit().is_none());
        assert!(!s.disconnect(), "nothing was up");
        s.connect(SessionId(7));
        s.send_hello(1, Role::Master);
        assert!(s.poll_transmit().is_some());
        s.send_hello(2, Role::Master);
        assert!(s.disconnect());
        assert!(s.poll_transmit().is_none(), "queued messages are dropped");
        assert_eq!(s.id(), SessionId(7));
    }
}
