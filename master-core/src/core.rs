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
//! force path (filters, fade, slew limiter, passivity, the rendered surface and model) carries
//! on, so the force never jumps; the requested mode and a latched e-stop are re-sent.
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
//! after a mode switch), fade when the slave falls silent, saturate at the device limit,
//! slew-limit, and — in kv, hc, wave and auto — pass through the passivity controller.

use crate::config::MasterConfig;
use crate::event::MasterEvent;
use crate::surface::RenderedSurface;
use serde::Serialize;
use teleop_control::contact::{ContactConfig, ContactDetector};
use teleop_control::filter::Butterworth1;
use teleop_control::model::Params;
use teleop_control::passivity::PassivityController;
use teleop_control::slew::SlewLimiter;
use teleop_control::spring::SpringAdaptor;
use teleop_control::wave::WaveTransform;
use teleop_control::ConfigError;
pub use teleop_wire::Transmit;
use teleop_wire::{
    Alignment, Channel, ClockSample, ContactParams, EStop, EStopOrigin, EStopReason,
    EstimateStatus, ForceSample, Heartbeat, Latches, Message, Mode, ModeSwitch, ParameterUpdate,
    PositionCommand, Role, SafetyState, Session, SessionId, WaveDirection, WaveVariable,
    WireCounters, TOOL_AXIS,
};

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
    /// The force to render, N: saturated, slew-limited, passivity-controlled; finite.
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
    /// Ticks on which the passivity controller reduced the force.
    pub passivity_active: u64,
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
    /// Energy absorbed at the port (passivity observer), mJ.
    pub energy_mj: f64,
    /// Energy the rendering created and has not yet repaid by damping, mJ.
    pub energy_debt_mj: f64,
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
    force_sample: Option<ForceSample>,
    wave_v: Option<f64>,
    // Signal processing.
    filter_x: Option<Butterworth1>,
    filter_xdot: Option<Butterworth1>,
    filter_force: Option<Butterworth1>,
    slave_force_f: f64,
    spring_contact: ContactDetector,
    spring_reference: Option<(f64, f64)>,
    surface: RenderedSurface,
    wave: WaveTransform,
    blend_hc: f64,
    fade: f64,
    slew: SlewLimiter,
    passivity: PassivityController,
    energy_debt_mj: f64,
    last_x_mm: Option<f64>,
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
            force_sample: None,
            wave_v: None,
            slave_force_f: 0.0,
            spring_reference: None,
            surface: RenderedSurface::default(),
            blend_hc: 0.0,
            fade: 0.0,
            passivity: PassivityController::default(),
            energy_debt_mj: 0.0,
            last_x_mm: None,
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
                self.book_parameter_change(&p);
                self.params = Some(p);
            }
            Message::ForceSample(f) => self.force_sample = Some(f),
            Message::WaveVariable(w) if w.direction == WaveDirection::V => {
                self.wave_v = Some(w.value)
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

        // Each mode's force. HC and KV share the model path; auto uses both HC and wave.
        // The wave port uses the device's own velocity: the 3 Hz prediction filter's lag would
        // turn the wave damping b ẋ into something that is not purely dissipative.
        let f_wave = self
            .wave
            .master_force(d.xdot_mm_s, self.wave_v.unwrap_or(0.0));
        let mode_force = |this: &mut Self, mode: Mode| -> f64 {
            match mode {
                Mode::Direct => this.slave_force_f,
                Mode::Spring => this.spring_force(x),
                Mode::Kv | Mode::Hc => this.model_force(x, xdot),
                Mode::Wave => f_wave,
                Mode::Auto => {
                    let f_hc = this.model_force(x, xdot);
                    this.blend_hc * f_hc + (1.0 - this.blend_hc) * f_wave
                }
            }
        };
        self.step_blend(now_us);
        self.step_surface(x);
        self.last_x_mm = Some(x);
        let mut predicted = mode_force(self, self.active);
        if let Some((from, since)) = self.crossfade {
            let w = if self.cfg.crossfade_ms <= 0.0 {
                1.0
            } else {
                (now_us.saturating_sub(since) as f64 / 1000.0 / self.cfg.crossfade_ms).min(1.0)
            };
            if w >= 1.0 {
                self.crossfade = None;
            } else {
                let old = mode_force(self, from);
                predicted = w * predicted + (1.0 - w) * old;
            }
        }
        self.update_spring_reference();

        // The fade (down when the slave is silent or the e-stop is latched) moved in
        // `handle_timeout`.
        let passive_mode = matches!(self.active, Mode::Kv | Mode::Hc | Mode::Wave | Mode::Auto);
        let mut rendered =
            (predicted * self.fade).clamp(-self.cfg.force_max_n, self.cfg.force_max_n);
        if passive_mode {
            // Energy debt (surface migration, stiffer estimates while pressed) is repaid by
            // extra damping, which only ever absorbs: F + b_d ẋ with b_d ∝ the debt.
            if self.energy_debt_mj > 0.0 && rendered > 0.0 {
                let b_d = self.cfg.debt_damping_max
                    * (self.energy_debt_mj / self.cfg.debt_scale_mj).min(1.0);
                let damped = (rendered + b_d * d.xdot_mm_s).clamp(0.0, self.cfg.force_max_n);
                let absorbed = (damped - rendered) * d.xdot_mm_s * dt;
                if absorbed > 0.0 {
                    self.energy_debt_mj = (self.energy_debt_mj - absorbed).max(0.0);
                }
                rendered = damped;
            }
            // The virtual tissue pushes, never pulls.
            rendered = rendered.max(0.0);
        }
        // When fading, the fade itself bounds the rate; the slew limit applies always.
        // The expected displacement from the device's (smooth) velocity estimate: a quantised
        // position step is mostly zero and flips sign with noise.
        let dx_expected = d.xdot_mm_s * dt;
        if self.cfg.passivity_controller && passive_mode {
            let limited = self.passivity.step(d.x_mm, rendered, dx_expected);
            if limited != rendered {
                self.counters.passivity_active += 1;
            }
            rendered = limited;
        } else {
            self.passivity.step(d.x_mm, rendered, 0.0);
        }
        // Last, so that nothing — fade, mode switch, passivity, the stop — makes the force
        // jump; the passivity observer integrates the force as applied.
        rendered = self.slew.step(self.stop_ramp(now_us, rendered), dt);
        self.passivity.applied(rendered);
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
        self.stylus_mm = Some(d.x_mm);
        if self.stop.is_none()
            && self.ticks % u64::from(self.cfg.command_every) == 0
            && !self.latches().any()
        {
            let mut pos = [0.0; 3];
            let mut vel = [0.0; 3];
            pos[TOOL_AXIS] = d.x_mm.clamp(-1000.0, 1000.0);
            vel[TOOL_AXIS] = xdot.clamp(-10_000.0, 10_000.0);
            self.session.send(
                now_us,
                Channel::Datagram,
                Message::PositionCommand(PositionCommand {
                    x_mm: pos,
                    xdot_mm_s: vel,
                }),
            );
            if matches!(self.requested, Mode::Wave | Mode::Auto) {
                let u = self.wave.master_u(d.xdot_mm_s, f_wave);
                self.session.send(
                    now_us,
                    Channel::Datagram,
                    Message::WaveVariable(WaveVariable {
                        direction: WaveDirection::U,
                        value: u.clamp(-1e5, 1e5),
                        integral: 0.0,
                        x_mm: pos[TOOL_AXIS],
                        b_n_s_mm: self.wave.b,
                    }),
                );
            }
        }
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

    /// The virtual environment's force at the stylus (eq. 4.6 / 5.4 / 5.5), on the rendered surface.
    ///
    /// The current model (valid updates only), as control-crate parameters.
    fn model(&self) -> Option<(Params, f64)> {
        let p = self.params.filter(|p| p.valid)?;
        let params = match p.params {
            ContactParams::Kv { k, b } => Params::kv(k, b),
            ContactParams::Hc { k, b, n } => Params::hc(k, b, n),
        };
        Some((params, p.surface_mm))
    }

    /// Migrates the rendered surface towards the estimate at `surface_migration_mm_s`, once per
    /// tick. Deepening the penetration compresses the virtual tissue — energy the hand never
    /// put in — which is booked as energy debt.
    fn step_surface(&mut self, x_mm: f64) {
        let Some((params, estimate)) = self.model() else {
            return;
        };
        let f_now = self
            .surface
            .get()
            .map_or(0.0, |s| params.force(x_mm - s, 0.0).max(0.0));
        let step = self.cfg.surface_migration_mm_s * self.dt_s;
        let (_, ds) = self.surface.step(estimate, x_mm, step, step);
        if ds < 0.0 {
            self.energy_debt_mj += f_now * -ds;
        }
    }

    /// The virtual environment's force at the stylus (eq. 4.6 / 5.4 / 5.5), on the rendered surface.
    fn model_force(&self, x_mm: f64, xdot_mm_s: f64) -> f64 {
        match (self.model(), self.surface.get()) {
            (Some((params, _)), Some(surface)) => params.force(x_mm - surface, xdot_mm_s),
            _ => 0.0,
        }
    }

    /// Elastic energy of the virtual tissue at penetration `p_mm` (∫₀ᵖ F(ξ, 0) dξ), mJ.
    fn stored_energy_mj(params: &Params, p_mm: f64) -> f64 {
        if p_mm <= 0.0 {
            return 0.0;
        }
        match params.model {
            teleop_control::model::Model::Kv => params.k * p_mm * p_mm / 2.0,
            teleop_control::model::Model::Hc => {
                params.k * p_mm.powf(params.n + 1.0) / (params.n + 1.0)
            }
        }
    }

    /// A new parameter set while pressed changes the energy stored under the stylus; an
    /// increase is energy the hand never put in, and is booked as debt.
    fn book_parameter_change(&mut self, new: &ParameterUpdate) {
        let (Some((old, _)), Some(surface), Some(x)) =
            (self.model(), self.surface.get(), self.last_x_mm)
        else {
            return;
        };
        if !new.valid {
            return;
        }
        let new_params = match new.params {
            ContactParams::Kv { k, b } => Params::kv(k, b),
            ContactParams::Hc { k, b, n } => Params::hc(k, b, n),
        };
        let du = Self::stored_energy_mj(&new_params, x - surface)
            - Self::stored_energy_mj(&old, x - surface);
        if du.is_finite() && du > 0.0 {
            self.energy_debt_mj += du;
        }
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
            surface_mm: self.surface.get(),
            energy_mj: self.passivity.energy_mj(),
            energy_debt_mj: self.energy_debt_mj,
            estop: self.latches().first().map(|r| r.code()),
            latches: self.latches(),
            alignment: self.slave_hold.map(|(hold_mm, align_mm)| Alignment {
                distance_mm: self.stylus_mm.map(|x| (x - hold_mm).abs()),
                align_mm,
            }),
            counters: self.counters_now(),
        }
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
