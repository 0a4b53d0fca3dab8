//! Counters of what the model did to the packets it was given.

use serde::{Deserialize, Serialize};

/// Packet counters of one direction, since [`Netem::new`](crate::Netem::new).
///
/// Every packet handed in is counted once in `received`; every duplicate made adds one to
/// `duplicated`. Each of those copies then ends in exactly one of `delivered`, `dropped_loss`,
/// `dropped_queue`, or is still `in_queue`:
///
/// `delivered + dropped_loss + dropped_queue + in_queue == received + duplicated`
/// (see [`Stats::is_balanced`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stats {
    /// Packets handed to `handle_packet`.
    pub received: u64,
    /// Packets (originals and duplicates) released by `poll_transmit`.
    pub delivered: u64,
    /// Packets dropped by the loss model (random or Gilbert-Elliott).
    pub dropped_loss: u64,
    /// Copies dropped because the queue held `queue_limit_packets` packets.
    pub dropped_queue: u64,
    /// Extra copies made by duplication.
    pub duplicated: u64,
    /// Copies that took the reorder path (skipped the delay and the FIFO hold), whether or not
    /// they actually overtook another packet.
    pub reordered: u64,
    /// Packets held now: scheduled but not yet released by `poll_transmit`.
    pub in_queue: u64,
}

impl Stats {
    /// All drops: `dropped_loss + dropped_queue`.
    pub fn dropped(&self) -> u64 {
        self.dropped_loss + self.dropped_queue
    }

    /// Whether every copy is accounted for:
    /// `delivered + dropped + in_queue == received + duplicated`.
    pub fn is_balanced(&self) -> bool {
        self.delivered + self.dropped() + self.in_queue == self.received + self.duplicated
    }
}
