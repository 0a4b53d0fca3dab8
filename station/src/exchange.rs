//! The bounded exchange between a station's control loop (a plain thread) and its network
//! tasks (tokio): encoded envelopes each way, never an unbounded queue (docs/ARCHITECTURE.md).
//!
//! | direction | what | ring | when full |
//! |---|---|---|---|
//! | network → loop | datagrams | [`Exchange::DATAGRAM_SLOTS`] | the oldest is dropped (latest wins) |
//! | network → loop | link events and control-stream messages, in order | [`Exchange::ORDERED_SLOTS`] | refused: the network side ends the session |
//! | loop → network | datagrams | [`Exchange::DATAGRAM_SLOTS`] | the oldest is dropped |
//! | loop → network | control-stream messages | [`Exchange::ORDERED_SLOTS`] | refused: the session is marked broken and ended |
//!
//! The control stream is reliable, so its messages are never dropped silently: a ring that
//! fills (a loop or a peer stalled for seconds) ends the session instead, and the master
//! reconnects with a fresh one. Every item carries the number of the session (connection)
//! it belongs to, counted from 1 by the network side; the loop drops what belongs to an
//! older session, and the network side drops what the loop produced for one, so no
//! sequence number of one connection can reach the newest-wins filter of the next.
//!
//! The loop never blocks on the exchange: it drains what is there at each tick, and its
//! pushes take one short uncontended lock. The network side is woken by a
//! [`tokio::sync::Notify`].

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use teleop_wire::{Channel, Transmit};
use tokio::sync::Notify;

/// A fixed-capacity FIFO behind a mutex, shared by a thread and tasks.
#[derive(Debug)]
pub struct Ring<T> {
    items: Mutex<VecDeque<T>>,
    capacity: usize,
}

impl<T> Ring<T> {
    /// An empty ring holding at most `capacity` (≥ 1) items.
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Ring {
            items: Mutex::new(VecDeque::with_capacity(capacity)),
            capacity,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<T>> {
        // A panic while holding the lock cannot leave a VecDeque inconsistent.
        self.items.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Appends `item`, dropping the oldest item if full; true when one was dropped.
    pub fn push_drop_oldest(&self, item: T) -> bool {
        let mut q = self.lock();
        let dropped = q.len() >= self.capacity;
        if dropped {
            q.pop_front();
        }
        q.push_back(item);
        dropped
    }

    /// Appends `item`, or gives it back if the ring is full.
    pub fn try_push(&self, item: T) -> Result<(), T> {
        let mut q = self.lock();
        if q.len() >= self.capacity {
            return Err(item);
        }
        q.push_back(item);
        Ok(())
    }

    /// Moves every item, oldest first, to the end of `out`.
    pub fn drain_into(&self, out: &mut Vec<T>) {
        out.extend(self.lock().drain(..));
    }

    /// Removes every item.
    pub fn clear(&self) {
        self.lock().clear();
    }

    /// Items held now.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

/// One encoded envelope of one session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// The session (connection) number, from 1.
    pub session: u64,
    /// The encoded envelope (what the cores' `handle_*` take and `poll_transmit` gives).
    pub bytes: Vec<u8>,
}

/// What the network tells the loop, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Inbound {
    /// A link is established: session `session` begins (a fresh core for it).
    Up {
        /// The new session's number.
        session: u64,
        /// The peer's address.
        peer: SocketAddr,
    },
    /// A control-stream message of a session.
    Stream(Packet),
    /// The session's link has ended.
    Down {
        /// The session that ended.
        session: u64,
        /// Why.
        end: SessionEnd,
    },
}

/// Why a session ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SessionEnd {
    /// The station is stopping; the link was closed in order.
    Stopped,
    /// The peer ended the session in order (finished the control stream, or closed the
    /// connection with the normal code).
    PeerClosed,
    /// The connection ended otherwise (timed out, reset, a protocol violation).
    Lost(String),
    /// A control-stream ring was full: the loop or the peer stalled; the link was closed.
    Overflow,
}

impl std::fmt::Display for SessionEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SessionEnd::Stopped => f.write_str("station stopping"),
            SessionEnd::PeerClosed => f.write_str("the peer closed the session"),
            SessionEnd::Lost(reason) => write!(f, "link lost: {reason}"),
            SessionEnd::Overflow => f.write_str("control messages backed up (a stalled loop)"),
        }
    }
}

/// Drops and refusals at the exchange, since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ExchangeCounters {
    /// Received datagrams dropped because the loop had not yet taken the older ones.
    pub in_datagrams_dropped: u64,
    /// Outgoing datagrams dropped because the network side had not yet sent the older ones.
    pub out_datagrams_dropped: u64,
    /// Sessions ended because a control-stream ring was full.
    pub stream_overflows: u64,
    /// Datagrams the link refused as invalid before any core saw them, over all sessions
    /// (brought up to date by the network side's `serve_link` every 100 ms).
    pub link_invalid: u64,
    /// Datagrams the link dropped as stale (an older sequence number: a replay or a
    /// reordering), over all sessions, likewise.
    pub link_stale: u64,
    /// Connection attempts refused, since start. Slave: refused while too many handshakes
    /// were in flight, failed (a certificate refused, …) or timed out, and masters turned
    /// away busy; master: attempts the slave's TLS refused (or a close claiming so).
    pub handshakes_refused: u64,
    /// Master: failed connection attempts, each retried. Slave: clients sent a QUIC Retry
    /// (asked to validate their address, under load).
    pub handshakes_retried: u64,
    /// Slave: sessions taken over by a new connection of the same master.
    pub takeovers: u64,
    /// Master: attempts that failed because the OS was out of file descriptors or buffers.
    pub resource_errors: u64,
}

/// Connection-attempt totals as the network side's link counts them (its listener or its
/// connector); see [`ExchangeCounters`] for what each means per role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HandshakeCounts {
    /// Refused.
    pub refused: u64,
    /// Retried.
    pub retried: u64,
    /// Out of a resource.
    pub resource_errors: u64,
}

/// The two-way exchange; share it as an `Arc`.
#[derive(Debug)]
pub struct Exchange {
    in_ordered: Ring<Inbound>,
    in_datagrams: Ring<Packet>,
    out_stream: Ring<Packet>,
    out_datagrams: Ring<Packet>,
    out_ready: Notify,
    broken_session: AtomicU64,
    in_datagrams_dropped: AtomicU64,
    out_datagrams_dropped: AtomicU64,
    stream_overflows: AtomicU64,
    link_invalid: AtomicU64,
    link_stale: AtomicU64,
    handshakes: Mutex<HandshakeCounts>,
    turned_away: AtomicU64,
    takeovers: AtomicU64,
}

impl Default for Exchange {
    fn default() -> Self {
        Exchange::new()
    }
}

impl Exchange {
    /// Datagram slots each way: 64 ms of 1 kHz commands for a loop or task that is briefly
    /// late; anything older is stale anyway.
    pub const DATAGRAM_SLOTS: usize = 64;
    /// Ordered slots each way: at the master's 10 Hz heartbeat, tens of seconds of stall.
    pub const ORDERED_SLOTS: usize = 1024;

    /// An empty exchange.
    pub fn new() -> Self {
        Exchange {
            in_ordered: Ring::new(Self::ORDERED_SLOTS),
            in_datagrams: Ring::new(Self::DATAGRAM_SLOTS),
            out_stream: Ring::new(Self::ORDERED_SLOTS),
            out_datagrams: Ring::new(Self::DATAGRAM_SLOTS),
            out_ready: Notify::new(),
            broken_session: AtomicU64::new(0),
            in_datagrams_dropped: AtomicU64::new(0),
            out_datagrams_dropped: AtomicU64::new(0),
            stream_overflows: AtomicU64::new(0),
            link_invalid: AtomicU64::new(0),
            link_stale: AtomicU64::new(0),
            handshakes: Mutex::new(HandshakeCounts::default()),
            turned_away: AtomicU64::new(0),
            takeovers: AtomicU64::new(0),
        }
    }

    // ---- the loop's side ------------------------------------------------------------------

    /// Takes the link events and control-stream messages received since the last call, in
    /// order. Drain these before [`Exchange::take_datagrams`].
    pub fn take_ordered(&self, out: &mut Vec<Inbound>) {
        self.in_ordered.drain_into(out);
    }

    /// Takes the datagrams received since the last call, oldest first.
    pub fn take_datagrams(&self, out: &mut Vec<Packet>) {
        self.in_datagrams.drain_into(out);
    }

    /// Queues a core's transmit of `session` for the network side. Never blocks: a full
    /// datagram ring drops its oldest; a full stream ring marks the session broken (the
    /// network side then ends it) and returns false.
    pub fn send(&self, session: u64, t: Transmit) -> bool {
        let packet = Packet {
            session,
            bytes: t.bytes,
        };
        let ok = match t.channel {
            Channel::Datagram => {
                if self.out_datagrams.push_drop_oldest(packet) {
                    self.out_datagrams_dropped.fetch_add(1, Ordering::Relaxed);
                }
                true
            }
            Channel::Stream => match self.out_stream.try_push(packet) {
                Ok(()) => true,
                Err(_) => {
                    self.stream_overflows.fetch_add(1, Ordering::Relaxed);
                    self.broken_session.store(session, Ordering::Relaxed);
                    false
                }
            },
        };
        self.out_ready.notify_one();
        ok
    }

    /// The counters.
    pub fn counters(&self) -> ExchangeCounters {
        let handshakes = *self
            .handshakes
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        ExchangeCounters {
            handshakes_refused: handshakes.refused + self.turned_away.load(Ordering::Relaxed),
            handshakes_retried: handshakes.retried,
            takeovers: self.takeovers.load(Ordering::Relaxed),
            resource_errors: handshakes.resource_errors,
            in_datagrams_dropped: self.in_datagrams_dropped.load(Ordering::Relaxed),
            out_datagrams_dropped: self.out_datagrams_dropped.load(Ordering::Relaxed),
            stream_overflows: self.stream_overflows.load(Ordering::Relaxed),
            link_invalid: self.link_invalid.load(Ordering::Relaxed),
            link_stale: self.link_stale.load(Ordering::Relaxed),
        }
    }

    /// Adds what the link refused since the last call: `invalid` and `stale` datagrams.
    pub fn add_link_rejections(&self, invalid: u64, stale: u64) {
        self.link_invalid.fetch_add(invalid, Ordering::Relaxed);
        self.link_stale.fetch_add(stale, Ordering::Relaxed);
    }

    /// The link's connection-attempt totals, now (the network side calls this every
    /// [`LINK_COUNTS_EVERY`](crate::session::LINK_COUNTS_EVERY)).
    pub fn set_handshakes(&self, counts: HandshakeCounts) {
        *self
            .handshakes
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner()) = counts;
    }

    /// The slave turned a master away: another one's session is active.
    pub fn count_turned_away(&self) {
        self.turned_away.fetch_add(1, Ordering::Relaxed);
    }

    /// The slave handed a session to a new connection of the same master.
    pub fn count_takeover(&self) {
        self.takeovers.fetch_add(1, Ordering::Relaxed);
    }

    // ---- the network's side ---------------------------------------------------------------

    /// A received datagram for the loop (drops the oldest when the loop is behind).
    pub fn push_datagram(&self, packet: Packet) {
        if self.in_datagrams.push_drop_oldest(packet) {
            self.in_datagrams_dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// A link event or control message for the loop; gives it back when the ring is full
    /// (the caller ends the session).
    pub fn push_ordered(&self, item: Inbound) -> Result<(), Inbound> {
        self.in_ordered.try_push(item).inspect_err(|_| {
            self.stream_overflows.fetch_add(1, Ordering::Relaxed);
        })
    }

    /// Forgets everything the loop queued for earlier sessions (call when a session starts).
    pub fn clear_outgoing(&self) {
        self.out_stream.clear();
        self.out_datagrams.clear();
        self.broken_session.store(0, Ordering::Relaxed);
    }

    /// Waits until the loop has queued something (or was woken since the last call).
    pub async fn outgoing_ready(&self) {
        self.out_ready.notified().await;
    }

    /// Wakes a task in [`Exchange::outgoing_ready`] (to make it look at a stop flag).
    pub fn wake_sender(&self) {
        self.out_ready.notify_one();
    }

    /// Takes what the loop queued: control messages first, then datagrams.
    pub fn take_outgoing(&self, stream: &mut Vec<Packet>, datagrams: &mut Vec<Packet>) {
        self.out_stream.drain_into(stream);
        self.out_datagrams.drain_into(datagrams);
    }

    /// True when the loop could not queue a control message of `session`.
    pub fn is_broken(&self, session: u64) -> bool {
        session != 0 && self.broken_session.load(Ordering::Relaxed) == session
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tx(channel: Channel, b: u8) -> Transmit {
        Transmit {
            channel,
            bytes: vec![b],
        }
    }

    #[test]
    fn rings_drop_oldest_or_refuse() {
        let r = Ring::new(2);
        assert!(!r.push_drop_oldest(1));
        assert!(!r.push_drop_oldest(2));
        assert!(r.push_drop_oldest(3));
        assert_eq!(r.try_push(4), Err(4));
        let mut out = Vec::new();
        r.drain_into(&mut out);
        assert_eq!(out, [2, 3]);
        assert!(r.is_empty());
    }

    #[test]
    fn datagrams_keep_the_newest_and_a_full_stream_breaks_the_session() {
        let x = Exchange::new();
        for b in 0..=Exchange::DATAGRAM_SLOTS as u8 {
            assert!(x.send(7, tx(Channel::Datagram, b)));
        }
        let (mut s, mut d) = (Vec::new(), Vec::new());
        x.take_outgoing(&mut s, &mut d);
        assert_eq!(d.len(), Exchange::DATAGRAM_SLOTS);
        assert_eq!(d[0].bytes, [1], "the oldest went first");
        assert_eq!(x.counters().out_datagrams_dropped, 1);
        for _ in 0..Exchange::ORDERED_SLOTS {
            assert!(x.send(7, tx(Channel::Stream, 0)));
        }
        assert!(!x.is_broken(7));
        assert!(!x.send(7, tx(Channel::Stream, 0)));
        assert!(x.is_broken(7) && !x.is_broken(8));
        x.clear_outgoing();
        assert!(!x.is_broken(7));
        x.take_outgoing(&mut s, &mut d);
        assert!(s.is_empty());
    }
}
