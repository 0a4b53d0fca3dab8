//! What the model carries: any cloneable value that knows its size on the wire.

use std::rc::Rc;
use std::sync::Arc;

/// A packet the model can carry.
///
/// `Clone` is needed for duplication; [`wire_len`](Payload::wire_len) (bytes on the wire) feeds
/// the rate limit's serialisation delay. Implemented for the usual byte containers; implement
/// it for your own type to carry typed messages (the lab does) or to count header overhead.
pub trait Payload: Clone {
    /// Size of this packet on the wire, in bytes.
    fn wire_len(&self) -> usize;
}

impl Payload for Vec<u8> {
    fn wire_len(&self) -> usize {
        self.len()
    }
}

impl Payload for Box<[u8]> {
    fn wire_len(&self) -> usize {
        self.len()
    }
}

impl Payload for Arc<[u8]> {
    fn wire_len(&self) -> usize {
        self.len()
    }
}

impl Payload for Rc<[u8]> {
    fn wire_len(&self) -> usize {
        self.len()
    }
}

impl<const N: usize> Payload for [u8; N] {
    fn wire_len(&self) -> usize {
        N
    }
}

impl Payload for &[u8] {
    fn wire_len(&self) -> usize {
        self.len()
    }
}
