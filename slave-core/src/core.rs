//! `SlaveCore`: the slave station's sans-IO state machine.
//!
//! Call order (as quinn-proto documents its own): feed every received datagram with
//! [`SlaveCore::handle_datagram`] and control-stream message with
//! [`SlaveCore::handle_stream`] as they arrive; at every sensor sample (200 Hz) call
//! [`SlaveCore::handle_sample`]; then drain [`SlaveCore::poll_transmit`] and apply
//! [`SlaveCore::poll_actuation`] and [`SlaveCore::poll_event`]. Time is always an argument (µs
//! on one monotonic clock); the core reads no clock and opens no socket, so the live binary and
//! the virtual-time lab drive the same code.
//!
//! Time alone moves the command watchdog: [`SlaveCore::handle_timeout`], due at
//! [`SlaveCore::poll_timeout`] (`handle_sample` steps it too).
//!
//! Sessions: [`SlaveCore::new`] makes a core whose one session is live at once (the lab's
//! trials). A shell that accepts reconnections keeps one core for the station's lifetime and
//! calls [`SlaveCore::handle_connected`] / [`SlaveCore::handle_disconnected`]: only the
//! session's wire state restarts (sequence numbers, newest-wins, the commands and a pending mode
//! switch of the old session, the publisher); the robot side (filters, contact, estimator,
//! target, the watchdog's clock, the e-stop latches) carries on, and the safety state (the
//! latches, the alignment) is re-sent.
//!
//! E-stop and re-engagement (docs/ARCHITECTURE.md#e-stop-and-re-engagement): the slave keeps
//! each latch with its origin ([`Latches`]): the master's (its `EStop`), and its own
//! ([`SlaveCore::estop`], the force limit). While any holds, no command moves the robot. A
//! `Reset` from the master clears every latch; the slave's own [`SlaveCore::reset`] clears
//! only its own, never the master's. After any reset, a watchdog hold or a new session the
//! robot holds until the stylus is within `align_mm` of it ([`Engagement`]), then follows at
//! the speed limit. Every change goes upstream as a [`SafetyState`].
//!
//! Stopping: when the station stops, the shell calls [`SlaveCore::handle_shutdown`] and sends
//! the robot the hold it gives ([`SlaveCore::poll_actuation`]), the station's last command.
//!
//! Every target it gives lies inside `[safety] workspace_mm`, the first one too: a tool first
//! seen outside the workspace is sent to the workspace's nearest edge.

use crate::config::SlaveConfig;
use crate::engage::Engagement;
use crate::event::{LimitKind, SlaveEvent};
use crate::guard::guarded_goal;
use crate::publish::Publisher;
use crate::safety::{limit_target, LimitHits, Watchdog};
use serde::Serialize;
use teleop_control::contact::ContactDetector;
use teleop_control::estimator::{Estimate, Estimator, Sample};
use teleop_control::filter::FilterBank;
use teleop_control::model::{Model, Params};
use teleop_control::wave::WaveTransform;
use teleop_control::wave_hold::WaveHold;
use teleop_control::ConfigError;
use teleop_wire::validate::POSITION_MM;
pub use teleop_wire::Transmit;
use teleop_wire::{
    Alignment, Channel, ContactParams, EStop, EStopOrigin, EStopReason, EstimateStatus,
    ForceSample, Heartbeat, HeartbeatEcho, Latches, Message, Mode, ModeAck, ModeSwitch,
    ParameterUpdate, Role, SafetyState, Session, SessionId, WaveDirection, WaveVariable,
    WireCounters, TOOL_AXIS,
};

/// One sensor sample of the robot along the tool axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlaveSample {
    /// Tool position along the axis, mm, in the shared frame (positive into the tissue).
    pub x_mm: f64,
    /// Tool velocity, mm/s.
    pub xdot_mm_s: f64,
    /// Measured contact force, N (compressive positive).
    pub force_n: f64,
}

/// What the robot should do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlaveActuation {
    /// Position target for the robot's position loop, mm (finite, within the limits).
    pub x_target_mm: f64,
    /// Velocity command for the robot's velocity loop, mm/s, added to the position loop's
    /// output (`teleop_sim::robot::SlaveRobot::step_velocity`): in wave mode, while the
    /// commands are followed, the wave-derived velocity (the target's own rate of change, so
    /// the position loop only corrects what the velocity loop missed); 0 in every other mode
    /// and whenever the target holds.
    pub xdot_mm_s: f64,
}

impl SlaveActuation {
    /// A position target held still (no velocity command).
    pub fn hold(x_target_mm: f64) -> Self {
        SlaveActuation {
            x_target_mm,
            xdot_mm_s: 0.0,
        }
    }
}

/// Counters of the link as seen by the core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct SlaveCounters {
    /// What crossed the wire: received, invalid, stale, sent.
    pub wire: WireCounters,
    /// Envelopes of a kind the slave does not accept from the master (dropped).
    pub unexpected: u64,
    /// Sensor samples with a non-finite value (ignored; the target holds).
    pub invalid_samples: u64,
    /// Parameter updates sent.
    pub parameter_updates: u64,
}

/// A snapshot for status pages and records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlaveStatus {
    /// The active mode.
    pub mode: Mode,
    /// A mode switch waiting for its sequence point.
    pub pending_mode: Option<Mode>,
    /// Whether a Hello has been received.
    pub connected: bool,
    /// The tool is in contact.
    pub in_contact: bool,
    /// The detected surface, mm.
    pub surface_mm: Option<f64>,
    /// The estimate (the estimator's parameters, λ and e_est of its last sample, the
    /// model confidence in [0, 1]).
    #[serde(flatten)]
    pub estimate: EstimateStatus,
    /// Estimator updates so far.
    pub updates: u64,
    /// Watchdog state.
    pub watchdog: Watchdog,
    /// E-stop reason while latched (the master's latch first, then the slave's own).
    pub estop: Option<u16>,
    /// Every latch that holds, by origin.
    pub latches: Latches,
    /// Whether the commands move the robot, or it waits for alignment.
    pub engagement: Engagement,
    /// While waiting for alignment: how far the newest fresh command is from the held
    /// target, and the distance that re-engages.
    pub alignment: Option<Alignment>,
    /// The robot's position target, mm.
    pub x_target_mm: f64,
    /// Limit events.
    pub limits: LimitHits,
    /// Link counters.
    pub counters: SlaveCounters,
}

/// The slave station's core.
#[derive(Debug, Clone)]
pub struct SlaveCore {
    cfg: SlaveConfig,
    session: Session<SlaveEvent>,
    dt_s: f64,
    actuation: Option<SlaveActuation>,
    counters: SlaveCounters,
    // Commands.
    /// When the watchdog's age counts from, µs: the newest valid command's arrival — or, when
    /// the last latch clears long after it, the moment that starts the watchdog over at its
    /// hold (see `released`).
    watch_from_us: Option<u64>,
    command_x_mm: Option<f64>,
    /// The received wave u, resampled passively (box average, energy-preserving hold).
    wave_u: WaveHold,
    /// The master's position the newest wave u carries, mm.
    wave_x_m_mm: Option<f64>,
    /// The master port's energy budget the newest wave u carries, mJ.
    wave_master_mj: f64,
    latest_down_seq: u64,
    /// The newest command says the master renders a model (the first-contact guard is off).
    master_renders_model: bool,
    /// The first-contact guard held the target back at the last sample.
    guarding: bool,
    // Mode.
    mode: Mode,
    pending: Option<ModeSwitch>,
    // Estimation.
    filter: FilterBank,
    contact: ContactDetector,
    estimator: Estimator,
    last_estimate: Option<Estimate>,
    e_abs_avg_n: f64,
    publisher: Publisher,
    // Wave variables.
    wave: WaveTransform,
    /// This sample's u (as resampled) and v (as sent).
    wave_uv: (f64, f64),
    /// The slave's wave-energy balance this session, E_s = Σ (u² − v²)/2 Δt, mJ: what the
    /// channel delivered into the slave side, net, while it followed the wave.
    wave_energy_mj: f64,
    // Safety.
    target_mm: Option<f64>,
    watchdog: Watchdog,
    latches: Latches,
    engagement: Engagement,
    /// The safety state last sent upstream this session.
    reported: Option<SafetyState>,
    limits: LimitHits,
    retract_goal_mm: Option<f64>,
    // Lifecycle.
    commanded: bool,
    limiting: [bool; 3],
    stopping: bool,
}

impl SlaveCore {
    /// A core over `session`, after validating `cfg` ([`teleop_wire::SessionCore::new`], `idle`).
    /// An idle core's watchdog waits (holds) until the first command.
    fn build(cfg: SlaveConfig, session: Session<SlaveEvent>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let dt_s = 1.0 / cfg.rate_hz;
        Ok(SlaveCore {
            filter: FilterBank::coherent(cfg.filter_hz, cfg.rate_hz)?,
            contact: ContactDetector::new(cfg.contact_config())?,
            estimator: Self::estimator(&cfg, SlaveConfig::model_for(cfg.mode))?,
            publisher: Publisher::new(cfg.uplink),
            wave: WaveTransform::new(cfg.wave_b)?,
            wave_u: Self::wave_hold(&cfg),
            mode: cfg.mode,
            cfg,
            session,
            dt_s,
            actuation: None,
            counters: SlaveCounters::default(),
            watch_from_us: None,
            command_x_mm: None,
            wave_x_m_mm: None,
            wave_master_mj: 0.0,
            latest_down_seq: 0,
            master_renders_model: false,
            guarding: false,
            pending: None,
            last_estimate: None,
            e_abs_avg_n: 0.0,
            wave_uv: (0.0, 0.0),
            wave_energy_mj: 0.0,
            target_mm: None,
            watchdog: Watchdog::Waiting,
            latches: Latches::NONE,
            engagement: Engagement::Following,
            reported: None,
            limits: LimitHits::default(),
            retract_goal_mm: None,
            commanded: false,
            limiting: [false; 3],
            stopping: false,
        })
    }

    // ---- lifecycle ----------------------------------------------------------------------

    /// A new session with the master is up: restarts the wire (sequence numbers, newest-wins,
    /// counters), forgets the old session's commands, wave variable and pending mode switch
    /// (their sequence numbers mean nothing now) and restarts the publisher (the first
    /// parameters go out at once); re-sends its own latched e-stop and the safety state. The
    /// watchdog keeps its clock: it holds or retracts until the new session's first command;
    /// a robot that has followed commands before waits for alignment.
    pub fn handle_connected(&mut self, now_us: u64, session: SessionId) {
        self.command_x_mm = None;
        self.master_renders_model = false;
        self.wave_u.reset();
        self.wave_x_m_mm = None;
        self.wave_master_mj = 0.0;
        self.wave_energy_mj = 0.0;
        self.latest_down_seq = 0;
        self.commanded = false;
        self.pending = None;
        self.publisher = Publisher::new(self.cfg.uplink);
        self.session.connect(session);
        if self.watchdog != Watchdog::Waiting {
            self.disengage();
        }
        if let Some(reason) = self.latches.slave {
            self.session
                .send(now_us, Channel::Stream, Message::EStop(EStop { reason }));
        }
        self.reported = None;
        self.announce(now_us);
    }

    /// The session ended: queued messages are dropped and nothing is sent until the next
    /// [`SlaveCore::handle_connected`]. The watchdog holds, then retracts.
    pub fn handle_disconnected(&mut self, _now_us: u64) {
        self.session.disconnect();
    }

    /// The station is stopping: the target holds where it is from now on, whatever commands
    /// still arrive, and the hold is the next [`SlaveCore::poll_actuation`] (none before the
    /// first sample: the robot was never commanded).
    pub fn handle_shutdown(&mut self, _now_us: u64) {
        self.stopping = true;
        if let Some(t) = self.target_mm {
            self.actuation = Some(SlaveActuation::hold(t));
        }
    }

    /// Time passes: the command watchdog. Idempotent at one `now_us`;
    /// [`SlaveCore::handle_sample`] runs it too.
    pub fn handle_timeout(&mut self, now_us: u64) {
        self.step_watchdog(now_us);
    }

    /// The watchdog state at `now_us`, counting trips (not while a latch holds: the master
    /// sends no commands then) and announcing changes; a hold disengages the robot.
    fn step_watchdog(&mut self, now_us: u64) -> Watchdog {
        let watchdog = self.watchdog_at(now_us);
        if self.watchdog == Watchdog::Tracking
            && watchdog != Watchdog::Tracking
            && !self.latches.any()
        {
            self.limits.watchdog_trips += 1;
        }
        if watchdog != Watchdog::Retracting {
            self.retract_goal_mm = None;
        }
        if watchdog != self.watchdog {
            self.session.event(SlaveEvent::Watchdog {
                from: self.watchdog,
                to: watchdog,
            });
        }
        self.watchdog = watchdog;
        if matches!(watchdog, Watchdog::Holding | Watchdog::Retracting) {
            self.disengage();
        }
        watchdog
    }

    fn watchdog_at(&self, now_us: u64) -> Watchdog {
        let age_ms = self
            .watch_from_us
            .map(|t| now_us.saturating_sub(t) as f64 / 1000.0);
        Watchdog::from_age(&self.cfg.safety, age_ms)
    }

    /// The hold of the received u: each counts for the time since the one before, at most
    /// four of the master's periods.
    fn wave_hold(cfg: &SlaveConfig) -> WaveHold {
        WaveHold::new(cfg.wave_u_period_s, 4.0 * cfg.wave_u_period_s)
    }

    fn estimator(cfg: &SlaveConfig, model: Model) -> Result<Estimator, ConfigError> {
        Estimator::new(cfg.estimator_config(model, cfg.forgetting()?))
    }

    // ---- inputs -------------------------------------------------------------------------

    fn receive(&mut self, now_us: u64, bytes: &[u8], channel: Channel) {
        let Some(env) = self.session.receive(bytes, channel) else {
            return;
        };
        match env.body {
            Message::PositionCommand(c) => {
                self.command_x_mm = Some(c.x_mm[TOOL_AXIS]);
                self.master_renders_model = c.model_version.is_some();
                self.command_arrived(now_us, env.seq);
            }
            Message::WaveVariable(w) if w.direction == WaveDirection::U => {
                self.wave_u.push(env.sent_us, w.value);
                self.wave_x_m_mm = Some(w.x_mm);
                self.wave_master_mj = w.integral;
                self.command_arrived(now_us, env.seq);
            }
            Message::Hello(h) if h.role == Role::Master => {
                self.session.peer_hello();
                self.session.send_hello(now_us, Role::Slave);
            }
            Message::ModeSwitch(ms) => {
                self.pending = Some(ms);
                self.session.event(SlaveEvent::ModeRequested {
                    mode: ms.mode,
                    at_seq: ms.at_seq,
                });
            }
            Message::EStop(e) => self.latch(now_us, Role::Master, e.reason),
            Message::Reset => self.clear(now_us, &[Role::Master, Role::Slave]),
            Message::Heartbeat(hb) => self.session.send(
                now_us,
                Channel::Stream,
                Message::Heartbeat(Heartbeat {
                    t_send_us: now_us,
                    echo: Some(HeartbeatEcho {
                        t_echo_us: hb.t_send_us,
                        t_recv_us: now_us,
                    }),
                }),
            ),
            _ => self.counters.unexpected += 1,
        }
    }

    fn command_arrived(&mut self, now_us: u64, seq: u64) {
        self.watch_from_us = Some(now_us);
        self.commanded = true;
        self.latest_down_seq = self.latest_down_seq.max(seq);
    }

    /// Latches the slave's own e-stop (HTTP, a hardware button, the force limit) and tells
    /// the master.
    pub fn estop(&mut self, now_us: u64, reason: EStopReason) {
        if self.latches.slave.is_none() {
            self.session
                .send(now_us, Channel::Stream, Message::EStop(EStop { reason }));
        }
        self.latch(now_us, Role::Slave, reason);
    }

    /// The slave's own reset (HTTP, the station's console): clears the slave's own latch
    /// only. A master's latch holds until the master's operator resets it there.
    pub fn reset(&mut self, now_us: u64) {
        self.clear(now_us, &[Role::Slave]);
    }

    /// Where a latch raised by `role` comes from, as this station says it.
    fn origin(role: Role) -> EStopOrigin {
        match role {
            Role::Slave => EStopOrigin::Local,
            Role::Master => EStopOrigin::Peer,
        }
    }

    fn latch(&mut self, now_us: u64, origin: Role, reason: EStopReason) {
        if self.latches.latch(origin, reason) {
            self.session.event(SlaveEvent::EStopLatched {
                reason,
                origin: Self::origin(origin),
            });
        }
        self.disengage();
        self.announce(now_us);
    }

    /// Clears the latches of `origins`; once none holds, the watchdog starts over
    /// ([`SlaveCore::released`]) and the robot waits for alignment.
    fn clear(&mut self, now_us: u64, origins: &[Role]) {
        let was = self.latches.any();
        for &origin in origins {
            if self.latches.clear(origin) {
                self.session.event(SlaveEvent::EStopCleared {
                    origin: Self::origin(origin),
                });
            }
        }
        if was && !self.latches.any() {
            self.session.event(SlaveEvent::EStopReset);
            self.released(now_us);
        }
        self.announce(now_us);
    }

    /// The last latch cleared at `now_us`. The master sent no commands while it held, so the
    /// watchdog, if the commands are stale, starts over at its hold: the robot holds until a
    /// command comes, and retracts if none comes within `retract_after_ms − hold_after_ms`
    /// (not at once, as the silence since the latch would say).
    fn released(&mut self, now_us: u64) {
        let Some(t) = self.watch_from_us else { return };
        if self.watchdog_at(now_us) != Watchdog::Tracking {
            let hold_us = (self.cfg.safety.hold_after_ms * 1000.0).ceil() as u64;
            self.watch_from_us = Some(t.max(now_us.saturating_sub(hold_us + 1)));
        }
    }

    /// Stops following: the target holds until the stylus is aligned with it again.
    fn disengage(&mut self) {
        if let (Engagement::Following, Some(hold_mm)) = (self.engagement, self.target_mm) {
            self.engagement = Engagement::Aligning;
            self.session.event(SlaveEvent::Aligning { hold_mm });
        }
    }

    /// Sends the safety state upstream when it changed since it was last sent this session
    /// (the held position by more than 0.05 mm: it moves only while retracting).
    fn announce(&mut self, now_us: u64) {
        let state = SafetyState {
            latches: self.latches,
            hold_mm: match self.engagement {
                Engagement::Aligning => self
                    .target_mm
                    .map(|t| t.clamp(POSITION_MM.min, POSITION_MM.max)),
                Engagement::Following => None,
            },
            align_mm: self.cfg.safety.align_mm,
        };
        let same = self.reported.is_some_and(|r| {
            r.latches == state.latches
                && match (r.hold_mm, state.hold_mm) {
                    (Some(a), Some(b)) => (a - b).abs() <= 0.05,
                    (a, b) => a.is_none() && b.is_none(),
                }
        });
        if !same {
            self.reported = Some(state);
            self.session
                .send(now_us, Channel::Stream, Message::SafetyState(state));
        }
    }

    /// One sensor sample: filter, detect contact, estimate, publish, and choose the target.
    pub fn handle_sample(&mut self, now_us: u64, s: SlaveSample) {
        if !(s.x_mm.is_finite() && s.xdot_mm_s.is_finite() && s.force_n.is_finite()) {
            self.counters.invalid_samples += 1;
            if let Some(t) = self.target_mm {
                self.actuation = Some(SlaveActuation::hold(t));
            }
            return;
        }
        self.apply_pending_mode(now_us);
        let (estimate, surface) = self.estimate(&s);
        // This sample's u, resampled from what arrived since the last; the matched slave's v
        // carries the measured force back.
        self.wave_uv = (self.wave_u.take(self.dt_s), self.wave.slave_v(s.force_n));
        self.publish(now_us, &s, estimate, surface);
        self.actuate(now_us, &s, surface);
    }

    fn apply_pending_mode(&mut self, now_us: u64) {
        let Some(ms) = self.pending else { return };
        if self.latest_down_seq < ms.at_seq && self.commanded {
            return;
        }
        self.pending = None;
        if SlaveConfig::model_for(ms.mode) != SlaveConfig::model_for(self.mode) {
            // A new model starts from the thesis's initial values.
            self.estimator =
                Self::estimator(&self.cfg, SlaveConfig::model_for(ms.mode)).expect("validated");
            self.last_estimate = None;
            self.e_abs_avg_n = 0.0;
        }
        if ms.mode != self.mode {
            self.session.event(SlaveEvent::ModeChanged {
                from: self.mode,
                to: ms.mode,
            });
        }
        self.mode = ms.mode;
        // Upstream messages from the next sequence number on reflect the new mode.
        let at_seq = self.session.wire().next_seq() + 1;
        self.session.send(
            now_us,
            Channel::Stream,
            Message::ModeAck(ModeAck {
                mode: ms.mode,
                at_seq,
            }),
        );
    }

    fn estimate(&mut self, s: &SlaveSample) -> (Option<Estimate>, Option<f64>) {
        let f = self.filter.filter(&Sample {
            x_mm: s.x_mm,
            xdot_mm_s: s.xdot_mm_s,
            force_n: s.force_n,
        });
        let was_in_contact = self.contact.in_contact();
        let in_contact = self.contact.step(f.x_mm, f.force_n);
        let surface = self.contact.surface_mm();
        if in_contact != was_in_contact {
            self.session.event(if in_contact {
                SlaveEvent::Contact {
                    surface_mm: surface,
                }
            } else {
                SlaveEvent::ContactReleased
            });
        }
        if let (true, Some(surface)) = (in_contact, surface) {
            let e = self.estimator.step(&Sample {
                x_mm: f.x_mm - surface,
                ..f
            });
            if e.updated {
                let a = (self.dt_s / self.cfg.confidence_window_s).min(1.0);
                self.e_abs_avg_n += a * (e.e_est_n.abs() - self.e_abs_avg_n);
            }
            self.last_estimate = Some(e);
            return (Some(e), surface.into());
        }
        (None, surface)
    }

    /// Confidence in [0, 1]: zero until the model has `min_updates` updates and a surface,
    /// then (e_bad − ē)/(e_bad − e_good) with ē the running mean of |e_est|.
    fn confidence(&self, surface: Option<f64>) -> f64 {
        if surface.is_none() || self.estimator.updates() < u64::from(self.cfg.min_updates) {
            return 0.0;
        }
        let (good, bad) = (self.cfg.confidence_good_n, self.cfg.confidence_e_n);
        ((bad - self.e_abs_avg_n) / (bad - good)).clamp(0.0, 1.0)
    }

    fn publish(
        &mut self,
        now_us: u64,
        s: &SlaveSample,
        _estimate: Option<Estimate>,
        surface: Option<f64>,
    ) {
        let params = self.estimator.params();
        let confidence = self.confidence(surface);
        // A model exists once there is a surface and enough updates; how far to trust it is
        // the confidence (which `auto` blends by).
        let valid =
            surface.is_some() && self.estimator.updates() >= u64::from(self.cfg.min_updates);
        let surface_mm = surface.unwrap_or(0.0);
        if self
            .publisher
            .should_send(now_us, &params, surface_mm, valid)
        {
            let (lambda, e_est_n) = self
                .last_estimate
                .map_or((1.0, 0.0), |e| (e.lambda, e.e_est_n));
            let update = ParameterUpdate {
                params: contact_params(&params),
                surface_mm,
                lambda,
                e_est_n: e_est_n.clamp(-1000.0, 1000.0),
                confidence,
                valid,
                sample_us: now_us,
            };
            self.counters.parameter_updates += 1;
            self.session
                .send(now_us, Channel::Datagram, Message::ParameterUpdate(update));
        }
        let wave_needed =
            self.mode == Mode::Wave || (self.mode == Mode::Auto && confidence < 0.999);
        match self.mode {
            Mode::Direct | Mode::Spring => self.session.send(
                now_us,
                Channel::Datagram,
                Message::ForceSample(ForceSample {
                    force_n: s.force_n,
                    x_s_mm: s.x_mm,
                    xdot_s_mm_s: s.xdot_mm_s,
                }),
            ),
            _ if wave_needed => {
                let v = self.wave_uv.1;
                self.session.send(
                    now_us,
                    Channel::Datagram,
                    Message::WaveVariable(WaveVariable {
                        direction: WaveDirection::V,
                        value: v.clamp(-1e5, 1e5),
                        integral: 0.0,
                        x_mm: s.x_mm,
                        b_n_s_mm: self.wave.b,
                    }),
                )
            }
            _ => {}
        }
    }

    fn actuate(&mut self, now_us: u64, s: &SlaveSample, surface: Option<f64>) {
        let [lo, hi] = self.cfg.safety.workspace_mm;
        let target = *self.target_mm.get_or_insert(s.x_mm.clamp(lo, hi));
        let watchdog = self.step_watchdog(now_us);
        if s.force_n > self.cfg.safety.force_estop_n {
            self.estop(now_us, EStopReason::ForceLimit);
        }
        let latched = self.latches.any();
        let distance_mm = self.command_distance_mm(watchdog, target);
        let engagement = self.engagement.step(
            latched || matches!(watchdog, Watchdog::Holding | Watchdog::Retracting),
            distance_mm,
            self.cfg.safety.align_mm,
        );
        match (self.engagement, engagement) {
            (Engagement::Following, Engagement::Aligning) => self.disengage(),
            (Engagement::Aligning, Engagement::Following) => {
                self.engagement = engagement;
                self.session.event(SlaveEvent::Engaged {
                    distance_mm: distance_mm.unwrap_or(0.0),
                });
            }
            _ => {}
        }
        let following = self.engagement.following();
        self.guarding = false;
        let wave_following = self.mode == Mode::Wave
            && watchdog == Watchdog::Tracking
            && following
            && !latched
            && !self.stopping;
        let goal = if latched || self.stopping {
            target
        } else {
            match watchdog {
                Watchdog::Waiting | Watchdog::Holding => target,
                Watchdog::Retracting => {
                    let clearance = self.cfg.safety.retract_clearance_mm;
                    *self.retract_goal_mm.get_or_insert(match surface {
                        Some(surface) => (surface - clearance).min(target),
                        None => target,
                    })
                }
                Watchdog::Tracking if !following => target,
                Watchdog::Tracking if self.mode == Mode::Wave => self.wave_goal(s, target),
                Watchdog::Tracking => {
                    // The first-contact guard (`crate::guard`): no deeper past the surface
                    // while the master renders no model.
                    let (goal, guarding) = guarded_goal(
                        self.command_x_mm.unwrap_or(target),
                        target,
                        self.mode,
                        surface,
                        self.master_renders_model,
                        self.cfg.safety.contact_guard_mm,
                    );
                    self.guarding = guarding;
                    goal
                }
            }
        };
        if wave_following {
            // The channel delivered (u² − v²)/2 into the slave side over the sample.
            let (u, v) = self.wave_uv;
            self.wave_energy_mj += 0.5 * (u * u - v * v) * self.dt_s;
        }
        let before = self.limits;
        let new_target = limit_target(
            &self.cfg.safety,
            target,
            goal,
            s.force_n,
            self.dt_s,
            &mut self.limits,
        );
        self.announce_limits(before);
        self.target_mm = Some(new_target);
        self.actuation = Some(SlaveActuation {
            x_target_mm: new_target,
            // The velocity loop tracks the target's motion, limits and all.
            xdot_mm_s: if wave_following {
                (new_target - target) / self.dt_s
            } else {
                0.0
            },
        });
        self.announce(now_us);
    }

    /// How far the newest command is from `target_mm`, while the commands are fresh.
    fn command_distance_mm(&self, watchdog: Watchdog, target_mm: f64) -> Option<f64> {
        let x = self
            .command_x_mm
            .filter(|_| watchdog == Watchdog::Tracking)?;
        Some((x - target_mm).abs())
    }

    /// Wave mode: the target one sample on at the velocity the matched slave's wave
    /// commands from this sample's u and the measured force, ẋ = (√(2b) u − F)/(2b), plus the
    /// drift correction towards the master's position, k (x_m − x_s), faded by the master
    /// port's energy the newest u carries: at full gain while it holds at least
    /// `wave_drift_budget_mj`, in proportion below, none once the hand has put in nothing
    /// net (the correction's work comes back to the master through v, where its passivity
    /// controller pays for it). The robot's velocity loop tracks it
    /// ([`SlaveActuation::xdot_mm_s`]).
    fn wave_goal(&mut self, s: &SlaveSample, target_mm: f64) -> f64 {
        let Some(x_m) = self.wave_x_m_mm else {
            return target_mm;
        };
        let fade = (self.wave_master_mj / self.cfg.wave_drift_budget_mj).clamp(0.0, 1.0);
        let xdot = self.wave.slave_velocity(self.wave_uv.0, s.force_n)
            + fade * self.cfg.wave_drift_gain_per_s * (x_m - s.x_mm);
        let xdot = xdot.clamp(
            -self.cfg.safety.speed_max_mm_s,
            self.cfg.safety.speed_max_mm_s,
        );
        target_mm + xdot * self.dt_s
    }

    /// The slave's wave-energy balance this session, E_s = Σ (u² − v²)/2 Δt while it follows
    /// the wave, mJ: what the channel delivered into the slave side, net (negative: the slave
    /// side returned more than it received).
    pub fn wave_energy_mj(&self) -> f64 {
        self.wave_energy_mj
    }

    /// A limit event when a limit starts holding the target back, and when it stops.
    fn announce_limits(&mut self, before: LimitHits) {
        let now = self.limits;
        for (i, (kind, was, is)) in [
            (LimitKind::Force, before.force, now.force),
            (LimitKind::Workspace, before.workspace, now.workspace),
            (LimitKind::Speed, before.speed, now.speed),
        ]
        .into_iter()
        .enumerate()
        {
            let active = is > was;
            if active != self.limiting[i] {
                self.limiting[i] = active;
                self.session.event(SlaveEvent::Limit {
                    kind,
                    active,
                    count: is,
                });
            }
        }
    }

    // ---- outputs ------------------------------------------------------------------------

    /// The newest actuation, once per sample.
    pub fn poll_actuation(&mut self) -> Option<SlaveActuation> {
        self.actuation.take()
    }

    /// When [`SlaveCore::handle_timeout`] next has something to do (µs): the watchdog's next
    /// transition (hold, then retract) if no command arrives. `None`: nothing until an input
    /// arrives. The sensor samples are not timeouts: the shell runs them on its own clock.
    pub fn poll_timeout(&self) -> Option<u64> {
        let t = self.watch_from_us?;
        let after = |ms: f64| t + (ms * 1000.0).floor() as u64 + 1;
        match self.watchdog {
            Watchdog::Tracking => Some(after(self.cfg.safety.hold_after_ms)),
            Watchdog::Holding => Some(after(self.cfg.safety.retract_after_ms)),
            Watchdog::Waiting | Watchdog::Retracting => None,
        }
    }

    // ---- getters ------------------------------------------------------------------------

    /// The core's counters, with the wire's merged in.
    fn counters_now(&self) -> SlaveCounters {
        SlaveCounters {
            wire: self.session.wire().counters(),
            ..self.counters
        }
    }

    /// A status snapshot.
    pub fn status(&self) -> SlaveStatus {
        let p = self.estimator.params();
        let (lambda, e_est_n) = self
            .last_estimate
            .map_or((f64::NAN, f64::NAN), |e| (e.lambda, e.e_est_n));
        SlaveStatus {
            mode: self.mode,
            pending_mode: self.pending.map(|m| m.mode),
            connected: self.session.connected(),
            in_contact: self.contact.in_contact(),
            surface_mm: self.contact.surface_mm(),
            estimate: EstimateStatus {
                k: p.k,
                b: p.b,
                n: p.n,
                lambda,
                e_est_n,
                confidence: self.confidence(self.contact.surface_mm()),
            },
            updates: self.estimator.updates(),
            watchdog: self.watchdog,
            estop: self.latches.first().map(|r| r.code()),
            latches: self.latches,
            engagement: self.engagement,
            alignment: match (self.engagement, self.target_mm) {
                (Engagement::Aligning, Some(target)) => Some(Alignment {
                    distance_mm: self.command_distance_mm(self.watchdog, target),
                    align_mm: self.cfg.safety.align_mm,
                }),
                _ => None,
            },
            x_target_mm: self.target_mm.unwrap_or(f64::NAN),
            limits: self.limits,
            counters: self.counters_now(),
        }
    }

    /// The watchdog's state.
    pub fn watchdog(&self) -> Watchdog {
        self.watchdog
    }

    /// The e-stop reason while latched (the master's latch first).
    pub fn estop_reason(&self) -> Option<EStopReason> {
        self.latches.first()
    }

    /// Every latch that holds, by origin.
    pub fn latches(&self) -> Latches {
        self.latches
    }

    /// Whether the commands move the robot, or it waits for alignment.
    pub fn engagement(&self) -> Engagement {
        self.engagement
    }

    /// Whether the first-contact guard held the target back at the last sample
    /// (`crate::guard`).
    pub fn guarding(&self) -> bool {
        self.guarding
    }

    /// Whether the tool is in contact; a cheap getter for per-sample records.
    pub fn in_contact(&self) -> bool {
        self.contact.in_contact()
    }

    /// The last estimator output (in contact only).
    pub fn last_estimate(&self) -> Option<Estimate> {
        self.last_estimate
    }

    /// The published parameters now.
    pub fn params(&self) -> Params {
        self.estimator.params()
    }

    /// The configuration.
    pub fn config(&self) -> &SlaveConfig {
        &self.cfg
    }
}

/// Control-crate parameters → wire parameters.
fn contact_params(p: &Params) -> ContactParams {
    match p.model {
        Model::Kv => ContactParams::Kv { k: p.k, b: p.b },
        Model::Hc => ContactParams::Hc {
            k: p.k,
            b: p.b,
            n: p.n,
        },
    }
}

// Transmits, events and decode errors are the session's; new, idle and the two channels'
// entry points are SessionCore's.
teleop_wire::session_core!(SlaveCore, SlaveEvent, SlaveConfig, ConfigError);
