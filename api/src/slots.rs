//! The connection cap: at most `max_connections` connections held, of which at most
//! `max_live_clients` WebSockets. A connection at the cap makes room by closing the one idle
//! the longest — no request in flight, not a WebSocket, the oldest last activity — so that
//! thousands of idle sockets cannot keep a command out; only when every slot is busy is the
//! newcomer refused (the server answers it `503`).
//!
//! Each connection's [`Slot`] lives in its I/O ([`crate::conn_io`]), so a WebSocket keeps its
//! slot after hyper hands the socket over, and the slot is freed when the socket is closed.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;
use tokio::sync::Notify;

/// The connections held.
#[derive(Debug)]
pub struct Slots {
    max: usize,
    max_live: usize,
    epoch: Instant,
    open: Mutex<Vec<Arc<SlotState>>>,
    next_id: AtomicU64,
}

/// One connection's state, shared by its I/O, its requests and the registry.
#[derive(Debug)]
pub struct SlotState {
    id: u64,
    in_flight: AtomicUsize,
    live: AtomicBool,
    evicted: AtomicBool,
    /// µs since [`Slots::epoch`] of the last byte moved or request begun or ended.
    last_active_us: AtomicU64,
    evict: Notify,
    epoch: Instant,
}

impl SlotState {
    /// Notes activity now.
    pub fn touch(&self) {
        let us = self.epoch.elapsed().as_micros() as u64;
        self.last_active_us.store(us, Ordering::Relaxed);
    }

    /// Completes when the registry closes this connection to make room.
    pub async fn evicted(&self) {
        self.evict.notified().await
    }

    /// A request begins; it ends when the guard drops. A connection with a request in
    /// flight is never evicted.
    pub fn begin_request(self: &Arc<Self>) -> RequestGuard {
        self.in_flight.fetch_add(1, Ordering::AcqRel);
        self.touch();
        RequestGuard(Arc::clone(self))
    }

    fn evictable(&self) -> bool {
        self.in_flight.load(Ordering::Acquire) == 0
            && !self.live.load(Ordering::Acquire)
            && !self.evicted.load(Ordering::Acquire)
    }
}

/// A request in flight on a connection (see [`SlotState::begin_request`]).
#[derive(Debug)]
pub struct RequestGuard(Arc<SlotState>);

impl Drop for RequestGuard {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::AcqRel);
        self.0.touch();
    }
}

/// A held connection; dropping it frees the slot.
#[derive(Debug)]
pub struct Slot {
    state: Arc<SlotState>,
    slots: Arc<Slots>,
}

impl Slot {
    /// The shared state.
    pub fn state(&self) -> &Arc<SlotState> {
        &self.state
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let id = self.state.id;
        self.slots.lock().retain(|s| s.id != id);
    }
}

/// The answer to a WebSocket upgrade asking for a live slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiveSlot {
    /// Taken: the connection counts as a WebSocket from now on.
    Taken,
    /// All `max_live_clients` are taken.
    Full,
}

impl Slots {
    /// A registry of at most `max` connections, `max_live` of them WebSockets.
    pub fn new(max: usize, max_live: usize) -> Arc<Slots> {
        Arc::new(Slots {
            max: max.max(1),
            max_live,
            epoch: Instant::now(),
            open: Mutex::new(Vec::with_capacity(max)),
            next_id: AtomicU64::new(0),
        })
    }

    fn lock(&self) -> MutexGuard<'_, Vec<Arc<SlotState>>> {
        // Nothing can be left half-done in the Vec by a panic.
        self.open.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A slot for a new connection: free, or made by evicting the connection idle the
    /// longest; `None` when every slot is busy.
    pub fn admit(self: &Arc<Self>) -> Option<Slot> {
        let mut open = self.lock();
        let held = open
            .iter()
            .filter(|s| !s.evicted.load(Ordering::Acquire))
            .count();
        if held >= self.max {
            let victim = open
                .iter()
                .filter(|s| s.evictable())
                .min_by_key(|s| s.last_active_us.load(Ordering::Relaxed))?;
            victim.evicted.store(true, Ordering::Release);
            victim.evict.notify_one();
        }
        let state = Arc::new(SlotState {
            id: self.next_id.fetch_add(1, Ordering::Relaxed),
            in_flight: AtomicUsize::new(0),
            live: AtomicBool::new(false),
            evicted: AtomicBool::new(false),
            last_active_us: AtomicU64::new(0),
            evict: Notify::new(),
            epoch: self.epoch,
        });
        state.touch();
        open.push(Arc::clone(&state));
        Some(Slot {
            state,
            slots: Arc::clone(self),
        })
    }

    /// Marks `slot`'s connection a WebSocket if fewer than `max_live` are.
    pub fn take_live(&self, slot: &SlotState) -> LiveSlot {
        let open = self.lock();
        let live = open
            .iter()
            .filter(|s| s.live.load(Ordering::Acquire))
            .count();
        if live >= self.max_live {
            return LiveSlot::Full;
        }
        slot.live.store(true, Ordering::Release);
        LiveSlot::Taken
    }

    /// Gives back a live slot whose upgrade did not happen.
    pub fn release_live(&self, slot: &SlotState) {
        let _open = self.lock();
        slot.live.store(false, Ordering::Release);
    }

    /// Connections held now (those being closed to make room not counted).
    pub fn held(&self) -> usize {
        self.lock()
            .iter()
            .filter(|s| !s.evicted.load(Ordering::Acquire))
            .count()
    }

    /// The cap.
    pub fn max(&self) -> usize {
        self.max
    }

    /// The WebSocket cap.
    pub fn max_live(&self) -> usize {
        self.max_live
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn at_the_cap_the_longest_idle_connection_makes_room() {
        let slots = Slots::new(3, 1);
        let a = slots.admit().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = slots.admit().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let c = slots.admit().unwrap();
        assert_eq!(slots.held(), 3);
        // `a` is the oldest but busy: `b` goes.
        let busy = a.state().begin_request();
        let d = slots.admit().unwrap();
        assert!(b.state().evicted.load(Ordering::Acquire));
        assert!(!a.state().evicted.load(Ordering::Acquire));
        assert_eq!(slots.held(), 3);
        drop(b);
        // `c` becomes a WebSocket: never evicted; `d` is idle and goes next.
        assert_eq!(slots.take_live(c.state()), LiveSlot::Taken);
        assert_eq!(
            slots.take_live(d.state()),
            LiveSlot::Full,
            "one WebSocket at most"
        );
        let e = slots.admit().unwrap();
        assert!(d.state().evicted.load(Ordering::Acquire));
        drop(d);
        // Now a (busy), c (live), e (idle): e goes; then nothing is evictable.
        let f = slots.admit().unwrap();
        assert!(e.state().evicted.load(Ordering::Acquire));
        drop(e);
        let _busy_f = f.state().begin_request();
        assert!(slots.admit().is_none(), "every slot busy: refused");
        drop(busy);
        assert!(
            slots.admit().is_some(),
            "a finished request frees its connection for eviction"
        );
    }
}
