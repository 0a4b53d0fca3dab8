//! The master's HTTP API (issue 5): the commands it takes (into the console's ring, so
//! they reach the core exactly as typed ones do) and the loop's side of the status it
//! publishes — at 100 Hz at most, never waiting (see [`teleop_api::publish`]).
//!
//! What the master reports: its own link view (RTT, clock offset, the slave→master loss
//! `loss_up` from sequence gaps; `loss_down` is the slave's to measure), the model it renders
//! as last received from the slave, the force fade as its watchdog (`hold` while the slave is
//! silent), device force saturations as `limits_hit`, every e-stop latch in force (its own and
//! what the slave reports) and, while the slave waits for alignment, the stylus's distance.

use super::config_file::MasterFile;
use super::console::Command;
use crate::api::{link_counts, ApiCommands, ApiFeed, Estimate, RoleStatus};
use crate::role::RoleApi;
use crate::{Exchange, Tick};
use teleop_api::status::{
    finite, LinkStatus, ModeState, PassivityStatus, SafetyStatus, Sample, WatchdogState,
};
use teleop_api::ApiError;
use teleop_master_core::core::{MasterCore, MasterStatus};
use teleop_wire::{ContactParams, Message, Mode, SessionId};

impl ApiCommands for Command {
    const SAFETY_DETAILS: [&'static str; 2] = [
        "e-stop latched on the master and sent to the slave",
        "every e-stop latch cleared, on the master and on the slave; the slave waits for the stylus to come within its align_mm, then follows",
    ];

    fn mode(mode: Mode) -> Result<(Self, String), ApiError> {
        let detail = format!(
            "the master asks the slave for {mode}; both switch at an agreed sequence point"
        );
        Ok((Command::Mode(mode), detail))
    }
}

impl RoleApi for LoopApi {
    type File = MasterFile;
    type Command = Command;

    fn new(feed: ApiFeed, settings: &MasterFile) -> LoopApi {
        LoopApi {
            feed,
            stale: false,
            watchdog_trips: 0,
            limits_hit: 0,
            updates: 0,
            slave_force_n: None,
            rtt_us: None,
            offset_us: None,
            stale_after_ms: settings.station.stale_after_ms,
        }
    }

    fn new_session(&mut self, session: u64, id: SessionId) {
        self.slave_force_n = None;
        self.offset_us = None;
        self.feed.new_session(session, Some(id.0));
    }

    /// An envelope received from the slave on the current session.
    fn received(&mut self, now_us: u64, bytes: &[u8], _stream: bool) {
        self.feed.publisher.received(now_us, bytes, self.offset_us);
        if let Ok(env) = teleop_wire::decode(bytes) {
            match env.body {
                Message::ParameterUpdate(_) => self.updates += 1,
                Message::ForceSample(f) => self.slave_force_n = Some(f.force_n),
                _ => {}
            }
        }
    }
}

/// The loop's side: the publisher and what the status needs beyond the core's.
pub struct LoopApi {
    feed: ApiFeed,
    stale: bool,
    watchdog_trips: u64,
    limits_hit: u64,
    updates: u64,
    slave_force_n: Option<f64>,
    rtt_us: Option<u64>,
    offset_us: Option<i64>,
    stale_after_ms: f64,
}

impl LoopApi {
    /// Every tick, after the force was rendered: `requested_n` is what the core asked for
    /// (`None` without a force this tick), `felt_n` what the device exerts.
    #[allow(clippy::too_many_arguments)]
    pub fn tick(
        &mut self,
        tick: &Tick,
        s: &MasterStatus,
        core: &MasterCore,
        link_up: bool,
        stylus_mm: f64,
        requested_n: Option<f64>,
        felt_n: f64,
        exchange: &Exchange,
    ) {
        let now = tick.due_us;
        let due = self.feed.tick(tick);
        self.feed.count_wire(s.counters.wire);
        self.offset_us = s.clock_offset_us;
        if requested_n.is_some_and(|r| (r - felt_n).abs() > 1e-9) {
            self.limits_hit += 1;
        }
        let stale = s.connected && s.link_age_ms.is_none_or(|a| a > self.stale_after_ms);
        if stale && !self.stale {
            self.watchdog_trips += 1;
        }
        self.stale = stale;
        if s.rtt_us.is_some() && s.rtt_us != self.rtt_us {
            if let Some(rtt) = s.rtt_us {
                self.feed.publisher.observe_rtt(rtt as f64 * 1e-6);
            }
        }
        self.rtt_us = s.rtt_us;
        if !due {
            return;
        }
        let status = self.status(now, s, core, link_up, stylus_mm, felt_n, exchange);
        self.feed.publish(now, status);
    }

    #[allow(clippy::too_many_arguments)]
    fn status(
        &self,
        now: u64,
        s: &MasterStatus,
        core: &MasterCore,
        link_up: bool,
        stylus_mm: f64,
        felt_n: f64,
        exchange: &Exchange,
    ) -> RoleStatus {
        let wire = self.feed.wire_total();
        let params = core.params();
        let model = params.map(|p| match p.params {
            ContactParams::Kv { .. } => "kv".to_owned(),
            ContactParams::Hc { .. } => "hc".to_owned(),
        });
        let rtt_ms = s.rtt_us.map(|r| r as f64 / 1000.0);
        let estimate = Estimate(s.estimate);
        let sample = estimate.sample(Sample {
            t_s: now as f64 * 1e-6,
            x_m_mm: finite(stylus_mm),
            f_m_n: finite(felt_n),
            f_s_n: self.slave_force_n,
            rtt_ms,
            ..Sample::empty(now as f64 * 1e-6, s.active_mode)
        });
        RoleStatus {
            mode: ModeState {
                requested: s.requested_mode.into(),
                active: s.active_mode.into(),
            },
            link: LinkStatus {
                rtt_ms,
                clock_offset_ms: s.clock_offset_us.map(|o| o as f64 / 1000.0),
                loss_up: self.feed.publisher.loss(),
                newest_age_ms: s.link_age_ms,
                ..link_counts(link_up && s.connected, wire, exchange)
            },
            estimator: estimate.status(
                model,
                params.map(|p| p.confidence),
                params.is_some_and(|p| p.valid),
                self.updates,
            ),
            safety: SafetyStatus::new(
                if self.stale {
                    WatchdogState::Hold
                } else {
                    WatchdogState::Ok
                },
                s.latches,
                s.alignment,
                self.limits_hit,
                self.watchdog_trips,
            ),
            sample,
            passivity: Some(PassivityStatus {
                energy_j: s.energy_mj * 1e-3,
                tank_j: s.tank_mj * 1e-3,
                deferred_ticks: s.counters.tank_deferred,
            }),
        }
    }
}
