//! The station side of the HTTP API's commands, for either role: they are queued into the
//! loop's command ring (the one the master's console feeds too), so they reach the core
//! exactly as typed ones do. What each command answers, and the status each role
//! publishes, are the role's (`master::api`, `slave::api`).

use crate::config_file::StationFile;
use crate::Ring;
use std::sync::Arc;
use teleop_api::publish::{Feed, Publisher};
use teleop_api::station::StationControl;
use teleop_api::status::{Role, Status};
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

/// The loop's side of the API both roles have: the publisher, and the number of the
/// session it publishes.
pub struct ApiFeed {
    /// Publishes the status at 100 Hz at most, never waiting ([`teleop_api::publish`]).
    pub publisher: Publisher,
    /// The session (connection) number, from 1; 0 before the first.
    pub session: u64,
}

impl ApiFeed {
    /// The publisher of `role` for `settings`, and the feed for the server.
    pub fn new<F: StationFile>(role: Role, settings: &F) -> (ApiFeed, Feed) {
        let rate_hz = settings.rate_hz();
        let initial = Status::initial(role, settings.mode(), rate_hz);
        let (publisher, feed) = Publisher::new(rate_hz, initial);
        (
            ApiFeed {
                publisher,
                session: 0,
            },
            feed,
        )
    }

    /// Session `session` begins.
    pub fn new_session(&mut self, session: u64) {
        self.session = session;
        self.publisher.new_session();
    }
}
