//! The slave's HTTP API (issue 5): the e-stop commands it takes (through a small bounded
//! ring the control loop drains each tick, as the master's console ring) and the loop's side
//! of the status it publishes — at 100 Hz at most, never waiting (see
//! [`teleop_api::publish`]).
//!
//! The mode is the master's to choose (it sends `ModeSwitch`; the slave follows at the
//! agreed sequence point), so `POST /api/mode` answers 409 and says to ask the master. An
//! e-stop here latches the slave and tells the master; a reset here clears the slave's
//! latch only (the protocol has no slave→master reset): reset on the master to clear both.
//!
//! What the slave reports: the master→slave loss `loss_down` from sequence gaps (RTT, clock
//! offset and `loss_up` are the master's to measure: `null` here), its estimator, watchdog
//! and limits.

use super::config_file::SlaveFile;
use crate::api::{ApiCommands, ApiFeed};
use crate::role::RoleApi;
use crate::{Exchange, Tick};
use teleop_api::publish::add_wire;
use teleop_api::status::{
    finite, EstimatorStatus, LinkStatus, ModeState, Role, SafetyStatus, Sample, SessionInfo,
    Status, WatchdogState,
};
use teleop_api::ApiError;
use teleop_control::model::Model;
use teleop_slave_core::core::{SlaveCore, SlaveSample, SlaveStatus};
use teleop_slave_core::safety::{LimitHits, Watchdog};
use teleop_wire::{EStopReason, Message, Mode, WireCounters};

/// A command for the slave's control loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Latch the e-stop (and tell the master).
    EStop,
    /// Clear the slave's latch.
    Reset,
}

impl ApiCommands for Command {
    const ESTOP: (Self, &'static str) = (
        Command::EStop,
        "e-stop latched on the slave (it holds) and sent to the master",
    );
    const RESET: (Self, &'static str) = (
        Command::Reset,
        "the slave's e-stop latch cleared; reset on the master to clear both",
    );

    /// The mode is the master's to choose: 409, saying to ask the master.
    fn mode(mode: Mode) -> Result<(Self, String), ApiError> {
        Err(ApiError::Conflict(format!(
            "the slave follows the mode the master chooses: POST /api/mode {{\"mode\":\"{mode}\"}} to the master-station instead"
        )))
    }
}

fn add_limits(a: LimitHits, b: LimitHits) -> LimitHits {
    LimitHits {
        force: a.force + b.force,
        workspace: a.workspace + b.workspace,
        speed: a.speed + b.speed,
        watchdog_trips: a.watchdog_trips + b.watchdog_trips,
    }
}

impl RoleApi for LoopApi {
    type File = SlaveFile;

    const ROLE: Role = Role::Slave;

    fn new(feed: ApiFeed, _settings: &SlaveFile) -> LoopApi {
        LoopApi {
            feed,
            session_id: None,
            base: Default::default(),
            last: Default::default(),
            last_rx_us: None,
        }
    }

    /// An envelope received from the master on the current session; `stream` when it came
    /// on the control stream (where the Hello with the session id travels).
    fn received(&mut self, now_us: u64, bytes: &[u8], stream: bool) {
        self.feed.publisher.received(now_us, bytes, None);
        self.last_rx_us = Some(now_us);
        if stream {
            if let Ok(env) = teleop_wire::decode(bytes) {
                if let Message::Hello(h) = env.body {
                    self.session_id = Some(h.session_id.0);
                }
            }
        }
    }
}

/// The loop's side: the publisher and what the status needs beyond the core's.
pub struct LoopApi {
    feed: ApiFeed,
    session_id: Option<u64>,
    /// Counters of the sessions before this one (each session has a fresh core).
    base: (WireCounters, LimitHits),
    last: (WireCounters, LimitHits),
    last_rx_us: Option<u64>,
}

impl LoopApi {
    /// A new session with a fresh core.
    pub fn new_session(&mut self, session: u64) {
        self.base = (
            add_wire(self.base.0, self.last.0),
            add_limits(self.base.1, self.last.1),
        );
        self.last = Default::default();
        self.session_id = None;
        self.last_rx_us = None;
        self.feed.new_session(session);
    }

    /// Every tick, after the sample and the actuation.
    pub fn tick(
        &mut self,
        tick: &Tick,
        s: &SlaveStatus,
        core: &SlaveCore,
        link_up: bool,
        sample: &SlaveSample,
        exchange: &Exchange,
    ) {
        let now = tick.due_us;
        self.feed.publisher.tick(now + tick.late_us, tick.skipped);
        self.last = (s.counters.wire, s.limits);
        if !self.feed.publisher.due(now) {
            return;
        }
        let status = self.status(now, s, core, link_up, sample, exchange);
        self.feed.publisher.publish(now, status);
    }

    fn status(
        &self,
        now: u64,
        s: &SlaveStatus,
        core: &SlaveCore,
        link_up: bool,
        sample: &SlaveSample,
        exchange: &Exchange,
    ) -> Status {
        let wire = add_wire(self.base.0, self.last.0);
        let limits = add_limits(self.base.1, self.last.1);
        let model = match core.params().model {
            Model::Kv => "kv",
            Model::Hc => "hc",
        };
        let t_s = now as f64 * 1e-6;
        let sample = Sample {
            x_s_mm: finite(sample.x_mm),
            x_cmd_mm: finite(s.x_target_mm),
            f_s_n: finite(sample.force_n),
            k: finite(s.k),
            b: finite(s.b),
            n: finite(s.n),
            lambda: finite(s.lambda),
            e_est_n: finite(s.e_est_n),
            ..Sample::empty(t_s, s.mode)
        };
        Status {
            role: Role::Slave,
            version: teleop_api::VERSION.into(),
            uptime_s: t_s,
            session: SessionInfo {
                number: self.feed.session,
                id: self.session_id.map(|id| format!("{id:016x}")),
            },
            mode: ModeState {
                requested: s.pending_mode.unwrap_or(s.mode).into(),
                active: s.mode.into(),
            },
            link: LinkStatus {
                connected: link_up && s.connected,
                rtt_ms: None,
                clock_offset_ms: None,
                loss_down: self.feed.publisher.loss(),
                loss_up: None,
                newest_age_ms: self
                    .last_rx_us
                    .map(|t| now.saturating_sub(t) as f64 / 1000.0),
                datagrams_sent: wire.sent,
                datagrams_received: wire.received,
                // The link refuses invalid and stale datagrams before the core: both counted.
                datagrams_dropped: wire.stale
                    + exchange.counters().in_datagrams_dropped
                    + exchange.counters().link_stale,
                invalid: wire.invalid + exchange.counters().link_invalid,
            },
            estimator: EstimatorStatus {
                model: Some(model.into()),
                k: finite(s.k),
                b: finite(s.b),
                n: finite(s.n),
                lambda: finite(s.lambda),
                e_est_n: finite(s.e_est_n),
                confidence: finite(s.confidence),
                in_contact: s.in_contact,
                updates: s.updates,
            },
            safety: SafetyStatus {
                watchdog: match s.watchdog {
                    Watchdog::Waiting | Watchdog::Tracking => WatchdogState::Ok,
                    Watchdog::Holding => WatchdogState::Hold,
                    Watchdog::Retracting => WatchdogState::Retract,
                },
                estop_latched: s.estop.is_some(),
                estop_reason: s.estop.map(|c| EStopReason::from(c).to_string()),
                limits_hit: limits.force + limits.workspace + limits.speed,
                watchdog_trips: limits.watchdog_trips,
            },
            loop_timing: self.feed.publisher.loop_status(),
            sample,
        }
    }
}
