//! The slave's HTTP API (issue 5): the e-stop commands it takes (through a small bounded
//! ring the control loop drains each tick, as the master's console ring) and the loop's side
//! of the status it publishes — at 100 Hz at most, never waiting (see
//! [`teleop_api::publish`]).
//!
//! The mode is the master's to choose (it sends `ModeSwitch`; the slave follows at the
//! agreed sequence point), so `POST /api/mode` answers 409 and says to ask the master. An
//! e-stop here latches the slave and tells the master; a reset here clears the slave's own
//! latch only, never a master's: reset on the master to clear every latch.
//!
//! What the slave reports: the master→slave loss `loss_down` from sequence gaps (RTT, clock
//! offset and `loss_up` are the master's to measure: `null` here), its estimator, watchdog
//! and limits.

use super::config_file::SlaveFile;
use crate::api::{link_counts, ApiCommands, ApiFeed, Estimate, RoleStatus, SafetyCommand};
use crate::role::RoleApi;
use crate::{Exchange, Tick};
use teleop_api::status::{finite, LinkStatus, ModeState, SafetyStatus, Sample, WatchdogState};
use teleop_api::ApiError;
use teleop_control::model::Model;
use teleop_slave_core::core::{SlaveCore, SlaveSample, SlaveStatus};
use teleop_slave_core::safety::Watchdog;
use teleop_wire::{Message, Mode, SessionId};

/// A command for the slave's control loop: only the e-stop's (the mode is the master's).
pub type Command = SafetyCommand;

impl ApiCommands for Command {
    const SAFETY_DETAILS: [&'static str; 2] = [
        "e-stop latched on the slave (it holds) and sent to the master",
        "the slave's own e-stop latch cleared (a master's latch holds until reset on the master); then the robot waits for alignment",
    ];

    /// The mode is the master's to choose: 409, saying to ask the master.
    fn mode(mode: Mode) -> Result<(Self, String), ApiError> {
        Err(ApiError::Conflict(format!(
            "the slave follows the mode the master chooses: POST /api/mode {{\"mode\":\"{mode}\"}} to the master-station instead"
        )))
    }
}

impl RoleApi for LoopApi {
    type File = SlaveFile;
    type Command = Command;

    fn new(feed: ApiFeed, _settings: &SlaveFile) -> LoopApi {
        LoopApi {
            last_rx_us: None,
            feed,
        }
    }

    /// The session id is learnt from the master's Hello (see [`RoleApi::received`]).
    fn new_session(&mut self, session: u64, _id: SessionId) {
        self.last_rx_us = None;
        self.feed.new_session(session, None);
    }

    /// An envelope received from the master on the current session; `stream` when it came
    /// on the control stream (where the Hello with the session id travels).
    fn received(&mut self, now_us: u64, bytes: &[u8], stream: bool) {
        self.feed.publisher.received(now_us, bytes, None);
        self.last_rx_us = Some(now_us);
        if stream {
            if let Ok(env) = teleop_wire::decode(bytes) {
                if let Message::Hello(h) = env.body {
                    self.feed.session_id = Some(h.session_id.0);
                }
            }
        }
    }
}

/// The loop's side: the publisher and what the status needs beyond the core's.
pub struct LoopApi {
    feed: ApiFeed,
    last_rx_us: Option<u64>,
}

impl LoopApi {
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
        let due = self.feed.tick(tick);
        self.feed.count_wire(s.counters.wire);
        if !due {
            return;
        }
        let status = self.status(now, s, core, link_up, sample, exchange);
        self.feed.publish(now, status);
    }

    fn status(
        &self,
        now: u64,
        s: &SlaveStatus,
        core: &SlaveCore,
        link_up: bool,
        sample: &SlaveSample,
        exchange: &Exchange,
    ) -> RoleStatus {
        let wire = self.feed.wire_total();
        // The core counts the limits for the station's life (one core across sessions).
        let limits = s.limits;
        let model = match core.params().model {
            Model::Kv => "kv",
            Model::Hc => "hc",
        };
        let estimate = Estimate(s.estimate);
        let sample = estimate.sample(Sample {
            x_s_mm: finite(sample.x_mm),
            x_cmd_mm: finite(s.x_target_mm),
            f_s_n: finite(sample.force_n),
            ..Sample::empty(now as f64 * 1e-6, s.mode)
        });
        RoleStatus {
            mode: ModeState {
                requested: s.pending_mode.unwrap_or(s.mode).into(),
                active: s.mode.into(),
            },
            link: LinkStatus {
                loss_down: self.feed.publisher.loss(),
                newest_age_ms: self
                    .last_rx_us
                    .map(|t| now.saturating_sub(t) as f64 / 1000.0),
                ..link_counts(link_up && s.connected, wire, exchange)
            },
            estimator: estimate.status(
                Some(model.into()),
                finite(s.estimate.confidence),
                s.in_contact,
                s.updates,
            ),
            safety: SafetyStatus::new(
                match s.watchdog {
                    Watchdog::Waiting | Watchdog::Tracking => WatchdogState::Ok,
                    Watchdog::Holding => WatchdogState::Hold,
                    Watchdog::Retracting => WatchdogState::Retract,
                },
                s.latches,
                s.alignment,
                limits.force + limits.workspace + limits.speed,
                limits.watchdog_trips,
            ),
            sample,
            passivity: None,
        }
    }
}
