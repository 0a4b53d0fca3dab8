//! The packet both test modules of the model hand in.

use crate::payload::Payload;

/// A test packet: its sequence number, when it was handed in, its size.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Pkt {
    pub(super) seq: u64,
    pub(super) sent_us: u64,
    pub(super) len: usize,
}

impl Payload for Pkt {
    fn wire_len(&self) -> usize {
        self.len
    }
}
