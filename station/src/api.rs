//! The station side of the HTTP API's commands, for either role: they are queued into the
//! loop's command ring (the one the master's console feeds too), so they reach the core
//! exactly as typed ones do. What each command answers, and the status each role
//! publishes, are the role's (`master::api`, `slave::api`).

use crate::Ring;
use std::sync::Arc;
use teleop_api::ApiError;

/// The ring's capacity: commands are rare; a full ring means the loop is stuck.
pub const COMMAND_SLOTS: usize = 16;

/// Commands from HTTP, queued for the loop.
pub struct ApiControl<C> {
    /// The loop's command ring.
    pub commands: Arc<Ring<C>>,
}

impl<C> ApiControl<C> {
    /// Queues `c`; a full ring answers 503 (the loop is stuck).
    pub fn push(&self, c: C) -> Result<(), ApiError> {
        self.commands
            .try_push(c)
            .map_err(|_| ApiError::queue_full())
    }
}
