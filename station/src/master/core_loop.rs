//! The master's half of the 1 kHz haptic loop ([`RoleLoop`]): the [`MasterCore`] and the
//! devices, what a new session does, and what the loop records, publishes and logs.
//!
//! Per tick, after the skeleton ([`crate::control_loop`]) handed over the link events,
//! messages and console commands: read the stylus, [`MasterCore::handle_device`], render
//! [`MasterCore::poll_force`]; the skeleton then queues every [`MasterCore::poll_transmit`].

use super::console::Command;
use super::devices::Devices;
use super::Master;
use crate::control_loop::status_line;
use crate::role::{LoopStart, Publish, RoleLoop};
use crate::tap::Tap;
use crate::{PeriodSummary, SessionEnd, Tick};
use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};
use std::net::SocketAddr;
use teleop_master_core::core::{DeviceSample, MasterCore, MasterForce, MasterStatus};
use teleop_master_core::MasterConfig;
use teleop_record::MasterSample;
use teleop_record::{Entry, Motion, SafetyKind};
use teleop_sim::operator::Phase;
use teleop_wire::{EStopReason, Mode, SessionCore, SessionId};
use tracing::{info, warn};

/// The master's core, devices and bookkeeping.
pub struct MasterLoop {
    cfg: MasterConfig,
    core: MasterCore,
    hand: Devices,
    period_s: f64,
    ever_connected: bool,
    last: Rendered,
    watch: Watch,
    recorded: Recorded,
    /// Whether the stop was logged.
    stop_logged: bool,
}

/// The tick's stylus reading and force.
#[derive(Debug, Clone, Copy)]
struct Rendered {
    sample: DeviceSample,
    /// The core's force this tick, if any.
    force: Option<MasterForce>,
    /// What the device exerts (the last force rendered), N.
    felt_n: f64,
    /// The simulated operator's phase (None: an external device).
    phase: Option<Phase>,
    /// The simulated operator's clock, s (None: an external device, or not started).
    operator_s: Option<f64>,
}

/// What the master last recorded beyond the e-stop ([`Tap`] keeps that), to record changes
/// once.
#[derive(Debug, Default)]
struct Recorded {
    mode: Option<(Mode, Mode)>,
    stale: bool,
    clock: Option<(i64, u64)>,
}

impl Recorded {
    /// The tick's sample and whatever changed: the mode, the e-stop, the link's freshness,
    /// and the clock sample when the control stream (heartbeats) spoke this tick.
    fn tick(
        &mut self,
        now: u64,
        tap: &mut Tap<MasterSample>,
        l: &Rendered,
        stale_after_ms: f64,
        s: &MasterStatus,
        heard_stream: bool,
    ) {
        tap.put(Entry::Sample(MasterSample {
            motion: Motion {
                t_us: now,
                x_mm: l.sample.x_mm,
                xdot_mm_s: l.sample.xdot_mm_s,
            },
            predicted_n: l.force.map_or(f64::NAN, |f| f.predicted_n),
            rendered_n: l.felt_n,
            mode: s.active_mode.to_string(),
            blend_hc: s.blend_hc,
            fade: s.fade,
            energy_mj: s.energy_mj,
            phase: l.phase.map(|p| p.name().to_string()),
            operator_s: l.operator_s,
            offset_mm: s.offset_mm,
            rendered_surface_mm: s.surface_mm,
            model_version: s.model_version,
        }));
        if self.mode != Some((s.active_mode, s.requested_mode)) {
            self.mode = Some((s.active_mode, s.requested_mode));
            let requested = (s.requested_mode != s.active_mode).then_some(s.requested_mode);
            tap.mode(now, s.active_mode, requested);
        }
        tap.estop(now, s.estop);
        let stale = s.connected && s.link_age_ms.is_none_or(|a| a > stale_after_ms);
        if stale != self.stale {
            self.stale = stale;
            let detail = format!(
                "link age {:.1} ms, fade {:.3}",
                s.link_age_ms.unwrap_or(f64::NAN),
                s.fade
            );
            let state = if stale { "fading" } else { "fresh" };
            tap.safety(now, SafetyKind::Link, state, detail);
        }
        if let (Some(offset), Some(rtt)) = (s.clock_offset_us, s.rtt_us) {
            if heard_stream || self.clock != Some((offset, rtt)) {
                self.clock = Some((offset, rtt));
                tap.put(Entry::Clock {
                    t_us: now,
                    clock_offset_us: offset,
                    rtt_us: rtt,
                });
            }
        }
    }
}

/// Remembers what was last logged, to log changes once.
#[derive(Debug, Default)]
struct Watch {
    seen: crate::watch::Watch,
    stale: bool,
}

impl Watch {
    fn log_changes(&mut self, s: &MasterStatus, core: &MasterCore) {
        self.seen.hello(s.connected, "the slave");
        self.seen.mode(s.active_mode, "rendering mode changed");
        let stale = s.connected
            && s.link_age_ms
                .is_none_or(|a| a > core.config().stale_after_ms);
        if stale != self.stale {
            if stale {
                warn!(
                    link_age_ms = s.link_age_ms.unwrap_or(f64::NAN),
                    "no word from the slave: fading the force out"
                );
            } else {
                info!("the slave is heard again: force fades back in");
            }
            self.stale = stale;
        }
        self.seen.estop(s.latches, "E-STOP latched");
        self.seen.alignment(s.alignment);
        let invalid = s.counters.wire.invalid;
        self.seen
            .invalid(invalid, core.last_decode_error(), "the slave");
    }
}

impl RoleLoop<Master> for MasterLoop {
    type Core = MasterCore;
    type Api = super::api::LoopApi;

    fn new(start: LoopStart<'_, Master>) -> anyhow::Result<Self> {
        let LoopStart {
            settings,
            start_us,
            period_us,
        } = start;
        let cfg = settings.station;
        let hand = Devices::new(&settings.operator, &settings.devices, start_us)?;
        // One core for the station's life: sessions come and go through `handle_connected`.
        let core = MasterCore::idle(cfg)?;
        info!(
            rate_hz = cfg.rate_hz,
            mode = %cfg.mode,
            operator = %settings.operator.kind,
            "haptic loop running"
        );
        Ok(MasterLoop {
            cfg,
            core,
            hand,
            period_s: period_us as f64 * 1e-6,
            ever_connected: false,
            last: Rendered {
                sample: DeviceSample {
                    x_mm: f64::NAN,
                    xdot_mm_s: f64::NAN,
                },
                force: None,
                felt_n: 0.0,
                phase: None,
                operator_s: None,
            },
            watch: Watch::default(),
            recorded: Recorded::default(),
            stop_logged: false,
        })
    }

    fn core(&mut self) -> &mut MasterCore {
        &mut self.core
    }

    // The session lifecycle is the core's: a new session keeps the force path (slew limiter,
    // fade, rendered surface) and re-announces the requested mode and a latched e-stop.
    /// A fresh random one (the master chooses it, docs/ARCHITECTURE.md).
    fn session_id(&self, _session: u64) -> SessionId {
        SessionId(RandomState::new().build_hasher().finish())
    }

    fn session_up(&mut self, now_us: u64, session: u64, peer: SocketAddr) {
        self.ever_connected = true;
        self.watch = Watch::default();
        let mode = self.core.requested_mode();
        info!(%peer, session, "connected to the slave: new session, {mode} mode");
        if let Some(reason) = self.core.status(now_us).latches.master {
            warn!(%reason, "the e-stop is still latched: telling the slave");
        }
    }

    fn session_down(&mut self, session: u64, end: &SessionEnd) {
        if *end != SessionEnd::Stopped {
            warn!(
                session,
                "link to the slave ended ({end}): the force fades out"
            );
        }
    }

    fn handle_command(&mut self, now_us: u64, command: Command) {
        match command {
            Command::Mode(m) => {
                info!(mode = %m, "mode requested (console or HTTP API)");
                self.core.request_mode(now_us, m);
            }
            Command::EStop => {
                warn!("e-stop requested (console or HTTP API)");
                self.core.estop(now_us, EStopReason::Operator);
            }
            Command::Reset => {
                info!("e-stop reset requested (console or HTTP API)");
                self.core.reset(now_us);
            }
        }
    }

    fn step(&mut self, now_us: u64, tick: &Tick) {
        let dt_s = self.period_s * (1 + tick.skipped) as f64;
        let sample = self.hand.read(now_us, dt_s, self.ever_connected);
        self.last.sample = sample;
        self.last.phase = self.hand.phase();
        self.last.operator_s = self.hand.operator_s();
        self.core.handle_device(now_us, sample);
        self.last.force = self.core.poll_force();
        if let Some(f) = self.last.force {
            self.last.felt_n = self.hand.render(f.rendered_n);
        }
    }

    fn publish(&mut self, now_us: u64, p: Publish<'_, Master>) {
        let status = self.core.status(now_us);
        if p.tap.on() {
            let stale_after_ms = self.cfg.stale_after_ms;
            let heard = p.heard_stream;
            self.recorded
                .tick(now_us, p.tap, &self.last, stale_after_ms, &status, heard);
        }
        if let Some(a) = p.api {
            let requested_n = self.last.force.map(|f| f.rendered_n);
            a.tick(
                p.tick,
                &status,
                &self.core,
                p.link_up,
                self.last.sample.x_mm,
                requested_n,
                self.last.felt_n,
                p.exchange,
            );
        }
        self.watch.log_changes(&status, &self.core);
    }

    fn log_status(&self, now_us: u64, session: u64, link_up: bool, p: &PeriodSummary) {
        let s = self.core.status(now_us);
        status_line!(
            wire: s.counters.wire,
            period: p;
            session,
            link_up,
            mode = %s.active_mode,
            force_n = format_args!("{:.3}", self.last.felt_n),
            x_mm = format_args!("{:.2}", self.hand.x_mm()),
            offset_mm = format_args!("{:.2}", self.core.offset_mm()),
            fade = format_args!("{:.2}", s.fade),
            k = format_args!("{:.4}", s.estimate.k),
            b = format_args!("{:.2e}", s.estimate.b),
            n = format_args!("{:.2}", s.estimate.n),
            confidence = format_args!("{:.2}", s.estimate.confidence),
            link_age_ms = format_args!("{:.1}", s.link_age_ms.unwrap_or(f64::NAN)),
            rtt_us = s.rtt_us.unwrap_or(0),
        );
    }

    fn stopping(&mut self, now_us: u64, tick: &Tick) -> bool {
        if !self.stop_logged {
            self.stop_logged = true;
            info!(
                force_n = format_args!("{:.3}", self.last.felt_n),
                stop_ramp_ms = self.cfg.stop_ramp_ms,
                "stopping: ramping the force to 0 N"
            );
        }
        self.core.handle_shutdown(now_us);
        self.step(now_us, tick);
        self.core.shutdown_done()
    }

    fn stopped(&mut self, overruns: u64) {
        // The ramp ends on a tick whose force is 0 N, the device's last packet; should the
        // loop's bound have cut it short, a zero goes out all the same.
        if self.last.felt_n != 0.0 {
            warn!(
                force_n = self.last.felt_n,
                "the stop ramp did not reach 0 N in time: sending 0 N"
            );
            self.last.felt_n = self.hand.render(0.0);
        }
        info!(overruns, "haptic loop stopped: force 0 N");
    }
}
