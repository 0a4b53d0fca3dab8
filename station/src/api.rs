//! The station side of the HTTP API's commands, for either role: they are queued into the
//! loop's command ring (the one the master's console feeds too), so they reach the core
//! exactly as typed ones do. What each command answers, and the status each role
//! publishes, are the role's (`master::api`, `slave::api`).

use crate::Ring;
use std::sync::Arc;
use teleop_api::station::StationControl;
use teleop_api::ApiError;
use teleop_wire::Mode;

/// A role's loop commands, as the HTTP API takes them: each with the answer's detail.
pub trait ApiCommands: Sized + Send + 'static {
    /// `POST /api/estop`.
    const ESTOP: (Self, &'static str);
    /// `POST /api/estop/reset`.
    const RESET: (Self, &'static str);
    /// `POST /api/mode`: the command and the detail, or why the station does not take it.
    fn mode(mode: Mode) -> Result<(Self, String), ApiError>;
}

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

impl<C: ApiCommands> StationControl for ApiControl<C> {
    fn request_mode(&self, mode: Mode) -> Result<String, ApiError> {
        let (c, detail) = C::mode(mode)?;
        self.push(c)?;
        Ok(detail)
    }

    fn estop(&self) -> Result<String, ApiError> {
        let (c, detail) = C::ESTOP;
        self.push(c)?;
        Ok(detail.into())
    }

    fn reset(&self) -> Result<String, ApiError> {
        let (c, detail) = C::RESET;
        self.push(c)?;
        Ok(detail.into())
    }
}
