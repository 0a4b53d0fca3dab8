//! The 200 Hz control and estimation loop: a dedicated thread on absolute deadlines that
//! owns the [`SlaveCore`] and the simulated world.
//!
//! Per tick, in the core's documented call order: take the link events and control messages
//! (a new session gets a fresh core; a lost one keeps the old core, whose watchdog holds and
//! then retracts), then the datagrams; step the physics to the tick and
//! [`SlaveCore::handle_sample`]; queue every [`SlaveCore::poll_transmit`] and apply
//! [`SlaveCore::poll_actuation`]. Time for the core is the tick's deadline in µs since the
//! station started. Nothing here blocks but the ticker: with `--record` every sample,
//! message, mode change and safety event goes to the recorder's bounded queue, dropped (and
//! counted) when full.

use super::config_file::SlaveFile;
use super::devices::Devices;
use crate::{Exchange, Inbound, PeriodSummary, SessionEnd, Shutdown, StationClock, Ticker};
use std::sync::Arc;
use teleop_record::{Entry, RecordSink, SafetyKind, SlaveSample as SampleRecord};
use teleop_slave_core::core::{SlaveCore, SlaveSample, SlaveStatus};
use teleop_slave_core::safety::Watchdog;
use teleop_wire::{Channel, EStopReason, Mode, SessionId};
use tracing::{info, warn};

/// What the loop needs.
pub struct LoopContext {
    /// The station's configuration.
    pub settings: SlaveFile,
    /// The station clock.
    pub clock: StationClock,
    /// Bytes to and from the network.
    pub exchange: Arc<Exchange>,
    /// The stop flag.
    pub shutdown: Shutdown,
    /// Where to record, with `--record`.
    pub record: Option<RecordSink<SampleRecord>>,
    /// Commands from the HTTP API.
    pub commands: Arc<crate::Ring<super::api::Command>>,
    /// The HTTP API's publisher (absent with `--http off`).
    pub api: Option<super::api::LoopApi>,
}

/// Starts the loop thread. It runs until the stop flag is set; an error sets the flag too.
pub fn spawn(ctx: LoopContext) -> std::io::Result<std::thread::JoinHandle<anyhow::Result<()>>> {
    ctx.shutdown
        .clone()
        .spawn_loop("control-loop", move || run(ctx))
}

fn run(ctx: LoopContext) -> anyhow::Result<()> {
    let LoopContext {
        settings,
        clock,
        exchange,
        shutdown,
        record,
        commands,
        mut api,
    } = ctx;
    let mut cmds = Vec::new();
    let mut rec = Tap::new(record);
    let cfg = settings.station;
    let (env_name, env) = settings.environment.load()?;
    let mut ticker = Ticker::at_rate(clock, cfg.rate_hz);
    let start_us = clock.now_us();
    let mut world = Devices::new(&settings.devices, env, start_us)?;
    let status_every_us = (settings.log.status_every_s * 1e6) as u64;
    let mut session = 0u64;
    let mut link_up = false;
    let mut core = SlaveCore::new(cfg, SessionId(0))?;
    let (mut ordered, mut datagrams) = (Vec::new(), Vec::new());
    let mut watch = Watch::default();
    // The e-stop outlives a session: latched until a master resets it.
    let mut latched: Option<EStopReason> = None;
    let mut next_status_us = start_us + status_every_us;
    let mut last = SlaveSample::default();
    info!(rate_hz = cfg.rate_hz, mode = %cfg.mode, env = %env_name, "control loop running");
    while !shutdown.is_triggered() {
        let tick = ticker.wait();
        let now = tick.due_us;
        exchange.take_ordered(&mut ordered);
        for item in ordered.drain(..) {
            match item {
                Inbound::Up { session: s, peer } => {
                    session = s;
                    link_up = true;
                    core = SlaveCore::new(cfg, SessionId(s))?;
                    if let Some(a) = &mut api {
                        a.new_session(s);
                    }
                    watch = Watch::default();
                    info!(%peer, session, "master connected: new session");
                    if let Some(reason) = latched {
                        warn!(%reason, "the e-stop is still latched: holding, telling the master");
                        core.estop(now, reason);
                    }
                }
                Inbound::Stream(p) if p.session == session => {
                    core.handle_stream(now, &p.bytes);
                    if let Some(a) = &mut api {
                        a.received(now, &p.bytes, true);
                    }
                    rec.message(now, false, Channel::Stream, &p.bytes);
                }
                Inbound::Stream(_) => {}
                Inbound::Down { session: s, end } if s == session => {
                    link_up = false;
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
                Inbound::Down { .. } => {}
            }
        }
        exchange.take_datagrams(&mut datagrams);
        for p in datagrams.drain(..).filter(|p| p.session == session) {
            core.handle_datagram(now, &p.bytes);
            rec.message(now, false, Channel::Datagram, &p.bytes);
            if let Some(a) = &mut api {
                a.received(now, &p.bytes, false);
            }
        }
        commands.drain_into(&mut cmds);
        for c in cmds.drain(..) {
            match c {
                super::api::Command::EStop => {
                    warn!("e-stop requested over HTTP");
                    core.estop(now, EStopReason::Operator);
                }
                super::api::Command::Reset => {
                    info!("e-stop reset requested over HTTP (the slave's latch)");
                    core.reset();
                }
            }
        }

        if let Some(sample) = world.sample(now) {
            last = sample;
            core.handle_sample(now, last);
        }
        // Without a link the core's messages have nowhere to go (a new session starts afresh).
        while let Some(t) = core.poll_transmit() {
            if link_up {
                rec.message(now, true, t.channel, &t.bytes);
                exchange.send(session, t);
            }
        }
        if let Some(a) = core.poll_actuation() {
            world.actuate(a.x_target_mm);
        }

        let status = core.status();
        if rec.on() {
            rec.tick(now, &last, world.surface_mm(now), &status);
        }
        latched = status.estop.map(EStopReason::from);
        if let Some(a) = &mut api {
            a.tick(&tick, &status, &core, link_up, &last, &exchange);
        }
        watch.log_changes(&status, &core);
        if status_every_us > 0 && now >= next_status_us {
            next_status_us = now + status_every_us;
            log_status(
                session,
                link_up,
                &status,
                &last,
                world.surface_mm(now),
                &ticker.take_stats(),
            );
        }
    }
    let s = ticker.take_stats();
    info!(
        overruns = s.overruns,
        x_mm = format_args!("{:.2}", last.x_mm),
        "control loop stopped"
    );
    Ok(())
}

/// The loop's side of the recording: the sink, and what was last recorded, to record
/// changes once. Does nothing without `--record`.
struct Tap {
    sink: Option<RecordSink<SampleRecord>>,
    mode: Option<Mode>,
    watchdog: Option<Watchdog>,
    estop: Option<u16>,
    limits: teleop_slave_core::safety::LimitHits,
    /// Whether the force, workspace and speed limits acted on the last tick.
    limiting: [bool; 3],
}

impl Tap {
    fn new(sink: Option<RecordSink<SampleRecord>>) -> Self {
        Tap {
            sink,
            mode: None,
            watchdog: None,
            estop: None,
            limits: teleop_slave_core::safety::LimitHits::default(),
            limiting: [false; 3],
        }
    }

    fn on(&self) -> bool {
        self.sink.is_some()
    }

    fn put(&self, entry: Entry<SampleRecord>) {
        if let Some(sink) = &self.sink {
            sink.record(entry);
        }
    }

    /// An envelope sent or received (the recorder decodes the bytes).
    fn message(&self, now: u64, sent: bool, channel: Channel, bytes: &[u8]) {
        if self.on() {
            self.put(Entry::Message {
                t_us: now,
                sent,
                channel,
                bytes: bytes.to_vec(),
            });
        }
    }

    fn safety(&self, now: u64, kind: SafetyKind, state: &str, detail: String) {
        self.put(Entry::Safety {
            t_us: now,
            kind,
            state: state.into(),
            detail,
        });
    }

    /// The tick's sample (positions relative to the true surface) and whatever changed: the
    /// mode, the watchdog, the e-stop, the limit counters.
    fn tick(&mut self, now: u64, sample: &SlaveSample, surface_mm: f64, s: &SlaveStatus) {
        self.put(Entry::Sample(SampleRecord {
            t_us: now,
            x_mm: sample.x_mm - surface_mm,
            xdot_mm_s: sample.xdot_mm_s,
            force_n: sample.force_n,
            target_mm: s.x_target_mm - surface_mm,
            surface_mm,
            in_contact: s.in_contact,
            k: s.k,
            b: s.b,
            n: s.n,
            lambda: s.lambda,
            e_est_n: s.e_est_n,
            confidence: s.confidence,
        }));
        if self.mode != Some(s.mode) {
            self.mode = Some(s.mode);
            self.put(Entry::Mode {
                t_us: now,
                mode: s.mode.to_string(),
                requested: s.pending_mode.map(|m| m.to_string()),
            });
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
            self.safety(now, SafetyKind::Watchdog, state, detail);
        }
        if s.estop != self.estop {
            self.estop = s.estop;
            match s.estop {
                Some(code) => self.safety(
                    now,
                    SafetyKind::Estop,
                    "latched",
                    EStopReason::from(code).to_string(),
                ),
                None => self.safety(now, SafetyKind::Estop, "cleared", String::new()),
            }
        }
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
                self.safety(now, SafetyKind::Limit, &format!("{name} {state}"), detail);
            }
        }
        self.limits = new;
    }
}

/// Remembers what was last logged, to log changes once.
#[derive(Debug, Default)]
struct Watch {
    hello: bool,
    mode: Option<Mode>,
    contact: bool,
    watchdog: Option<Watchdog>,
    estop: Option<u16>,
    invalid: u64,
    force_limit: u64,
}

impl Watch {
    fn log_changes(&mut self, s: &SlaveStatus, core: &SlaveCore) {
        if s.connected && !self.hello {
            info!("the master said hello: session established");
        }
        self.hello = s.connected;
        if self.mode != Some(s.mode) {
            if self.mode.is_some() {
                info!(mode = %s.mode, "mode changed");
            }
            self.mode = Some(s.mode);
        }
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
        if s.estop != self.estop {
            match s.estop {
                Some(code) => warn!(reason = %EStopReason::from(code), "E-STOP latched: holding"),
                None => info!("e-stop cleared"),
            }
            self.estop = s.estop;
        }
        if s.limits.force > self.force_limit {
            if self.force_limit == 0 {
                warn!("force limit reached: the target may not go deeper");
            }
            self.force_limit = s.limits.force;
        }
        if s.counters.wire.invalid > self.invalid {
            if let Some(e) = core.last_decode_error() {
                warn!(
                    invalid = s.counters.wire.invalid,
                    "dropped invalid messages from the master; the last: {e}"
                );
            }
            self.invalid = s.counters.wire.invalid;
        }
    }
}

fn log_status(
    session: u64,
    link_up: bool,
    s: &SlaveStatus,
    sample: &SlaveSample,
    surface_mm: f64,
    p: &PeriodSummary,
) {
    info!(
        session,
        link_up,
        mode = %s.mode,
        in_contact = s.in_contact,
        watchdog = ?s.watchdog,
        force_n = format_args!("{:.3}", sample.force_n),
        depth_mm = format_args!("{:.2}", sample.x_mm - surface_mm),
        target_mm = format_args!("{:.2}", s.x_target_mm),
        k = format_args!("{:.4}", s.k),
        b = format_args!("{:.2e}", s.b),
        n = format_args!("{:.2}", s.n),
        lambda = format_args!("{:.4}", s.lambda),
        e_est_n = format_args!("{:.3}", s.e_est_n),
        confidence = format_args!("{:.2}", s.confidence),
        received = s.counters.wire.received,
        invalid = s.counters.wire.invalid,
        period_mean_us = format_args!("{:.1}", p.mean_us),
        period_max_us = p.max_us,
        period_p99_err_us = p.p99_error_us,
        late_max_us = p.late_max_us,
        busy_max_us = p.busy_max_us,
        overruns = p.overruns,
        "status"
    );
}
