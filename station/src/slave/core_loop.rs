//! The slave's half of the 200 Hz control and estimation loop ([`RoleLoop`]): the
//! [`SlaveCore`] and the simulated world, what a new session does, and what the loop
//! records, publishes and logs.
//!
//! Per tick, after the skeleton ([`crate::control_loop`]) handed over the link events,
//! messages and commands: step the physics to the tick and [`SlaveCore::handle_sample`];
//! the skeleton queues every [`SlaveCore::poll_transmit`]; then apply
//! [`SlaveCore::poll_actuation`]. A lost session keeps the old core, whose watchdog holds
//! and then retracts.

use super::api::Command;
use super::devices::Devices;
use super::Slave;
use crate::control_loop::status_line;
use crate::role::{LoopStart, Publish, RoleLoop};
use crate::tap::Tap;
use crate::{PeriodSummary, SessionEnd, Tick};
use std::net::SocketAddr;
use teleop_record::SlaveSample as SampleRecord;
use teleop_record::{Entry, Motion, SafetyKind};
use teleop_slave_core::core::{SlaveCore, SlaveSample, SlaveStatus};
use teleop_slave_core::safety::{LimitHits, Watchdog};
use teleop_wire::{EStopReason, Mode, SessionCore, SessionId};
use tracing::{info, warn};

/// The slave's core, world and bookkeeping.
pub struct SlaveLoop {
    watch: Watch,
    recorded: Recorded,
    core: SlaveCore,
    world: Devices,
    /// The last sample the core was given.
    last: SlaveSample,
}

impl RoleLoop<Slave> for SlaveLoop {
    type Core = SlaveCore;
    type Api = super::api::LoopApi;

    fn new(start: LoopStart<'_, Slave>) -> anyhow::Result<Self> {
        let (settings, start_us) = (start.settings, start.start_us);
        let cfg = settings.station;
        let (env_name, env) = settings.environment.load()?;
        let world = Devices::new(&settings.devices, env, start_us)?;
        // One core for the station's life: sessions come and go through `handle_connected`.
        let core = SlaveCore::idle(cfg)?;
        info!(rate_hz = cfg.rate_hz, mode = %cfg.mode, env = %env_name, "control loop running");
        Ok(SlaveLoop {
            core,
            world,
            last: SlaveSample::default(),
            watch: Watch::default(),
            recorded: Recorded::default(),
        })
    }

    fn core(&mut self) -> &mut SlaveCore {
        &mut self.core
    }

    // The session lifecycle is the core's: a new session keeps the filters, the estimate,
    // the target and the e-stop latch (re-sent to the master), and the watchdog's clock.
    /// The session's number: the master's Hello carries the id the link goes by.
    fn session_id(&self, session: u64) -> SessionId {
        SessionId(session)
    }

    fn session_up(&mut self, _now_us: u64, session: u64, peer: SocketAddr) {
        self.watch = Watch::default();
        info!(%peer, session, "master connected: new session");
        if let Some(reason) = self.core.estop_reason() {
            warn!(%reason, "the e-stop is still latched: holding, telling the master");
        }
    }

    fn session_down(&mut self, session: u64, end: &SessionEnd) {
        match end {
            SessionEnd::PeerClosed | SessionEnd::Stopped => info!(
                session,
                "session over ({end}): the watchdog holds, then retracts"
            ),
            _ => warn!(
                session,
                "master link lost ({end}): the watchdog holds, then retracts"
            ),
        }
    }

    fn handle_command(&mut self, now_us: u64, command: Command) {
        match command {
            Command::EStop => {
                warn!("e-stop requested over HTTP");
                self.core.estop(now_us, EStopReason::Operator);
            }
            Command::Reset => {
                info!("e-stop reset requested over HTTP (the slave's latch)");
                self.core.reset(now_us);
            }
        }
    }

    fn step(&mut self, now_us: u64, _tick: &Tick) {
        if let Some(sample) = self.world.sample(now_us) {
            self.last = sample;
            self.core.handle_sample(now_us, sample);
        }
    }

    fn after_transmit(&mut self) {
        if let Some(a) = self.core.poll_actuation() {
            self.world.actuate(a.x_target_mm, a.xdot_mm_s);
        }
    }

    fn publish(&mut self, now_us: u64, p: Publish<'_, Slave>) {
        let status = self.core.status();
        if p.tap.on() {
            let surface_mm = self.world.surface_mm(now_us);
            self.recorded
                .tick(now_us, p.tap, &self.last, surface_mm, &status);
        }
        if let Some(a) = p.api {
            a.tick(
                p.tick, &status, &self.core, p.link_up, &self.last, p.exchange,
            );
        }
        self.watch.log_changes(&status, &self.core);
    }

    fn log_status(&self, now_us: u64, session: u64, link_up: bool, p: &PeriodSummary) {
        let s = self.core.status();
        let sample = &self.last;
        let surface_mm = self.world.surface_mm(now_us);
        status_line!(
            wire: s.counters.wire,
            period: p;
            session,
            link_up,
            mode = %s.mode,
            in_contact = s.in_contact,
            watchdog = ?s.watchdog,
            force_n = format_args!("{:.3}", sample.force_n),
            depth_mm = format_args!("{:.2}", sample.x_mm - surface_mm),
            target_mm = format_args!("{:.2}", s.x_target_mm),
            k = format_args!("{:.4}", s.estimate.k),
            b = format_args!("{:.2e}", s.estimate.b),
            n = format_args!("{:.2}", s.estimate.n),
            lambda = format_args!("{:.4}", s.estimate.lambda),
            e_est_n = format_args!("{:.3}", s.estimate.e_est_n),
            confidence = format_args!("{:.2}", s.estimate.confidence),
        );
    }

    fn stopping(&mut self, now_us: u64, _tick: &Tick) -> bool {
        self.core.handle_shutdown(now_us);
        info!(
            target_mm = format_args!("{:.2}", self.core.status().x_target_mm),
            "stopping: the robot holds"
        );
        true
    }

    fn stopped(&mut self, overruns: u64) {
        info!(
            overruns,
            x_mm = format_args!("{:.2}", self.last.x_mm),
            "control loop stopped"
        );
    }
}

/// What the slave last recorded beyond the e-stop ([`Tap`] keeps that), to record changes
/// once.
#[derive(Debug, Default)]
struct Recorded {
    mode: Option<Mode>,
    /// In contact on the last tick, and whether contact has happened yet.
    contact: (bool, bool),
    watchdog: Option<Watchdog>,
    limits: LimitHits,
    /// Whether the force, workspace and speed limits acted on the last tick.
    limiting: [bool; 3],
}

impl Recorded {
    /// The tick's sample (positions relative to the true surface) and whatever changed: the
    /// mode, the watchdog, the e-stop, the limit counters.
    fn tick(
        &mut self,
        now: u64,
        tap: &mut Tap<SampleRecord>,
        sample: &SlaveSample,
        surface_mm: f64,
        s: &SlaveStatus,
    ) {
        tap.put(Entry::Sample(SampleRecord {
            motion: Motion {
                t_us: now,
                x_mm: sample.x_mm - surface_mm,
                xdot_mm_s: sample.xdot_mm_s,
            },
            force_n: sample.force_n,
            target_mm: s.x_target_mm - surface_mm,
            surface_mm,
            in_contact: s.in_contact,
            k: s.estimate.k,
            b: s.estimate.b,
            n: s.estimate.n,
            lambda: s.estimate.lambda,
            e_est_n: s.estimate.e_est_n,
            confidence: s.estimate.confidence,
            model_version: s.updates,
        }));
        if s.in_contact != self.contact.0 {
            let first = s.in_contact && !self.contact.1;
            self.contact = (s.in_contact, self.contact.1 || s.in_contact);
            let x_mm = sample.x_mm - surface_mm;
            tap.contact(now, s.in_contact, first, x_mm, sample.force_n);
        }
        if self.mode != Some(s.mode) {
            self.mode = Some(s.mode);
            tap.mode(now, s.mode, s.pending_mode);
        }
        if self.watchdog != Some(s.watchdog) {
            self.watchdog = Some(s.watchdog);
            let state = match s.watchdog {
                Watchdog::Waiting => "waiting",
                Watchdog::Tracking => "tracking",
                Watchdog::Holding => "holding",
                Watchdog::Retracting => "retracting",
            };
            let detail = format!("trips so far {}", s.limits.watchdog_trips);
            tap.safety(now, SafetyKind::Watchdog, state, detail);
        }
        tap.estop(now, s.estop);
        // A limit event when a limit starts holding the target back, and when it stops.
        let (old, new) = (self.limits, s.limits);
        for (i, (name, was, is)) in [
            ("force", old.force, new.force),
            ("workspace", old.workspace, new.workspace),
            ("speed", old.speed, new.speed),
        ]
        .into_iter()
        .enumerate()
        {
            let active = is > was;
            if active != self.limiting[i] {
                self.limiting[i] = active;
                let state = if active { "on" } else { "off" };
                let detail = format!("{name} limit {state}: {is} samples limited so far");
                tap.safety(now, SafetyKind::Limit, &format!("{name} {state}"), detail);
            }
        }
        self.limits = new;
    }
}

/// Remembers what was last logged, to log changes once.
#[derive(Debug, Default)]
struct Watch {
    seen: crate::watch::Watch,
    contact: bool,
    watchdog: Option<Watchdog>,
    force_limit: u64,
}

impl Watch {
    fn log_changes(&mut self, s: &SlaveStatus, core: &SlaveCore) {
        self.seen.hello(s.connected, "the master");
        self.seen.mode(s.mode, "mode changed");
        if s.in_contact != self.contact {
            match (s.in_contact, s.surface_mm) {
                (true, Some(surface)) => info!(
                    surface_mm = format_args!("{surface:.2}"),
                    "contact: estimating the tissue"
                ),
                _ => info!("contact released"),
            }
            self.contact = s.in_contact;
        }
        if self.watchdog != Some(s.watchdog) {
            match s.watchdog {
                Watchdog::Holding => warn!("watchdog: no valid command, holding position"),
                Watchdog::Retracting => {
                    warn!("watchdog: no valid command for long, retracting above the surface")
                }
                Watchdog::Tracking if self.watchdog.is_some() => {
                    info!("watchdog: commands arriving, tracking the master")
                }
                _ => {}
            }
            self.watchdog = Some(s.watchdog);
        }
        self.seen.estop(s.latches, "E-STOP latched: holding");
        self.seen.alignment(s.alignment);
        if s.limits.force > self.force_limit {
            if self.force_limit == 0 {
                warn!("force limit reached: the target may not go deeper");
            }
            self.force_limit = s.limits.force;
        }
        let invalid = s.counters.wire.invalid;
        self.seen
            .invalid(invalid, core.last_decode_error(), "the master");
    }
}
