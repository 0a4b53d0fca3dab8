//! The session half of a station core ([`Session`]): which session is up, its [`Wire`]
//! (restarted with every new session), whether the peer's Hello has arrived, and the core's
//! bounded [`EventQueue`], with the lifecycle events ([`SessionEvent`]) reported here. Both
//! cores own one, so the lifecycle they share is written once.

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

/// The lifecycle events a core's event type has: what [`Session`] itself reports.
pub trait SessionEvent {
    /// A session began ([`Session::connect`]).
    fn connected(session: SessionId) -> Self;
    /// The session ended ([`Session::disconnect`]).
    fn disconnected() -> Self;
    /// The peer's Hello arrived ([`Session::peer_hello`]).
    fn peer_hello() -> Self;
    /// A received envelope failed to decode or validate; `invalid` such envelopes this session.
    fn refused(invalid: u64) -> Self;
}

/// Declares a core's event enum with the session lifecycle's variants first — the ones
/// [`Session`] reports — then the core's own, and implements [`SessionEvent`] for it:
///
/// - `Connected { session }`: a session began (the core's `handle_connected`); what a new
///   session re-sends is queued;
/// - `Disconnected`: the session ended (`handle_disconnected`); nothing is sent until the next;
/// - `PeerHello`: the peer's Hello arrived: the session is established (first contact);
/// - `Refused { invalid }`: a received envelope failed to decode or validate.
#[macro_export]
macro_rules! session_events {
    ($(#[$meta:meta])* $vis:vis enum $event:ident { $($own:tt)* }) => {
        $(#[$meta])*
        $vis enum $event {
            /// A session began (`handle_connected`); what a new session re-sends is queued.
            Connected {
                /// The new session.
                session: $crate::SessionId,
            },
            /// The session ended (`handle_disconnected`): nothing is sent until the next one.
            Disconnected,
            /// The peer's Hello arrived: the session is established (first contact).
            PeerHello,
            /// A received envelope failed to decode or validate (see `last_decode_error`).
            Refused {
                /// Invalid envelopes this session so far.
                invalid: u64,
            },
            $($own)*
        }

        impl $crate::SessionEvent for $event {
            fn connected(session: $crate::SessionId) -> Self {
                $event::Connected { session }
            }

            fn disconnected() -> Self {
                $event::Disconnected
            }

            fn peer_hello() -> Self {
                $event::PeerHello
            }

            fn refused(invalid: u64) -> Self {
                $event::Refused { invalid }
            }
        }
    };
}

/// One station's session with its peer: the id, the wire, whether it is up (`linked`),
/// whether the peer's Hello has arrived (`connected`), and the core's events `E` (which outlive
/// sessions).
#[derive(Debug, Clone)]
pub struct Session<E> {
    id: SessionId,
    wire: Wire,
    linked: bool,
    connected: bool,
    events: EventQueue<E>,
}

impl<E: SessionEvent> Session<E> {
    /// A session that is up at once (the lab's one-session trials).
    pub fn live(id: SessionId) -> Self {
        Session {
            id,
            wire: Wire::default(),
            linked: true,
            connected: false,
            events: EventQueue::default(),
        }
    }

    /// No session yet: nothing is sent until [`Session::connect`].
    pub fn idle() -> Self {
        Session {
            linked: false,
            ..Session::live(SessionId(0))
        }
    }

    /// A new session is up: the wire restarts (sequence numbers, newest-wins, counters), the
    /// peer has not said Hello yet; reported as [`SessionEvent::connected`].
    pub fn connect(&mut self, id: SessionId) {
        self.id = id;
        self.wire = Wire::default();
        self.linked = true;
        self.connected = false;
        self.event(E::connected(id));
    }

    /// The session ended: queued messages are dropped and nothing is sent until the next
    /// [`Session::connect`]; reported as [`SessionEvent::disconnected`]. Without a session,
    /// nothing happens.
    pub fn disconnect(&mut self) {
        if !self.linked {
            return;
        }
        self.linked = false;
        self.connected = false;
        while self.wire.poll_transmit().is_some() {}
        self.event(E::disconnected());
    }

    /// Decodes, validates and de-duplicates `bytes` that arrived on `channel`: the envelope,
    /// or `None` when it is dropped (counted; an invalid one reported as
    /// [`SessionEvent::refused`]).
    pub fn receive(&mut self, bytes: &[u8], channel: Channel) -> Option<Envelope> {
        let invalid = self.wire.counters().invalid;
        let env = self.wire.receive(bytes, channel);
        let now = self.wire.counters().invalid;
        if now > invalid {
            self.event(E::refused(now));
        }
        env
    }

    /// The peer's Hello arrived; reported as [`SessionEvent::peer_hello`].
    pub fn peer_hello(&mut self) {
        self.connected = true;
        self.event(E::peer_hello());
    }
}

impl<E> Session<E> {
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

    /// Queues an event for the shell.
    pub fn event(&mut self, e: E) {
        self.events.push(e);
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<E> {
        self.events.pop()
    }

    /// Events dropped because the shell did not drain them (more than [`EVENTS_MAX`] pending).
    pub fn events_dropped(&self) -> u64 {
        self.events.dropped()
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

    crate::session_events! {
        /// Lifecycle events only.
        #[derive(Debug, Clone, Copy, PartialEq)]
        enum Ev {}
    }

    #[test]
    fn an_idle_session_sends_nothing_until_connected_and_reports_its_lifecycle() {
        let mut s = Session::<Ev>::idle();
        s.send_hello(0, Role::Master);
        assert!(s.poll_transmit().is_none());
        s.disconnect();
        assert_eq!(s.poll_event(), None, "nothing was up");
        s.connect(SessionId(7));
        s.send_hello(1, Role::Master);
        assert!(s.poll_transmit().is_some());
        assert!(s.receive(b"junk", Channel::Stream).is_none());
        s.peer_hello();
        assert!(s.connected());
        s.send_hello(2, Role::Master);
        s.disconnect();
        assert!(s.poll_transmit().is_none(), "queued messages are dropped");
        assert!(!s.connected() && !s.linked());
        assert_eq!(s.id(), SessionId(7));
        let events: Vec<Ev> = std::iter::from_fn(|| s.poll_event()).collect();
        assert_eq!(
            events,
            [
                Ev::Connected {
                    session: SessionId(7)
                },
                Ev::Refused { invalid: 1 },
                Ev::PeerHello,
                Ev::Disconnected
            ]
        );
    }
}
