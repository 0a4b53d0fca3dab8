//! The bounded mailbox for datagrams the loop thread could not send itself because the network
//! thread held the connection at that moment.
//!
//! Putting never blocks: a full mailbox refuses the datagram (counted by the caller). Taking
//! is done by whoever holds the connection ([`Core`](super::core::Core) owns the taking half).
//! [`Mailbox::waiting`] tells the network thread, without taking the connection's lock, that
//! something is waiting.

use bytes::Bytes;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;

/// The putting half (any thread).
#[derive(Debug, Clone)]
pub struct Mailbox {
    tx: SyncSender<Bytes>,
    waiting: Arc<AtomicUsize>,
}

/// The taking half (whoever holds the connection).
#[derive(Debug)]
pub struct MailboxTaker {
    rx: Receiver<Bytes>,
    waiting: Arc<AtomicUsize>,
}

/// A mailbox of `slots` datagrams (at least 1).
pub fn mailbox(slots: usize) -> (Mailbox, MailboxTaker) {
    let (tx, rx) = sync_channel(slots.max(1));
    let waiting = Arc::new(AtomicUsize::new(0));
    (
        Mailbox {
            tx,
            waiting: Arc::clone(&waiting),
        },
        MailboxTaker { rx, waiting },
    )
}

impl Mailbox {
    /// Puts `bytes` without waiting; `false` if the mailbox is full (or nobody takes any more).
    pub fn put(&self, bytes: Bytes) -> bool {
        match self.tx.try_send(bytes) {
            Ok(()) => {
                self.waiting.fetch_add(1, Ordering::SeqCst);
                true
            }
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }

    /// Whether a datagram is waiting to be taken.
    pub fn waiting(&self) -> bool {
        self.waiting.load(Ordering::SeqCst) > 0
    }
}

impl MailboxTaker {
    /// The next waiting datagram, oldest first.
    pub fn take(&self) -> Option<Bytes> {
        let bytes = self.rx.try_recv().ok()?;
        self.waiting.fetch_sub(1, Ordering::SeqCst);
        Some(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_mailbox_refuses_and_taking_frees_a_slot_oldest_first() {
        let (mailbox, taker) = mailbox(2);
        assert!(!mailbox.waiting());
        assert!(mailbox.put(Bytes::from_static(b"a")));
        assert!(mailbox.put(Bytes::from_static(b"b")));
        assert!(!mailbox.put(Bytes::from_static(b"c")), "only 2 slots");
        assert!(mailbox.waiting());
        assert_eq!(taker.take().as_deref(), Some(&b"a"[..]));
        assert!(mailbox.put(Bytes::from_static(b"d")));
        assert_eq!(taker.take().as_deref(), Some(&b"b"[..]));
        assert_eq!(taker.take().as_deref(), Some(&b"d"[..]));
        assert_eq!(taker.take(), None);
        assert!(!mailbox.waiting());
    }
}
