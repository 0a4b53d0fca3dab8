//! The station side of the HTTP API's commands, for either role: they are queued into the
//! loop's command ring (the one the master's console feeds too), so they reach the core
//! exactly as typed ones do. What each command answers, and the status each role
//! publishes, are the role's (`master::api`, `slave::api`).

use crate::config_file::StationFile;
use crate::{Exchange, Ring, Tick};
use std::sync::Arc;
use teleop_api::publish::{add_wire, Feed, Publisher};
use teleop_api::station::StationControl;
use teleop_api::status::{
    finite, EstimatorStatus, LinkStatus, ModeState, Role, SafetyStatus, Sample, SessionInfo, Status,
};
use teleop_api::ApiError;
use teleop_wire::{EstimateStatus, Mode, WireCounters};

/// The commands every station takes: latch its e-stop, clear it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyCommand {
    /// Latch the e-stop (and tell the peer).
    EStop,
    /// Clear the latch.
    Reset,
}

/// A role's loop commands, as the HTTP API takes them: each with the answer's detail.
pub trait ApiCommands: From<SafetyCommand> + Sized + Send + 'static {
    /// The answers' details to `POST /api/estop` and `POST /api/estop/reset`.
    const SAFETY_DETAILS: [&'static str; 2];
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
        self.push(SafetyCommand::EStop.into())?;
        Ok(C::SAFETY_DETAILS[0].into())
    }

    fn reset(&self) -> Result<String, ApiError> {
        self.push(SafetyCommand::Reset.into())?;
        Ok(C::SAFETY_DETAILS[1].into())
    }
}

/// The loop's side of the API both roles have: the publisher, and the number of the
/// session it publishes.
pub struct ApiFeed {
    /// Publishes the status at 100 Hz at most, never waiting ([`teleop_api::publish`]).
    pub publisher: Publisher,
    /// The session (connection) number, from 1; 0 before the first.
    pub session: u64,
    /// Which station publishes.
    role: Role,
    /// The current session's id, once known (`None` before).
    pub session_id: Option<u64>,
    /// The wire counters of the sessions before this one (each session's wire starts at 0).
    wire_before: WireCounters,
    /// The current session's wire counters, as of the last tick.
    wire_now: WireCounters,
}

/// What a role's status says in its own way; [`ApiFeed::status`] adds what every status
/// says alike.
pub struct RoleStatus {
    /// The feedback mode.
    pub mode: ModeState,
    /// The link (start from [`link_counts`]).
    pub link: LinkStatus,
    /// The contact model (see [`Estimate::status`]).
    pub estimator: EstimatorStatus,
    /// Watchdog, e-stop, limits.
    pub safety: SafetyStatus,
    /// The newest sample (see [`Estimate::sample`]).
    pub sample: Sample,
    /// The master's passivity observer (`None` on the slave).
    pub passivity: Option<teleop_api::status::PassivityStatus>,
}

/// The link's datagram counters, as both roles count them, around an unknown link: the
/// core's `wire` counters of every session so far, and the `exchange`'s, since the link
/// refuses invalid and stale datagrams before the core.
pub fn link_counts(connected: bool, wire: WireCounters, exchange: &Exchange) -> LinkStatus {
    let counters = exchange.counters();
    LinkStatus {
        connected,
        rtt_ms: None,
        clock_offset_ms: None,
        loss_down: None,
        loss_up: None,
        newest_age_ms: None,
        datagrams_sent: wire.sent,
        datagrams_received: wire.received,
        datagrams_dropped: wire.stale + counters.in_datagrams_dropped + counters.link_stale,
        invalid: wire.invalid + counters.link_invalid,
        handshakes_refused: counters.handshakes_refused,
        handshakes_retried: counters.handshakes_retried,
        takeovers: counters.takeovers,
        resource_errors: counters.resource_errors,
    }
}

/// The contact model's newest estimate, as the cores' statuses give it (NaN when unknown):
/// both the sample and the estimator status report it, non-finite values as `null`.
#[derive(Debug, Clone, Copy)]
pub struct Estimate(pub EstimateStatus);

impl Estimate {
    /// `sample` with the estimate.
    pub fn sample(&self, sample: Sample) -> Sample {
        let e = &self.0;
        Sample {
            k: finite(e.k),
            b: finite(e.b),
            n: finite(e.n),
            lambda: finite(e.lambda),
            e_est_n: finite(e.e_est_n),
            ..sample
        }
    }

    /// The estimator's status: the estimate of `model`, and what the role knows of it.
    pub fn status(
        &self,
        model: Option<String>,
        confidence: Option<f64>,
        in_contact: bool,
        updates: u64,
    ) -> EstimatorStatus {
        let e = &self.0;
        EstimatorStatus {
            model,
            k: finite(e.k),
            b: finite(e.b),
            n: finite(e.n),
            lambda: finite(e.lambda),
            e_est_n: finite(e.e_est_n),
            confidence,
            in_contact,
            updates,
        }
    }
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
                role,
                session_id: None,
                wire_before: WireCounters::default(),
                wire_now: WireCounters::default(),
            },
            feed,
        )
    }

    /// Session `session` begins.
    /// Session `session` begins, of id `id` when the role knows it (the slave learns it
    /// from the master's Hello later): the last session's wire counters join the total.
    pub fn new_session(&mut self, session: u64, id: Option<u64>) {
        self.session = session;
        self.session_id = id;
        self.wire_before = add_wire(self.wire_before, self.wire_now);
        self.wire_now = WireCounters::default();
        self.publisher.new_session();
    }

    /// The current session's wire counters (the core's), this tick.
    pub fn count_wire(&mut self, wire: WireCounters) {
        self.wire_now = wire;
    }

    /// The wire counters of every session so far.
    pub fn wire_total(&self) -> WireCounters {
        add_wire(self.wire_before, self.wire_now)
    }

    /// Every loop tick, first: the loop's timing. Whether a status is due this tick.
    pub fn tick(&mut self, tick: &Tick) -> bool {
        self.publisher
            .tick(tick.due_us + tick.late_us, tick.skipped);
        self.publisher.due(tick.due_us)
    }

    /// Publishes the status at `now_us` of the current session.
    pub fn publish(&mut self, now_us: u64, status: RoleStatus) {
        let session_id = self.session_id;
        let uptime_s = now_us as f64 * 1e-6;
        let status = Status {
            role: self.role,
            version: teleop_api::VERSION.into(),
            uptime_s,
            session: SessionInfo {
                number: self.session,
                id: session_id.map(|id| format!("{id:016x}")),
            },
            mode: status.mode,
            link: status.link,
            estimator: status.estimator,
            safety: status.safety,
            loop_timing: self.publisher.loop_status(),
            sample: status.sample,
            passivity: status.passivity,
        };
        self.publisher.publish(now_us, status);
    }
}
