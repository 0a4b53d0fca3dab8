//! `MasterCore`: the master station's sans-IO state machine.
//!
//! Call order: feed every received datagram with [`MasterCore::handle_datagram`] and
//! control-stream message with [`MasterCore::handle_stream`] as they arrive; at every haptic
//! loop tick (1 kHz) call [`MasterCore::handle_device`] with the stylus reading; then apply
//! [`MasterCore::poll_force`] to the device and drain [`MasterCore::poll_transmit`] and
//! [`MasterCore::poll_event`]. Time is an argument (µs on one monotonic clock). The live
//! binary and the lab drive this same code.
//!
//! Time alone (heartbeats, the stale-link detection, the fade) moves in
//! [`MasterCore::handle_timeout`], due at [`MasterCore::poll_timeout`]; `handle_device` runs it
//! first, so a shell that ticks the device needs it only while the device is silent.
//!
//! Sessions: [`MasterCore::new`] makes a core whose one session is live at once (the lab's
//! trials). A shell that reconnects keeps one core for the station's lifetime and calls
//! [`MasterCore::handle_connected`] / [`MasterCore::handle_disconnected`]: only the session's
//! wire state restarts (sequence numbers, newest-wins, clock estimate, pending mode points); the
//! force path (filters, fade, slew limiter, the energy tank with the rendered surface and model)
//! carries on, so the force never jumps; the requested mode and a latched e-stop are re-sent.
//!
//! E-stop (docs/ARCHITECTURE.md#e-stop-and-re-engagement): the master's own latch
//! ([`MasterCore::estop`]) and what the slave reports ([`SafetyState`]: its own latch, and the
//! master's as the slave holds it) together are the latches in force. While any holds the
//! force fades out and no motion command (position, wave variable) is sent. A reset is the
//! master operator's deliberate act ([`MasterCore::reset`]): it clears every latch, at the
//! slave too; the slave then waits for the stylus to come within its `align_mm` before it
//! follows, and the status says how far it is.
//!
//! Stopping: when the station stops (Ctrl-C, SIGTERM, an error), the shell calls
//! [`MasterCore::handle_shutdown`] and keeps ticking [`MasterCore::handle_device`] until
//! [`MasterCore::shutdown_done`]: the force ramps linearly from where it is to 0 over
//! `stop_ramp_ms` (≤ 50 ms, within the slew limit), no more commands go to the slave, and the
//! last tick's force — the final one the device gets — is exactly 0.
//!
//! Per tick: filter the stylus (Table 6.2), compute every mode's force (direct eq. 5.1, spring
//! eq. 5.2–5.3, KV eq. 5.4, HC eq. 4.6/5.5 on the rendered surface, wave variables), blend
//! (`auto`: HC weighted by the model's confidence, wave variables for the rest; a cross-fade
//! after a mode switch), fade when the slave falls silent, saturate at the device limit and
//! slew-limit. In kv, hc and auto the virtual environment rendered is the one the energy tank
//! (`teleop_control::tank`) has paid for: the estimate, the fade and the blend reach the
//! rendered model only as far as the tank can pay for the energy they add under the stylus.

use crate::config::MasterConfig;
use crate::event::MasterEvent;
use crate::reindex::{reindexed_surface_mm, surface_step_mm, OffsetBleed};
use crate::trend::Trend;
use serde::Serialize;
use teleop_control::contact::{ContactConfig, ContactDetector};
use teleop_control::energy::EnergyObserver;
use teleop_control::filter::Butterworth1;
use teleop_control::model::{Model, Params};
use teleop_control::slew::SlewLimiter;
use teleop_control::spring::SpringAdaptor;
use teleop_control::tank::{EnergyTank, ModelTarget, SpringShape, TankConfig, VirtualSpring};
use teleop_control::wave::WaveTransform;
use teleop_control::wave_hold::WaveHold;
use teleop_control::ConfigError;
pub use teleop_wire::Transmit;
use teleop_wire::{
    Alignment, Channel, ClockSample, ContactParams, EStop, EStopOrigin, EStopReason,
    EstimateStatus, ForceSample, Heartbeat, Latches, Message, Mode, ModeSwitch, ParameterUpdate,
    PositionCommand, Role, SafetyState, Session, SessionId, WaveDirection, WaveVariable,
    WireCounters, TOOL_AXIS,
};

/// The energy tank's level at and above which auto renders its whole wave share, mJ: below it
/// the share falls in proportion, so the level decays at most exponentially, never crossing
/// zero (see `MasterCore::wave_share`).
const WAVE_SHARE_FULL_MJ: f64 = 0.1;

/// One stylus reading along the tool axis (after motion scaling, in the shared frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceSample {
    /// Stylus position, mm (positive into the virtual tissue).
    pub x_mm: f64,
    /// Stylus velocity, mm/s.
    pub xdot_mm_s: f64,
}

/// The force for the device this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterForce {
    /// The force to render, N: from the model the energy tank paid for, saturated and
    /// slew-limited; finite.
    pub rendered_n: f64,
    /// The predicted force before fade and saturation, N (the thesis's "predicted master force").
    pub predicted_n: f64,
}

/// Counters of the link as seen by the core.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct MasterCounters {
    /// What crossed the wire: received, invalid, stale, sent.
    pub wire: WireCounters,
    /// Envelopes of a kind the master does not accept from the slave.
    pub unexpected: u64,
    /// Device samples with a non-finite value (force held at zero).
    pub invalid_samples: u64,
    /// Ticks on which the energy tank could not pay for the whole change of the rendered model
    /// (the rest deferred).
    pub tank_deferred: u64,
}

/// A snapshot for status pages and records.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MasterStatus {
    /// The mode last requested.
    pub requested_mode: Mode,
    /// The mode being rendered.
    pub active_mode: Mode,
    /// A Hello from the slave has been received.
    pub connected: bool,
    /// Age of the newest upstream datagram, ms (None: none yet).
    pub link_age_ms: Option<f64>,
    /// Newest round-trip time from the heartbeats, µs.
    pub rtt_us: Option<u64>,
    /// Newest clock offset (slave − master), µs.
    pub clock_offset_us: Option<i64>,
    /// The newest estimate the slave sent (its parameters, λ, e_est, confidence).
    #[serde(flatten)]
    pub estimate: EstimateStatus,
    /// The auto blend weight of HC (1 = pure HC).
    pub blend_hc: f64,
    /// Fade factor (1 = fresh link).
    pub fade: f64,
    /// The rendered surface, mm.
    pub surface_mm: Option<f64>,
    /// The position offset the first contact re-indexed, mm ([`MasterCore::offset_mm`]): the
    /// stylus at x is at the tissue depth x − offset.
    pub offset_mm: f64,
    /// The version of the model felt now ([`MasterCore::rendered_model_version`]).
    pub model_version: Option<u64>,
    /// Energy absorbed at the port, Σ F·Δx over the device's readings, mJ.
    pub energy_mj: f64,
    /// The energy tank's level T, mJ (starts at `tank_initial_mj`; model changes are paid
    /// from it, the rendering's dissipation fills it).
    pub tank_mj: f64,
    /// The e-stop reason while latched (either side; the master's latch first).
    pub estop: Option<u16>,
    /// Every latch in force, by origin: the master's own, and what the slave reports.
    pub latches: Latches,
    /// While the slave waits for alignment: how far the stylus is from the position it holds,
    /// and the distance at which it follows again.
    pub alignment: Option<Alignment>,
    /// Link counters.
    pub counters: MasterCounters,
}

/// The master station's core.
#[derive(Debug, Clone)]
pub struct MasterCore {
    cfg: MasterConfig,
    session: Session<MasterEvent>,
    dt_s: f64,
    force: Option<MasterForce>,
    counters: MasterCounters,
    ticks: u64,
    hello_sent: bool,
    last_heartbeat_us: Option<u64>,
    clock: Option<ClockSample>,
    // Modes.
    requested: Mode,
    active: Mode,
    awaiting_ack: Option<Mode>,
    pending_render: Option<(Mode, u64)>,
    crossfade: Option<(Mode, u64)>,
    // Upstream state.
    last_upstream_us: Option<u64>,
    params: Option<ParameterUpdate>,
    /// The sequence number of the envelope that brought `params` (the model's version).
    params_seq: Option<u64>,
    /// The model's trend (`crate::trend`), when configured.
    trend: Option<Trend>,
    /// `params`' model extrapolated along the trend (None: render it as sent).
    extrapolated: Option<Params>,
    force_sample: Option<ForceSample>,
    /// The received wave v, resampled passively (box average, energy-preserving hold).
    wave_v: WaveHold,
    // Signal processing.
    filter_x: Option<Butterworth1>,
    filter_xdot: Option<Butterworth1>,
    filter_force: Option<Butterworth1>,
    slave_force_f: f64,
    spring_contact: ContactDetector,
    spring_reference: Option<(f64, f64)>,
    wave: WaveTransform,
    blend_hc: f64,
    /// How much of auto's wave share is rendered (0–1), as the tank allows.
    wave_share: f64,
    /// Wave mode's passivity controller: the device's velocity at the last tick, mm/s.
    wave_xdot_prev: Option<f64>,
    /// Wave mode's books: the port energy from the force and the device's velocity, mJ.
    wave_books: EnergyObserver,
    fade: f64,
    slew: SlewLimiter,
    tank: EnergyTank,
    port: EnergyObserver,
    // E-stop and alignment.
    /// The master's own latch.
    estop: Option<EStopReason>,
    /// The latches the slave last reported (its own, and the master's as it holds it).
    reported: Latches,
    /// A reset was sent this session: the slave's reports of the master's latch are stale
    /// until one without it arrives.
    reset_sent: bool,
    /// The slave waits for alignment at this position, with this tolerance (mm, mm).
    slave_hold: Option<(f64, f64)>,
    /// The newest stylus position sent (or that would have been), mm.
    stylus_mm: Option<f64>,
    // Time and lifecycle.
    fade_at_us: Option<u64>,
    ever_heard: bool,
    stale: bool,
    stop: Option<StopRamp>,
}

/// The ramp to zero force of a stopping station.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StopRamp {
    /// When the stop began, µs.
    since_us: u64,
    /// The force then, N.
    from_n: f64,
}

impl MasterCore {
    /// A core over `session`, after validating `cfg` ([`teleop_wire::SessionCore::new`], `idle`).
    /// An idle core renders all the same (the force stays faded out until the slave is heard).
    fn build(cfg: MasterConfig, session: Session<MasterEvent>) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let lp = |f: Option<f64>| f.map(|f| Butterworth1::new(f, cfg.rate_hz)).transpose();
        Ok(MasterCore {
            filter_x: lp(cfg.filter_x_hz)?,
            filter_xdot: lp(cfg.filter_xdot_hz)?,
            filter_force: lp(cfg.filter_force_hz)?,
            wave: WaveTransform::new(cfg.wave_b)?,
            spring_contact: ContactDetector::new(ContactConfig {
                f_quiet_n: 0.0,
                ..ContactConfig::default()
            })?,
            slew: SlewLimiter::new(cfg.slew_n_per_s, 0.0),
            dt_s: 1.0 / cfg.rate_hz,
            requested: cfg.mode,
            active: cfg.mode,
            cfg,
            session,
            force: None,
            counters: MasterCounters::default(),
            ticks: 0,
            hello_sent: false,
            last_heartbeat_us: None,
            clock: None,
            awaiting_ack: None,
            pending_render: None,
            crossfade: None,
            last_upstream_us: None,
            params: None,
            params_seq: None,
            trend: cfg.trend().map(Trend::new),
            extrapolated: None,
            force_sample: None,
            wave_v: WaveHold::new(cfg.wave_v_period_s, 4.0 * cfg.wave_v_period_s),
            slave_force_f: 0.0,
            spring_reference: None,
            blend_hc: 0.0,
            wave_share: 1.0,
            wave_xdot_prev: None,
            wave_books: EnergyObserver::default(),
            fade: 0.0,
            tank: EnergyTank::new(TankConfig {
                initial_mj: cfg.tank_initial_mj,
                shape: Self::shape_of(&cfg),
                resolution_mm: cfg.position_resolution_mm,
            }),
            port: EnergyObserver::default(),
            estop: None,
            reported: Latches::NONE,
            reset_sent: false,
            slave_hold: None,
            stylus_mm: None,
            fade_at_us: None,
            ever_heard: false,
            stale: false,
            stop: None,
        })
    }

    // ---- lifecycle ----------------------------------------------------------------------

    /// A new session with the slave is up: restarts the wire (sequence numbers, newest-wins,
    /// counters), the clock estimate and the pending mode-switch points, sends the Hello, and
    /// re-announces the requested mode and a latched e-stop. The force path is kept: the fade
    /// and the slew limiter carry on from where they are, so the force never jumps.
    pub fn handle_connected(&mut self, now_us: u64, session: SessionId) {
        self.clock = None;
        self.last_heartbeat_us = None;
        self.awaiting_ack = None;
        self.pending_render = None;
        self.reset_sent = false;
        // The slave's clock (its update times) restarts with the session.
        if let Some(t) = &mut self.trend {
            t.reset();
        }
        self.session.connect(session);
        self.send_hello(now_us);
        self.request_mode(now_us, self.requested);
        if let Some(reason) = self.estop {
            self.session
                .send(now_us, Channel::Stream, Message::EStop(EStop { reason }));
        }
    }

    /// The session ended: queued messages are dropped and nothing is sent until the next
    /// [`MasterCore::handle_connected`]. Everything else carries on in time: the link goes
    /// stale and the force fades out.
    pub fn handle_disconnected(&mut self, _now_us: u64) {
        self.session.disconnect();
    }

    /// Time passes: the Hello and the heartbeats when due, the fade, the stale-link
    /// detection. Idempotent at one `now_us`; [`MasterCore::handle_device`] runs it first.
    pub fn handle_timeout(&mut self, now_us: u64) {
        if self.session.linked() && !self.hello_sent {
            self.send_hello(now_us);
        }
        if self.session.linked()
            && self
                .last_heartbeat_us
                .is_none_or(|t| now_us.saturating_sub(t) as f64 >= self.cfg.heartbeat_ms * 1000.0)
        {
            self.last_heartbeat_us = Some(now_us);
            self.session.send(
                now_us,
                Channel::Stream,
                Message::Heartbeat(Heartbeat {
                    t_send_us: now_us,
                    echo: None,
                }),
            );
        }
        self.step_fade(now_us);
        let stale = self.ever_heard && self.silent(now_us);
        if stale != self.stale {
            self.stale = stale;
            self.session.event(if stale {
                MasterEvent::LinkStale {
                    link_age_ms: self
                        .last_upstream_us
                        .map(|t| now_us.saturating_sub(t) as f64 / 1000.0),
                }
            } else {
                MasterEvent::LinkFresh
            });
        }
    }

    /// The station is stopping: from `now_us` on the force ramps linearly from where it is to
    /// 0 over `stop_ramp_ms`, whatever the link, the mode or the stylus do, and no more
    /// position commands or wave variables go to the slave (its watchdog holds). Keep calling
    /// [`MasterCore::handle_device`] every tick until [`MasterCore::shutdown_done`]. A second
    /// call keeps the first ramp.
    pub fn handle_shutdown(&mut self, now_us: u64) {
        self.stop.get_or_insert(StopRamp {
            since_us: now_us,
            from_n: self.slew.value(),
        });
    }

    /// Whether a stop ([`MasterCore::handle_shutdown`]) has brought the force to exactly 0:
    /// the last tick's force was the final one, and the station may go.
    pub fn shutdown_done(&self) -> bool {
        self.stop.is_some() && self.slew.value() == 0.0
    }

    /// The force to apply at `now_us` before the slew limit: `wanted_n`, or while stopping
    /// the ramp's value.
    fn stop_ramp(&self, now_us: u64, wanted_n: f64) -> f64 {
        match self.stop {
            None => wanted_n,
            Some(StopRamp { since_us, from_n }) => {
                let elapsed_ms = now_us.saturating_sub(since_us) as f64 / 1000.0;
                from_n * (1.0 - elapsed_ms / self.cfg.stop_ramp_ms).max(0.0)
            }
        }
    }

    fn send_hello(&mut self, now_us: u64) {
        self.hello_sent = true;
        self.session.send_hello(now_us, Role::Master);
    }

    /// The slave is silent: no real-time message for `stale_after_ms` (or none yet).
    fn silent(&self, now_us: u64) -> bool {
        self.last_upstream_us
            .is_none_or(|t| now_us.saturating_sub(t) as f64 > self.cfg.stale_after_ms * 1000.0)
    }

    /// The fade over the time since it last moved (one tick at the first call), in tick-long
    /// steps, each down if the slave is silent (or the e-stop latched) at its end, up
    /// otherwise — so one late call gives what the ticks would have. Silence lasts until an
    /// input arrives, so once silent the rest is one step down.
    fn step_fade(&mut self, now_us: u64) {
        let dt_us = (self.dt_s * 1e6).round().max(1.0) as u64;
        let Some(mut t) = self.fade_at_us else {
            self.fade_at_us = Some(now_us);
            self.fade_by(self.dt_s * 1000.0, self.fading_out(now_us));
            return;
        };
        if now_us <= t {
            return;
        }
        self.fade_at_us = Some(now_us);
        while t < now_us {
            let down = self.fading_out((t + dt_us).min(now_us));
            let next = if down {
                now_us
            } else {
                (t + dt_us).min(now_us)
            };
            // A tick-long step is exactly the per-tick one.
            let elapsed_ms = if next - t == dt_us {
                self.dt_s * 1000.0
            } else {
                (next - t) as f64 / 1000.0
            };
            self.fade_by(elapsed_ms, down);
            t = next;
        }
    }

    /// Whether the force fades out at `now_us`: the slave is silent or a latch holds.
    fn fading_out(&self, now_us: u64) -> bool {
        self.silent(now_us) || self.latches().any()
    }

    /// Every latch in force: the master's own, then what the slave reports.
    pub fn latches(&self) -> Latches {
        Latches {
            master: self.estop,
            slave: None,
        }
        .or(self.reported)
    }

    /// Applies `change` to the latches, announcing each origin that latched and the moment
    /// none holds any more.
    fn change_latches(&mut self, change: impl FnOnce(&mut Self)) {
        let before = self.latches();
        change(self);
        let after = self.latches();
        for (role, reason) in after.iter() {
            if before.get(role).is_none() {
                let origin = match role {
                    Role::Master => EStopOrigin::Local,
                    Role::Slave => EStopOrigin::Peer,
                };
                self.session
                    .event(MasterEvent::EStopLatched { reason, origin });
            }
        }
        if before.any() && !after.any() {
            self.session.event(MasterEvent::EStopReset);
        }
    }

    /// The slave's safety state: its latches (the master's as it holds it is ignored after a
    /// reset, until the slave confirms it cleared) and whether it waits for alignment.
    fn slave_safety(&mut self, s: SafetyState) {
        if s.latches.master.is_none() {
            self.reset_sent = false;
        }
        self.change_latches(|c| {
            c.reported = Latches {
                master: s.latches.master.filter(|_| !c.reset_sent),
                ..s.latches
            };
        });
        let hold = s.hold_mm.map(|h| (h, s.align_mm));
        match (self.slave_hold, hold) {
            (None, Some((hold_mm, _))) => self.session.event(MasterEvent::Aligning { hold_mm }),
            (Some(_), None) => self.session.event(MasterEvent::Engaged),
            _ => {}
        }
        self.slave_hold = hold;
    }

    fn fade_by(&mut self, elapsed_ms: f64, down: bool) {
        if down {
            self.fade = (self.fade - elapsed_ms / self.cfg.fade_ms).max(0.0);
        } else {
            self.fade = (self.fade + elapsed_ms / self.cfg.fade_in_ms).min(1.0);
        }
    }

    // ---- inputs -------------------------------------------------------------------------

    fn receive(&mut self, now_us: u64, bytes: &[u8], channel: Channel) {
        let Some(env) = self.session.receive(bytes, channel) else {
            return;
        };
        let realtime = matches!(
            env.body,
            Message::ParameterUpdate(_) | Message::ForceSample(_) | Message::WaveVariable(_)
        );
        if realtime {
            self.last_upstream_us = Some(now_us);
            if let Some((mode, at_seq)) = self.pending_render {
                if env.seq >= at_seq {
                    self.pending_render = None;
                    if mode != self.active {
                        self.crossfade = Some((self.active, now_us));
                        self.session.event(MasterEvent::ModeChanged {
                            from: self.active,
                            to: mode,
                        });
                        self.active = mode;
                    }
                }
            }
        }
        match env.body {
            Message::ParameterUpdate(p) => {
                self.params = Some(p);
                self.params_seq = Some(env.seq);
                self.follow_trend(&p, env.sent_us);
            }
            Message::ForceSample(f) => self.force_sample = Some(f),
            Message::WaveVariable(w) if w.direction == WaveDirection::V => {
                self.wave_v.push(env.sent_us, w.value)
            }
            Message::Hello(h) if h.role == Role::Slave => {
                self.session.peer_hello();
                self.ever_heard = true;
            }
            Message::ModeAck(a) => {
                if self.awaiting_ack == Some(a.mode) {
                    self.awaiting_ack = None;
                }
                self.pending_render = Some((a.mode, a.at_seq));
                self.session.event(MasterEvent::ModeAcknowledged {
                    mode: a.mode,
                    at_seq: a.at_seq,
                });
            }
            Message::EStop(e) => self.change_latches(|c| {
                c.reported.latch(Role::Slave, e.reason);
            }),
            Message::SafetyState(s) => self.slave_safety(s),
            Message::Heartbeat(hb) => {
                if let Some(c) = hb.clock_sample(now_us) {
                    self.clock = Some(c);
                    self.session.event(MasterEvent::Clock(c));
                }
            }
            _ => self.counters.unexpected += 1,
        }
    }

    /// Asks for a mode switch. Both sides change at an agreed sequence point: the slave at the
    /// first command numbered `at_seq` or later, the master at the first upstream message
    /// numbered at or after the slave's acknowledged point, with a cross-fade.
    pub fn request_mode(&mut self, now_us: u64, mode: Mode) {
        self.requested = mode;
        self.awaiting_ack = Some(mode);
        self.session.event(MasterEvent::ModeRequested { mode });
        let at_seq = self.session.wire().next_seq() + 1;
        self.session.send(
            now_us,
            Channel::Stream,
            Message::ModeSwitch(ModeSwitch { mode, at_seq }),
        );
    }

    /// Latches the master's e-stop, at the slave too: the force fades to zero, no motion
    /// command is sent, the slave holds.
    pub fn estop(&mut self, now_us: u64, reason: EStopReason) {
        if self.estop.is_none() {
            self.change_latches(|c| c.estop = Some(reason));
            self.session
                .send(now_us, Channel::Stream, Message::EStop(EStop { reason }));
        }
    }

    /// The operator's reset: clears every latch, the master's and (with the `Reset` it sends)
    /// the slave's. The slave then waits for alignment before it follows.
    pub fn reset(&mut self, now_us: u64) {
        self.change_latches(|c| {
            c.estop = None;
            c.reported = Latches::NONE;
            c.reset_sent = true;
        });
        self.session.send(now_us, Channel::Stream, Message::Reset);
    }

    /// One haptic tick: [`MasterCore::handle_timeout`], then render the force and send the
    /// command.
    pub fn handle_device(&mut self, now_us: u64, d: DeviceSample) {
        self.handle_timeout(now_us);
        if !(d.x_mm.is_finite() && d.xdot_mm_s.is_finite()) {
            self.counters.invalid_samples += 1;
            let rendered_n = self.slew.step(self.stop_ramp(now_us, 0.0), self.dt_s);
            // Where the stylus went is unknown: the tank and the observer forget the step.
            self.tank.observe(f64::NAN, 0.0);
            self.port.step_position(f64::NAN, rendered_n);
            self.force = Some(MasterForce {
                rendered_n,
                predicted_n: 0.0,
            });
            return;
        }
        let dt = self.dt_s;
        let apply = |f: &mut Option<Butterworth1>, v: f64| f.as_mut().map_or(v, |f| f.filter(v));
        let x = apply(&mut self.filter_x, d.x_mm);
        let xdot = apply(&mut self.filter_xdot, d.xdot_mm_s);
        let f_s = self.force_sample.map_or(0.0, |f| f.force_n);
        self.slave_force_f = apply(&mut self.filter_force, f_s);
        self.step_blend(now_us);

        // Each mode's force as (the weight of the virtual environment, the rest): HC and KV are
        // the model; auto is HC weighted by the blend plus wave variables; the others have no
        // model. The wave port uses the device's own velocity: the 3 Hz prediction filter's lag
        // would turn the wave damping b ẋ into something that is not purely dissipative.
        let v = self.wave_v.take(dt);
        let f_wave = self.wave.master_force(d.xdot_mm_s, v);
        self.wave_share = self.wave_share(f_wave, d.xdot_mm_s);
        let mode_force = |this: &Self, mode: Mode| -> (f64, f64) {
            match mode {
                Mode::Direct => (0.0, this.slave_force_f),
                Mode::Spring => (0.0, this.spring_force(x)),
                Mode::Kv | Mode::Hc => (1.0, 0.0),
                Mode::Wave => (0.0, f_wave),
                Mode::Auto => (
                    this.blend_hc,
                    (1.0 - this.blend_hc) * this.wave_share * f_wave,
                ),
            }
        };
        let (mut model_weight, mut other) = mode_force(self, self.active);
        if let Some((from, since)) = self.crossfade {
            let w = if self.cfg.crossfade_ms <= 0.0 {
                1.0
            } else {
                (now_us.saturating_sub(since) as f64 / 1000.0 / self.cfg.crossfade_ms).min(1.0)
            };
            if w >= 1.0 {
                self.crossfade = None;
            } else {
                let (w_old, f_old) = mode_force(self, from);
                model_weight = w * model_weight + (1.0 - w) * w_old;
                other = w * other + (1.0 - w) * f_old;
            }
        }
        self.update_spring_reference();

        // The virtual environment: the tank books the step the stylus just made, then lets the
        // rendered model move towards the estimate (scaled by the fade and the model's weight)
        // as far as it can pay. The fade (down when the slave is silent or the e-stop is
        // latched) moved in `handle_timeout`.
        self.tank.observe(d.x_mm, d.xdot_mm_s * dt);
        if let (Some(t), Some(s)) = (&mut self.trend, self.tank.spring()) {
            t.observe_depth(x - s.model.surface_mm, dt);
        }
        // The first contact (`crate::reindex`): a first model is rendered on the stylus if it
        // is inside, and the surface closes on the estimated one only as far as that is free
        // or paid; the commands carry the difference, the offset.
        let x_books = self.tank.position_mm().unwrap_or(d.x_mm);
        let reindex = self.reindexing();
        let first = self.tank.spring().is_none();
        let budget_mj = self.tank.level_mj() - 0.5 * self.tank.initial_mj();
        let target = self.model().map(|(params, surface_mm)| {
            let target = ModelTarget {
                params,
                surface_mm,
                gain: self.fade * model_weight,
            };
            if first && reindex {
                // Priced at the full gain the fade and the blend rise to, so that their rising
                // finds nothing more to pay.
                ModelTarget {
                    surface_mm: reindexed_surface_mm(
                        ModelTarget {
                            gain: 1.0,
                            ..target
                        },
                        self.spring_shape(),
                        x_books,
                        self.cfg.position_resolution_mm,
                        budget_mj,
                    ),
                    ..target
                }
            } else {
                target
            }
        });
        let surface_step_mm = match (self.tank.spring(), target) {
            (Some(s), Some(t)) if reindex => surface_step_mm(
                &s,
                t.surface_mm,
                x_books,
                // Filtered (Table 6.2's 3 Hz): the raw reading dithers by encoder counts.
                xdot,
                budget_mj,
                &OffsetBleed {
                    migration_mm_s: self.cfg.surface_migration_mm_s,
                    speed_mm_s: self.cfg.offset_bleed_mm_s,
                    force_max_n: self.cfg.offset_bleed_force_max_n,
                    power_mw: self.cfg.offset_bleed_power_mw,
                },
                dt,
            ),
            _ => self.cfg.surface_migration_mm_s * dt,
        };
        let spring = self.tank.update(target, surface_step_mm);
        let (model_n, model_unit_n) =
            spring.map_or((0.0, 0.0), |s| self.render_model(&s, x, xdot, d.xdot_mm_s));
        let predicted = model_weight * model_unit_n + other;
        let passive_mode = matches!(self.active, Mode::Kv | Mode::Hc | Mode::Wave | Mode::Auto);
        let mut rendered =
            (model_n + other * self.fade).clamp(-self.cfg.force_max_n, self.cfg.force_max_n);
        if passive_mode {
            // The virtual tissue pushes, never pulls.
            rendered = rendered.max(0.0);
        }
        // Last, so that nothing — fade, mode switch, a new model, the stop — makes the force
        // jump; the tank and the observer book the force as applied.
        let unslewed = self.stop_ramp(now_us, rendered);
        rendered = self.slew.step(unslewed, dt);
        if self.active == Mode::Wave && self.crossfade.is_none() {
            rendered = self.wave_passivity(rendered, d);
        }
        // In direct, spring and wave the tank is not at the port: it books nothing (but while a
        // cross-fade still renders some model; wave mode keeps its own books, `wave_books`).
        // In auto it books the whole force, wave share and all, since it pays for the share.
        let booked = model_weight > 0.0 || matches!(self.active, Mode::Kv | Mode::Hc | Mode::Auto);
        if booked && passive_mode {
            rendered = self.slew_lag_paid(unslewed, rendered, d.xdot_mm_s);
        }
        self.tank.hold(if booked { rendered } else { 0.0 });
        self.port.step_position(d.x_mm, rendered);
        self.wave_books.step(rendered, d.xdot_mm_s, dt);
        self.counters.tank_deferred = self.tank.books().deferred_ticks;
        let predicted_n = if predicted.is_finite() {
            predicted
        } else {
            0.0
        };
        let rendered_n = if rendered.is_finite() { rendered } else { 0.0 };
        self.force = Some(MasterForce {
            rendered_n,
            predicted_n,
        });

        // Downstream: the position command, and the wave u where the slave needs it — no
        // motion command at all while a latch holds.
        self.ticks += 1;
        // The slave goes to the tissue depth the hand feels: the stylus less the offset.
        let x_command_mm = d.x_mm - self.offset_mm();
        self.stylus_mm = Some(x_command_mm);
        if self.stop.is_none()
            && self.ticks % u64::from(self.cfg.command_every) == 0
            && !self.latches().any()
        {
            let mut pos = [0.0; 3];
            let mut vel = [0.0; 3];
            pos[TOOL_AXIS] = x_command_mm.clamp(-1000.0, 1000.0);
            vel[TOOL_AXIS] = xdot.clamp(-10_000.0, 10_000.0);
            self.session.send(
                now_us,
                Channel::Datagram,
                Message::PositionCommand(PositionCommand {
                    x_mm: pos,
                    xdot_mm_s: vel,
                    model_version: self.rendered_model_version(),
                }),
            );
            if matches!(self.requested, Mode::Wave | Mode::Auto) {
                // Wave mode sends the wave of the force actually rendered (saturated, slew
                // limited, as the tank allowed), so that the port's power F ẋ is what the
                // channel carries; auto's slave follows the position commands instead.
                let f_u = if self.active == Mode::Wave && self.crossfade.is_none() {
                    rendered_n
                } else {
                    f_wave
                };
                let u = self.wave.master_u(d.xdot_mm_s, f_u);
                self.session.send(
                    now_us,
                    Channel::Datagram,
                    Message::WaveVariable(WaveVariable {
                        direction: WaveDirection::U,
                        value: u.clamp(-1e5, 1e5),
                        // Wave mode's port energy: the budget the slave's drift correction
                        // fades by (`WaveVariable::integral`).
                        integral: self.wave_books.energy_mj(),
                        x_mm: pos[TOOL_AXIS],
                        b_n_s_mm: self.wave.b,
                    }),
                );
            }
        }
    }

    /// The rendered spring's shape: the device's limit, the ramp below a cut.
    fn shape_of(cfg: &MasterConfig) -> SpringShape {
        SpringShape {
            f_max_n: cfg.force_max_n,
            ramp_n_mm: cfg.ramp_n_mm,
            ramp_min_mm: cfg.ramp_min_mm,
        }
    }

    fn spring_shape(&self) -> SpringShape {
        Self::shape_of(&self.cfg)
    }

    /// Whether the first contact is re-indexed (`crate::reindex`): configured so, in a mode
    /// whose feedback is the model.
    fn reindexing(&self) -> bool {
        self.cfg.reindex && matches!(self.active, Mode::Kv | Mode::Hc | Mode::Auto)
    }

    /// The position offset, mm: the rendered surface less the estimated one while the first
    /// contact is re-indexed (`crate::reindex`), 0 otherwise. The stylus at x is commanded to
    /// x − offset, the tissue depth whose force it feels.
    pub fn offset_mm(&self) -> f64 {
        match (self.reindexing(), self.tank.spring(), self.model()) {
            (true, Some(s), Some((_, surface_mm))) => s.model.surface_mm - surface_mm,
            _ => 0.0,
        }
    }

    /// The version of the model the master renders — the sequence number of the envelope
    /// that brought it — while one is felt (rendered with a gain above 0); `None` otherwise.
    pub fn rendered_model_version(&self) -> Option<u64> {
        self.tank
            .spring()
            .filter(|s| s.model.gain > 0.0)
            .and(self.params_seq)
    }

    /// The confidence-driven HC weight of `auto`, rate-limited; zero when the model is silent,
    /// invalid or stale.
    fn step_blend(&mut self, now_us: u64) {
        let fresh = self
            .last_upstream_us
            .is_some_and(|t| now_us.saturating_sub(t) as f64 <= self.cfg.stale_after_ms * 1000.0);
        let target = match self.params {
            Some(p) if p.valid && fresh => p.confidence,
            _ => 0.0,
        };
        let max = self.cfg.blend_rate_per_s * self.dt_s;
        self.blend_hc += (target - self.blend_hc).clamp(-max, max);
    }

    /// How much of auto's wave share the energy tank lets it render (0–1) for a wave force
    /// `f_wave_n` with the stylus moving at `xdot_mm_s`: all of it while the tank holds at
    /// least `WAVE_SHARE_FULL_MJ`, in proportion below — so a wave path that returns energy
    /// drains the tank at a rate proportional to what is left — and never so much that the
    /// coming tick could return more than half of what is left.
    fn wave_share(&self, f_wave_n: f64, xdot_mm_s: f64) -> f64 {
        let level = self.tank.level_mj().max(0.0);
        let share = (level / WAVE_SHARE_FULL_MJ).clamp(0.0, 1.0);
        let returned = -(1.0 - self.blend_hc) * self.fade * f_wave_n * xdot_mm_s * self.dt_s;
        if returned > 0.0 {
            share.min(0.5 * level / returned)
        } else {
            share
        }
    }

    /// The slew limit's lag on a falling force, as far as the energy tank pays for it: a force
    /// `slewed_n` held above the force the environment asks for, `wanted_n`, while the stylus
    /// moves out at `xdot_mm_s` returns (slewed − wanted) · |ẋ| Δt the coming tick beyond what
    /// the environment stores — booked by the tank as negative income, but paid by nothing: with
    /// the tank empty each such tick deepens the cut, which lowers the wanted force further
    /// below the slewed one. So the lag may take at most half the tank's level a tick; beyond
    /// that the force falls at once (a drop, never a push).
    fn slew_lag_paid(&mut self, wanted_n: f64, slewed_n: f64, xdot_mm_s: f64) -> f64 {
        let excess_n = slewed_n - wanted_n.max(0.0);
        let out_mm = -xdot_mm_s * self.dt_s;
        if !(excess_n > 0.0 && out_mm > 0.0) {
            return slewed_n;
        }
        let level = self.tank.level_mj().max(0.0);
        if excess_n * out_mm <= 0.5 * level {
            return slewed_n;
        }
        let cut = (wanted_n.max(0.0) + 0.5 * level / out_mm).min(slewed_n);
        self.slew.set(cut);
        cut
    }

    /// Wave mode's passivity controller: the port energy absorbed so far (`wave_books`, the
    /// force rendered times the device's velocity) pays for the work the coming tick gives
    /// back to the hand, predicted as the force held over the stylus's next step — at the
    /// present velocity or where the last tick's acceleration carries it, whichever goes
    /// further out; a force that would take more than half of what is left is cut to what
    /// half pays for (at once: the slew limit would let it return energy while it ramps).
    /// Pushing into the force (F ẋ ≥ 0) is never limited: it fills the books.
    fn wave_passivity(&mut self, force_n: f64, d: DeviceSample) -> f64 {
        let xdot_prev = self
            .wave_xdot_prev
            .replace(d.xdot_mm_s)
            .unwrap_or(d.xdot_mm_s);
        // The step to come: at the present velocity, or where the last tick's acceleration
        // carries it, whichever goes further out.
        let dx_mm = self.dt_s * d.xdot_mm_s.min(2.0 * d.xdot_mm_s - xdot_prev);
        let returned = -force_n * dx_mm;
        let level = self.wave_books.energy_mj().max(0.0);
        if returned <= 0.5 * level {
            return force_n;
        }
        let cut = (0.5 * level / returned * force_n).clamp(0.0, force_n.max(0.0));
        self.slew.set(cut);
        cut
    }

    /// The current model (valid updates only), as control-crate parameters — extrapolated
    /// along its trend when that is on (`crate::trend`) — and its surface.
    fn model(&self) -> Option<(Params, f64)> {
        let p = self.params.filter(|p| p.valid)?;
        let params = self.extrapolated.unwrap_or_else(|| Self::params_of(&p));
        Some((params, p.surface_mm))
    }

    /// An update's model as control-crate parameters.
    fn params_of(p: &ParameterUpdate) -> Params {
        match p.params {
            ContactParams::Kv { k, b } => Params::kv(k, b),
            ContactParams::Hc { k, b, n } => Params::hc(k, b, n),
        }
    }

    /// A new update `p` sent at `sent_us` (slave clock): the trend takes it, and the model to
    /// render is it extrapolated over the round trip, its wait at the slave and the
    /// estimator's lag (`crate::trend`); an invalid update ends the trend.
    fn follow_trend(&mut self, p: &ParameterUpdate, sent_us: u64) {
        self.extrapolated = None;
        let Some(trend) = &mut self.trend else { return };
        if !p.valid {
            trend.reset();
            return;
        }
        let params = Self::params_of(p);
        trend.observe(p.sample_us as f64 / 1e6, &params, p.lambda, p.e_est_n);
        if let Some(c) = self.clock {
            let waited_s = sent_us.saturating_sub(p.sample_us) as f64 / 1e6;
            let h = trend.horizon_s(c.rtt_us as f64 / 1e6, waited_s);
            self.extrapolated = Some(trend.extrapolate(params, h));
        }
    }

    /// The rendered virtual environment's force at the stylus `x_mm` moving at `xdot_mm_s`
    /// (eq. 5.4 / 5.5 on the rendered surface, below the tank's cut), N: as rendered (the
    /// spring's gain and saturation, the damping scaled by the gain and the cut's ramp), and
    /// at gain 1 before saturation (the predicted force). The model's damping coefficient
    /// (B for KV, B pⁿ for HC) is capped at `damping_max_n_s_mm`. A sampled spring of slope k
    /// returns ½ k (ẋ Δt)² per tick it is rendered (Colgate and Schenkel's zero-order-hold
    /// activity), so the environment also damps k Δt on the device's own velocity
    /// `xdot_device_mm_s` — twice the least that makes a 1 kHz spring passive, a few mN.
    fn render_model(
        &self,
        s: &VirtualSpring,
        x_mm: f64,
        xdot_mm_s: f64,
        xdot_device_mm_s: f64,
    ) -> (f64, f64) {
        let m = &s.model;
        let p = x_mm - m.surface_mm;
        let (inside, elastic, c) = match m.params.model {
            Model::Kv => (p >= 0.0, m.params.k * p, m.params.b),
            Model::Hc => {
                let pn = p.powf(m.params.n);
                (p > 0.0, m.params.k * pn, m.params.b * pn)
            }
        };
        // The hold's damping also at the cut itself, where the ramp begins.
        let zoh = s.slope_n_mm(x_mm) * self.dt_s * xdot_device_mm_s;
        let w = s.weight(x_mm);
        if !inside || w <= 0.0 {
            return (zoh, zoh);
        }
        let damping = c.min(self.cfg.damping_max_n_s_mm) * xdot_mm_s * w;
        (
            s.force_n(x_mm) + m.gain * damping + zoh,
            elastic * w + damping + zoh,
        )
    }

    /// Spring adaptor (eq. 5.2–5.3) on the received slave force and position.
    fn spring_force(&self, x_m_mm: f64) -> f64 {
        let Some(fs) = self.force_sample else {
            return 0.0;
        };
        match self.spring_reference {
            Some((f_c, x_c)) => {
                let s = SpringAdaptor {
                    k_max: self.cfg.spring_k_max,
                    f_contact_n: f_c,
                    x_contact_mm: x_c,
                };
                s.master_force(self.slave_force_f, fs.x_s_mm, x_m_mm)
            }
            None => self.slave_force_f,
        }
    }

    /// Contact reference (F_c, x_c) for the spring adaptor, from the received slave samples.
    fn update_spring_reference(&mut self) {
        let Some(fs) = self.force_sample else { return };
        let was = self.spring_contact.in_contact();
        let now = self.spring_contact.step(fs.x_s_mm, self.slave_force_f);
        if now && !was {
            self.spring_reference = Some((
                self.slave_force_f,
                self.spring_contact.surface_mm().unwrap_or(fs.x_s_mm),
            ));
        } else if !now {
            self.spring_reference = None;
        }
    }

    // ---- outputs ------------------------------------------------------------------------

    /// This tick's device force.
    pub fn poll_force(&mut self) -> Option<MasterForce> {
        self.force.take()
    }

    /// When [`MasterCore::handle_timeout`] next has something to do (µs; a time already past
    /// means now): the Hello, the next heartbeat, the next step of a fade in motion, the
    /// moment the link goes stale. `None`: nothing until an input arrives. The device ticks
    /// are not timeouts: the shell runs them on its own clock.
    pub fn poll_timeout(&self) -> Option<u64> {
        let dt_us = (self.dt_s * 1e6).round() as u64;
        let hello = (self.session.linked() && !self.hello_sent).then_some(0);
        let heartbeat = self.session.linked().then(|| {
            self.last_heartbeat_us
                .map_or(0, |t| t + (self.cfg.heartbeat_ms * 1000.0).ceil() as u64)
        });
        let fade_target = match self.fade_at_us {
            Some(t) if self.fading_out(t) => 0.0,
            Some(_) => 1.0,
            None => f64::NAN,
        };
        let fade = match self.fade_at_us {
            None => Some(0),
            Some(t) => (self.fade != fade_target).then_some(t + dt_us),
        };
        let stale = match (self.stale, self.last_upstream_us) {
            (false, Some(t)) if self.ever_heard => {
                Some(t + (self.cfg.stale_after_ms * 1000.0).floor() as u64 + 1)
            }
            (false, None) if self.ever_heard => Some(0),
            _ => None,
        };
        [hello, heartbeat, fade, stale].into_iter().flatten().min()
    }

    // ---- getters ------------------------------------------------------------------------

    /// The core's counters, with the wire's merged in.
    fn counters_now(&self) -> MasterCounters {
        MasterCounters {
            wire: self.session.wire().counters(),
            ..self.counters
        }
    }

    /// A status snapshot at `now_us`.
    pub fn status(&self, now_us: u64) -> MasterStatus {
        MasterStatus {
            requested_mode: self.requested,
            active_mode: self.active,
            connected: self.session.connected(),
            link_age_ms: self
                .last_upstream_us
                .map(|t| now_us.saturating_sub(t) as f64 / 1000.0),
            rtt_us: self.clock.map(|c| c.rtt_us),
            clock_offset_us: self.clock.map(|c| c.offset_us),
            estimate: self
                .params
                .as_ref()
                .map_or(EstimateStatus::UNKNOWN, EstimateStatus::from),
            blend_hc: self.blend_hc,
            fade: self.fade,
            surface_mm: self.tank.spring().map(|s| s.model.surface_mm),
            offset_mm: self.offset_mm(),
            model_version: self.rendered_model_version(),
            energy_mj: self.port.energy_mj(),
            tank_mj: self.tank.level_mj(),
            estop: self.latches().first().map(|r| r.code()),
            latches: self.latches(),
            alignment: self.slave_hold.map(|(hold_mm, align_mm)| Alignment {
                distance_mm: self.stylus_mm.map(|x| (x - hold_mm).abs()),
                align_mm,
            }),
            counters: self.counters_now(),
        }
    }

    /// The virtual environment's elastic part as rendered now (what the energy tank paid for).
    pub fn tank_spring(&self) -> Option<VirtualSpring> {
        self.tank.spring()
    }

    /// What the energy tank has booked.
    pub fn tank_books(&self) -> teleop_control::tank::TankBooks {
        self.tank.books()
    }

    /// The port energy the energy tank's books imply now, U + T − T₀, mJ.
    pub fn tank_port_energy_mj(&self) -> f64 {
        self.tank.port_energy_mj()
    }

    /// The newest parameter update received.
    pub fn params(&self) -> Option<&ParameterUpdate> {
        self.params.as_ref()
    }

    /// The auto blend weight of HC (1 = pure HC); a cheap getter for per-tick records.
    pub fn blend_hc(&self) -> f64 {
        self.blend_hc
    }

    /// The stale-link fade factor (1 = fresh link); a cheap getter for per-tick records.
    pub fn fade(&self) -> f64 {
        self.fade
    }

    /// The mode being rendered.
    pub fn active_mode(&self) -> Mode {
        self.active
    }

    /// The mode last requested (re-announced on every new session).
    pub fn requested_mode(&self) -> Mode {
        self.requested
    }

    /// The configuration.
    pub fn config(&self) -> &MasterConfig {
        &self.cfg
    }
}

// Transmits, events and decode errors are the session's; new, idle and the two channels'
// entry points are SessionCore's.
teleop_wire::session_core!(MasterCore, MasterEvent, MasterConfig, ConfigError);
