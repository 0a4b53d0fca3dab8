//! What the link's integration tests share.

use teleop_wire::{Envelope, Message, PositionCommand};

/// A valid position command with sequence number `seq`, sent at `seq` ms.
pub fn command(seq: u64) -> Envelope {
    Envelope::new(
        seq,
        seq * 1_000,
        Message::PositionCommand(PositionCommand {
            x_mm: [seq as f64 * 0.01, 0.0, 1.0],
            xdot_mm_s: [0.0, 0.0, 2.0],
            model_version: None,
        }),
    )
}
