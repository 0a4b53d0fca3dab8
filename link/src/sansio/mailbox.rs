//! The bounded mailbox for datagrams the loop thread could not send itself because the network
//! thread held the connection at that moment.
//!
//! Putting never blocks and never fails: a full mailbox drops its oldest datagram for the new
//! one (newer data wins, as in quinn's own send queue). It is a ring of slots, each an atomic
//! pointer: the putter swaps its datagram into the next slot (what it swaps out is the
//! datagram put `slots` puts ago: the oldest); the taker, whoever holds the connection, swaps
//! every slot empty and sends what it found, oldest first (each carries its put number).

use bytes::Bytes;
use std::ptr;
use std::sync::atomic::{AtomicPtr, AtomicU64, Ordering};

/// One datagram in a slot, with its put number.
struct Letter {
    number: u64,
    bytes: Bytes,
}

/// A ring of `slots` datagram slots, shared by any putters and one taker at a time.
pub struct Mailbox {
    slots: Box<[AtomicPtr<Letter>]>,
    puts: AtomicU64,
}

impl std::fmt::Debug for Mailbox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mailbox")
            .field("slots", &self.slots.len())
            .field("puts", &self.puts.load(Ordering::Relaxed))
            .finish()
    }
}

impl Mailbox {
    /// A mailbox of `slots` datagrams (at least 1).
    pub fn new(slots: usize) -> Mailbox {
        Mailbox {
            slots: (0..slots.max(1))
                .map(|_| AtomicPtr::new(ptr::null_mut()))
                .collect(),
            puts: AtomicU64::new(0),
        }
    }

    /// Puts `bytes` without waiting; `true` if it displaced the oldest datagram waiting.
    pub fn put(&self, bytes: Bytes) -> bool {
        let number = self.puts.fetch_add(1, Ordering::SeqCst);
        let slot = &self.slots[(number % self.slots.len() as u64) as usize];
        let letter = Box::into_raw(Box::new(Letter { number, bytes }));
        let old = slot.swap(letter, Ordering::SeqCst);
        // SAFETY: every non-null pointer in a slot came from `Box::into_raw` above, and the
        // swap made this thread its only owner.
        (!old.is_null())
            .then(|| drop(unsafe { Box::from_raw(old) }))
            .is_some()
    }

    /// Whether a datagram is waiting to be taken.
    pub fn waiting(&self) -> bool {
        self.slots
            .iter()
            .any(|s| !s.load(Ordering::SeqCst).is_null())
    }

    /// Every waiting datagram, oldest first.
    pub fn take_all(&self) -> Vec<Bytes> {
        let mut letters: Vec<Letter> = self
            .slots
            .iter()
            .filter_map(|slot| {
                let p = slot.swap(ptr::null_mut(), Ordering::SeqCst);
                // SAFETY: as in `put`: the swap made this thread the pointer's only owner.
                (!p.is_null()).then(|| *unsafe { Box::from_raw(p) })
            })
            .collect();
        letters.sort_unstable_by_key(|l| l.number);
        letters.into_iter().map(|l| l.bytes).collect()
    }
}

impl Drop for Mailbox {
    fn drop(&mut self) {
        drop(self.take_all());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_mailbox_drops_its_oldest_and_gives_the_rest_oldest_first() {
        let mailbox = Mailbox::new(2);
        assert!(!mailbox.waiting());
        assert!(!mailbox.put(Bytes::from_static(b"a")));
        assert!(!mailbox.put(Bytes::from_static(b"b")));
        assert!(mailbox.waiting());
        assert!(mailbox.put(Bytes::from_static(b"c")), "displaces a");
        assert_eq!(mailbox.take_all(), vec![&b"b"[..], &b"c"[..]]);
        assert!(!mailbox.waiting());
        assert!(mailbox.take_all().is_empty());
        assert!(!mailbox.put(Bytes::from_static(b"d")));
        assert_eq!(mailbox.take_all(), vec![&b"d"[..]]);
    }

    #[test]
    fn concurrent_putters_and_a_taker_lose_nothing_but_displaced_datagrams() {
        let mailbox = std::sync::Arc::new(Mailbox::new(4));
        let putters: Vec<_> = (0..2u8)
            .map(|p| {
                let mailbox = std::sync::Arc::clone(&mailbox);
                std::thread::spawn(move || {
                    (0..10_000u32)
                        .filter(|i| mailbox.put(Bytes::from(vec![p, (*i % 256) as u8])))
                        .count()
                })
            })
            .collect();
        let mut taken = 0;
        while putters.iter().any(|p| !p.is_finished()) {
            taken += mailbox.take_all().len();
        }
        let displaced: usize = putters.into_iter().map(|p| p.join().unwrap()).sum();
        taken += mailbox.take_all().len();
        assert_eq!(taken + displaced, 20_000);
    }
}
