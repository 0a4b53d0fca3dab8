//! `SlaveCore`: the slave station's sans-IO state machine.
//!
//! Call order (as quinn-proto documents its own): feed every received datagram with
//! [`SlaveCore::handle_datagram`] and control-stream message with
//! [`SlaveCore::handle_stream`] as they arrive; at every sensor sample (200 Hz) call
//! [`SlaveCore::handle_sample`]; then drain [`SlaveCore::poll_transmit`] and apply
//! [`SlaveCore::poll_actuation`]. Time is always an argument (µs since session start); the core
//! reads no clock and opens no socket, so the live binary and the virtual-time lab drive the same
//! code.

use crate::config::SlaveConfig;
use crate::publish::Publisher;
use crate::safety::{limit_target, EStopLatch, LimitHits, Watchdog};
use serde::Serialize;
use teleop_control::contact::ContactDetector;
use teleop_control::estimator::{Estimate, Estimator, Sample};
use teleop_control::filter::FilterBank;
use teleop_control::model::{Model, Params};
use teleop_control::wave::WaveTransform;
use teleop_control::ConfigError;
pub use teleop_wire::Transmit;
use teleop_wire::{
    Channel, ContactParams, DecodeError, EStop, EStopReason, ForceSample, Heartbeat, HeartbeatEcho,
    Hello, Message, Mode, ModeAck, ModeSwitch, ParameterUpdate, Role, SessionId, WaveDirection,
    WaveVariable, Wire, WireCounters, PROTOCOL_VERSION, TOOL_AXIS,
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
    /// Estimated (published) K.
    pub k: f64,
    /// Estimated (published) B.
    pub b: f64,
    /// Estimated (published) n (NaN for KV).
    pub n: f64,
    /// λ of the last estimator sample.
    pub lambda: f64,
    /// e_est of the last estimator sample, N.
    pub e_est_n: f64,
    /// Model confidence in [0, 1].
    pub confidence: f64,
    /// Estimator updates so far.
    pub updates: u64,
    /// Watchdog state.
    pub watchdog: Watchdog,
    /// E-stop reason while latched.
    pub estop: Option<u16>,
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
    session: SessionId,
    dt_s: f64,
    wire: Wire,
    actuation: Option<SlaveActuation>,
    counters: SlaveCounters,
    connected: bool,
    // Commands.
    last_command_us: Option<u64>,
    command_x_mm: Option<f64>,
    wave_u: Option<(f64, f64)>,
    latest_down_seq: u64,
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
    wave_x_mm: f64,
    // Safety.
    target_mm: Option<f64>,
    watchdog: Watchdog,
    estop: EStopLatch,
    limits: LimitHits,
    retract_goal_mm: Option<f64>,
}

impl SlaveCore {
    /// A core for one session, after validating `cfg`.
    pub fn new(cfg: SlaveConfig, session: SessionId) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let dt_s = 1.0 / cfg.rate_hz;
        Ok(SlaveCore {
            filter: FilterBank::coherent(cfg.filter_hz, cfg.rate_hz)?,
            contact: ContactDetector::new(cfg.contact_config())?,
            estimator: Self::estimator(&cfg, SlaveConfig::model_for(cfg.mode))?,
            publisher: Publisher::new(cfg.uplink),
            wave: WaveTransform::new(cfg.wave_b)?,
            mode: cfg.mode,
            cfg,
            session,
            dt_s,
            wire: Wire::default(),
            actuation: None,
            counters: SlaveCounters::default(),
            connected: false,
            last_command_us: None,
            command_x_mm: None,
            wave_u: None,
            latest_down_seq: 0,
            pending: None,
            last_estimate: None,
            e_abs_avg_n: 0.0,
            wave_x_mm: 0.0,
            target_mm: None,
            watchdog: Watchdog::Waiting,
            estop: EStopLatch::default(),
            limits: LimitHits::default(),
            retract_goal_mm: None,
        })
    }

    fn estimator(cfg: &SlaveConfig, model: Model) -> Result<Estimator, ConfigError> {
        Estimator::new(cfg.estimator_config(model, cfg.forgetting()?))
    }

    // ---- inputs -------------------------------------------------------------------------

    /// A datagram from the master: decoded, validated, newest-wins; invalid ones are counted and
    /// dropped.
    pub fn handle_datagram(&mut self, now_us: u64, bytes: &[u8]) {
        self.handle_bytes(now_us, bytes, Channel::Datagram);
    }

    /// A control-stream message from the master (reliable and ordered: no newest-wins).
    pub fn handle_stream(&mut self, now_us: u64, bytes: &[u8]) {
        self.handle_bytes(now_us, bytes, Channel::Stream);
    }

    fn handle_bytes(&mut self, now_us: u64, bytes: &[u8], channel: Channel) {
        let Some(env) = self.wire.receive(bytes, channel) else {
            return;
        };
        match env.body {
            Message::PositionCommand(c) => {
                self.command_x_mm = Some(c.x_mm[TOOL_AXIS]);
                self.command_arrived(now_us, env.seq);
            }
            Message::WaveVariable(w) if w.direction == WaveDirection::U => {
                self.wave_u = Some((w.value, w.x_mm));
                self.command_arrived(now_us, env.seq);
            }
            Message::Hello(h) if h.role == Role::Master => {
                self.connected = true;
                self.send(
                    now_us,
                    Channel::Stream,
                    Message::Hello(Hello {
                        protocol_version: PROTOCOL_VERSION,
                        session_id: self.session,
                        role: Role::Slave,
                    }),
                );
            }
            Message::ModeSwitch(ms) => self.pending = Some(ms),
            Message::EStop(e) => self.estop.latch(e.reason),
            Message::Reset => self.reset(),
            Message::Heartbeat(hb) => self.send(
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
        self.last_command_us = Some(now_us);
        self.latest_down_seq = self.latest_down_seq.max(seq);
    }

    /// Latches the e-stop locally (HTTP or a hardware button) and tells the master.
    pub fn estop(&mut self, now_us: u64, reason: EStopReason) {
        if self.estop.reason().is_none() {
            self.send(now_us, Channel::Stream, Message::EStop(EStop { reason }));
        }
        self.estop.latch(reason);
    }

    /// Clears a latched e-stop. The target then moves from where it is, speed-limited.
    pub fn reset(&mut self) {
        self.estop.reset();
    }

    /// One sensor sample: filter, detect contact, estimate, publish, and choose the target.
    pub fn handle_sample(&mut self, now_us: u64, s: SlaveSample) {
        if !(s.x_mm.is_finite() && s.xdot_mm_s.is_finite() && s.force_n.is_finite()) {
            self.counters.invalid_samples += 1;
            if let Some(t) = self.target_mm {
                self.actuation = Some(SlaveActuation { x_target_mm: t });
            }
            return;
        }
        self.apply_pending_mode(now_us);
        let (estimate, surface) = self.estimate(&s);
        self.publish(now_us, &s, estimate, surface);
        self.actuate(now_us, &s, surface);
    }

    fn apply_pending_mode(&mut self, now_us: u64) {
        let Some(ms) = self.pending else { return };
        if self.latest_down_seq < ms.at_seq && self.last_command_us.is_some() {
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
        self.mode = ms.mode;
        // Upstream messages from the next sequence number on reflect the new mode.
        let at_seq = self.wire.next_seq() + 1;
        self.send(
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
        let in_contact = self.contact.step(f.x_mm, f.force_n);
        let surface = self.contact.surface_mm();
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
            self.send(now_us, Channel::Datagram, Message::ParameterUpdate(update));
        }
        let wave_needed =
            self.mode == Mode::Wave || (self.mode == Mode::Auto && confidence < 0.999);
        match self.mode {
            Mode::Direct | Mode::Spring => self.send(
                now_us,
                Channel::Datagram,
                Message::ForceSample(ForceSample {
                    force_n: s.force_n,
                    x_s_mm: s.x_mm,
                    xdot_s_mm_s: s.xdot_mm_s,
                }),
            ),
            _ if wave_needed => {
                let v = self.wave.slave_v(s.force_n);
                self.send(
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
        let target = *self.target_mm.get_or_insert(s.x_mm);
        let age_ms = self
            .last_command_us
            .map(|t| now_us.saturating_sub(t) as f64 / 1000.0);
        let watchdog = Watchdog::from_age(&self.cfg.safety, age_ms);
        if self.watchdog == Watchdog::Tracking && watchdog != Watchdog::Tracking {
            self.limits.watchdog_trips += 1;
        }
        if watchdog != Watchdog::Retracting {
            self.retract_goal_mm = None;
        }
        self.watchdog = watchdog;
        if s.force_n > self.cfg.safety.force_estop_n {
            self.estop(now_us, EStopReason::ForceLimit);
        }
        let goal = if self.estop.reason().is_some() {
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
                Watchdog::Tracking if self.mode == Mode::Wave => self.wave_goal(s),
                Watchdog::Tracking => self.command_x_mm.unwrap_or(target),
            }
        };
        if self.mode != Mode::Wave || watchdog != Watchdog::Tracking {
            self.wave_x_mm = target;
        }
        let new_target = limit_target(
            &self.cfg.safety,
            target,
            goal,
            s.force_n,
            self.dt_s,
            &mut self.limits,
        );
        self.target_mm = Some(new_target);
        self.actuation = Some(SlaveActuation {
            x_target_mm: new_target,
        });
    }

    /// Wave mode: integrate the velocity the wave commands, pulled towards the master's position
    /// (drift correction).
    fn wave_goal(&mut self, s: &SlaveSample) -> f64 {
        let Some((u, x_m)) = self.wave_u else {
            return self.wave_x_mm;
        };
        let xdot = self.wave.slave_velocity(u, s.force_n)
            + self.cfg.wave_drift_gain_per_s * (x_m - self.wave_x_mm);
        let xdot = xdot.clamp(
            -self.cfg.safety.speed_max_mm_s,
            self.cfg.safety.speed_max_mm_s,
        );
        self.wave_x_mm += xdot * self.dt_s;
        self.wave_x_mm
    }

    fn send(&mut self, now_us: u64, channel: Channel, body: Message) {
        self.wire.send(now_us, channel, body);
    }

    // ---- outputs ------------------------------------------------------------------------

    /// The next message to send, if any.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.wire.poll_transmit()
    }

    /// The newest actuation, once per sample.
    pub fn poll_actuation(&mut self) -> Option<SlaveActuation> {
        self.actuation.take()
    }

    /// When the core next needs [`SlaveCore::handle_sample`]: it runs on the sensor's clock, so
    /// this is just the next sample time after `now_us`.
    pub fn poll_timeout(&self, now_us: u64) -> u64 {
        now_us + (self.dt_s * 1e6).round() as u64
    }

    // ---- getters ------------------------------------------------------------------------

    /// The core's counters, with the wire's merged in.
    fn counters_now(&self) -> SlaveCounters {
        SlaveCounters {
            wire: self.wire.counters(),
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
            connected: self.connected,
            in_contact: self.contact.in_contact(),
            surface_mm: self.contact.surface_mm(),
            k: p.k,
            b: p.b,
            n: p.n,
            lambda,
            e_est_n,
            confidence: self.confidence(self.contact.surface_mm()),
            updates: self.estimator.updates(),
            watchdog: self.watchdog,
            estop: self.estop.reason().map(|r| r.code()),
            x_target_mm: self.target_mm.unwrap_or(f64::NAN),
            limits: self.limits,
            counters: self.counters_now(),
        }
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

    /// The last decode error, for logs.
    pub fn last_decode_error(&self) -> Option<&DecodeError> {
        self.wire.last_error()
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
