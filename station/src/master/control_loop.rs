//! The 1 kHz haptic loop: a dedicated thread on absolute deadlines that owns the
//! [`MasterCore`] and the devices.
//!
//! Per tick, in the core's documented call order: take the link events and control messages
//! (a new session gets a fresh core), then the datagrams, then console commands; read the
//! stylus, [`MasterCore::handle_device`], render [`MasterCore::poll_force`], and queue every
//! [`MasterCore::poll_transmit`] for the network. Time for the core is the tick's deadline in
//! µs since the station started. Nothing here blocks but the ticker: with `--record` every
//! sample, message, mode change, safety event and clock sample goes to the recorder's bounded
//! queue, dropped (and counted) when full.

use super::config_file::MasterFile;
use super::console::Command;
use super::devices::Devices;
use crate::{Exchange, Inbound, PeriodSummary, Ring, SessionEnd, Shutdown, StationClock, Ticker};
use std::collections::hash_map::RandomState;
use std::hash::{BuildHasher, Hasher};
use std::sync::Arc;
use teleop_master_core::core::{MasterCore, MasterStatus};
use teleop_record::{Entry, MasterSample, RecordSink, SafetyKind};
use teleop_wire::{Channel, EStopReason, Mode, SessionId};
use tracing::{info, warn};

/// What the loop needs.
pub struct LoopContext {
    /// The station's configuration.
    pub settings: MasterFile,
    /// The station clock.
    pub clock: StationClock,
    /// Bytes to and from the network.
    pub exchange: Arc<Exchange>,
    /// Console commands.
    pub commands: Arc<Ring<Command>>,
    /// The stop flag.
    pub shutdown: Shutdown,
    /// Where to record, with `--record`.
    pub record: Option<RecordSink<MasterSample>>,
    /// The HTTP API's publisher (absent with `--http off`).
    pub api: Option<super::api::LoopApi>,
}

/// Starts the loop thread. It runs until the stop flag is set; an error (a core that cannot
/// be built) sets the flag too.
pub fn spawn(ctx: LoopContext) -> std::io::Result<std::thread::JoinHandle<anyhow::Result<()>>> {
    ctx.shutdown
        .clone()
        .spawn_loop("haptic-loop", move || run(ctx))
}

/// A fresh session id (random: DESIGN.md has the master choose it).
fn session_id() -> SessionId {
    SessionId(RandomState::new().build_hasher().finish())
}

fn run(ctx: LoopContext) -> anyhow::Result<()> {
    let LoopContext {
        settings,
        clock,
        exchange,
        commands,
        shutdown,
        record,
        mut api,
    } = ctx;
    let cfg = settings.station;
    let mut rec = Tap::new(record, cfg.stale_after_ms);
    let mut hand = Devices::new(&settings.operator, &settings.devices, clock.now_us())?;
    let mut ticker = Ticker::at_rate(clock, cfg.rate_hz);
    let dt_s = ticker.period_us() as f64 * 1e-6;
    let status_every_us = (settings.log.status_every_s * 1e6) as u64;
    let mut mode = cfg.mode;
    let mut session = 0u64;
    let mut link_up = false;
    let mut core = MasterCore::new(cfg, session_id())?;
    // Ask the slave for our mode after the new session's first tick (after its Hello).
    let mut announce_mode = false;
    // The e-stop outlives a session: latched until reset, whatever the link does.
    let mut latched: Option<EStopReason> = None;
    let mut ever_connected = false;
    let (mut ordered, mut datagrams, mut cmds) = (Vec::new(), Vec::new(), Vec::new());
    let mut watch = Watch::default();
    let mut next_status_us = status_every_us;
    let mut last_force_n = 0.0;
    info!(
        rate_hz = cfg.rate_hz,
        %mode,
        operator = %settings.operator.kind,
        "haptic loop running"
    );
    while !shutdown.is_triggered() {
        let tick = ticker.wait();
        let now = tick.due_us;
        let mut heard_stream = false;
        exchange.take_ordered(&mut ordered);
        for item in ordered.drain(..) {
            match item {
                Inbound::Up { session: s, peer } => {
                    session = s;
                    link_up = true;
                    ever_connected = true;
                    let id = session_id();
                    core = MasterCore::new(teleop_master_core::MasterConfig { mode, ..cfg }, id)?;
                    if let Some(a) = &mut api {
                        a.new_session(s, id);
                    }
                    announce_mode = true;
                    watch = Watch::default();
                    info!(%peer, session, "connected to the slave: new session, {mode} mode");
                }
                Inbound::Stream(p) if p.session == session => {
                    core.handle_stream(now, &p.bytes);
                    if let Some(a) = &mut api {
                        a.received(now, &p.bytes);
                    }
                    rec.message(now, false, Channel::Stream, &p.bytes);
                    heard_stream = true;
                }
                Inbound::Stream(_) => {}
                Inbound::Down { session: s, end } if s == session => {
                    link_up = false;
                    if end != SessionEnd::Stopped {
                        warn!(
                            session,
                            "link to the slave ended ({end}): the force fades out"
                        );
                    }
                }
                Inbound::Down { .. } => {}
            }
        }
        exchange.take_datagrams(&mut datagrams);
        for p in datagrams.drain(..).filter(|p| p.session == session) {
            core.handle_datagram(now, &p.bytes);
            if let Some(a) = &mut api {
                a.received(now, &p.bytes);
            }
            rec.message(now, false, Channel::Datagram, &p.bytes);
        }
        commands.drain_into(&mut cmds);
        for c in cmds.drain(..) {
            match c {
                Command::Mode(m) => {
                    mode = m;
                    info!(mode = %m, "mode requested (console or HTTP API)");
                    core.request_mode(now, m);
                }
                Command::EStop => {
                    warn!("e-stop requested (console or HTTP API)");
                    core.estop(now, EStopReason::Operator);
                }
                Command::Reset => {
                    info!("e-stop reset requested (console or HTTP API)");
                    core.reset(now);
                }
            }
        }

        let sample = hand.read(now, dt_s * (1 + tick.skipped) as f64, ever_connected);
        core.handle_device(now, sample);
        if announce_mode {
            announce_mode = false;
            core.request_mode(now, mode);
            if let Some(reason) = latched {
                warn!(%reason, "the e-stop is still latched: telling the slave");
                core.estop(now, reason);
            }
        }
        let force = core.poll_force();
        if let Some(f) = force {
            last_force_n = hand.render(f.rendered_n);
        }
        // Without a link the core's messages have nowhere to go (a new session starts afresh).
        while let Some(t) = core.poll_transmit() {
            if link_up {
                rec.message(now, true, t.channel, &t.bytes);
                exchange.send(session, t);
            }
        }

        let status = core.status(now);
        if rec.on() {
            rec.tick(now, &sample, force, last_force_n, &status, heard_stream);
        }
        latched = status.estop.map(EStopReason::from);
        if let Some(a) = &mut api {
            let requested_n = force.map(|f| f.rendered_n);
            a.tick(
                &tick,
                &status,
                &core,
                link_up,
                sample.x_mm,
                requested_n,
                last_force_n,
                &exchange,
            );
        }
        watch.log_changes(&status, &core);
        if status_every_us > 0 && now >= next_status_us {
            next_status_us = now + status_every_us;
            log_status(
                session,
                link_up,
                &status,
                last_force_n,
                hand.x_mm(),
                &ticker.take_stats(),
            );
        }
    }
    let s = ticker.take_stats();
    info!(overruns = s.overruns, "haptic loop stopped");
    Ok(())
}

/// The loop's side of the recording: the sink, and what was last recorded, to record
/// changes once. Does nothing without `--record`.
struct Tap {
    sink: Option<RecordSink<MasterSample>>,
    mode: Option<(Mode, Mode)>,
    estop: Option<u16>,
    stale: bool,
    stale_after_ms: f64,
    clock: Option<(i64, u64)>,
}

impl Tap {
    fn new(sink: Option<RecordSink<MasterSample>>, stale_after_ms: f64) -> Self {
        Tap {
            sink,
            stale_after_ms,
            mode: None,
            estop: None,
            stale: false,
            clock: None,
        }
    }

    fn on(&self) -> bool {
        self.sink.is_some()
    }

    fn put(&self, entry: Entry<MasterSample>) {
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

    /// The tick's sample and whatever changed: the mode, the e-stop, the link's freshness,
    /// and the clock sample when the control stream (heartbeats) spoke this tick.
    fn tick(
        &mut self,
        now: u64,
        sample: &teleop_master_core::core::DeviceSample,
        force: Option<teleop_master_core::core::MasterForce>,
        rendered_n: f64,
        s: &MasterStatus,
        heard_stream: bool,
    ) {
        self.put(Entry::Sample(MasterSample {
            t_us: now,
            x_mm: sample.x_mm,
            xdot_mm_s: sample.xdot_mm_s,
            predicted_n: force.map_or(f64::NAN, |f| f.predicted_n),
            rendered_n,
            mode: s.active_mode.to_string(),
            blend_hc: s.blend_hc,
            fade: s.fade,
        }));
        if self.mode != Some((s.active_mode, s.requested_mode)) {
            self.mode = Some((s.active_mode, s.requested_mode));
            self.put(Entry::Mode {
                t_us: now,
                mode: s.active_mode.to_string(),
                requested: (s.requested_mode != s.active_mode)
                    .then(|| s.requested_mode.to_string()),
            });
        }
        if s.estop != self.estop {
            self.estop = s.estop;
            let (state, detail) = match s.estop {
                Some(code) => ("latched", EStopReason::from(code).to_string()),
                None => ("cleared", String::new()),
            };
            self.put(Entry::Safety {
                t_us: now,
                kind: SafetyKind::Estop,
                state: state.into(),
                detail,
            });
        }
        let stale = s.connected && s.link_age_ms.is_none_or(|a| a > self.stale_after_ms);
        if stale != self.stale {
            self.stale = stale;
            self.put(Entry::Safety {
                t_us: now,
                kind: SafetyKind::Link,
                state: if stale { "fading" } else { "fresh" }.into(),
                detail: format!(
                    "link age {:.1} ms, fade {:.3}",
                    s.link_age_ms.unwrap_or(f64::NAN),
                    s.fade
                ),
            });
        }
        if let (Some(offset), Some(rtt)) = (s.clock_offset_us, s.rtt_us) {
            if heard_stream || self.clock != Some((offset, rtt)) {
                self.clock = Some((offset, rtt));
                self.put(Entry::Clock {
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
    hello: bool,
    active: Option<Mode>,
    stale: bool,
    estop: Option<u16>,
    invalid: u64,
}

impl Watch {
    fn log_changes(&mut self, s: &MasterStatus, core: &MasterCore) {
        if s.connected && !self.hello {
            info!("the slave said hello: session established");
        }
        self.hello = s.connected;
        if self.active != Some(s.active_mode) {
            if self.active.is_some() {
                info!(mode = %s.active_mode, "rendering mode changed");
            }
            self.active = Some(s.active_mode);
        }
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
        if s.estop != self.estop {
            match s.estop {
                Some(code) => warn!(reason = %EStopReason::from(code), "E-STOP latched"),
                None => info!("e-stop cleared"),
            }
            self.estop = s.estop;
        }
        if s.counters.wire.invalid > self.invalid {
            if let Some(e) = core.last_decode_error() {
                warn!(
                    invalid = s.counters.wire.invalid,
                    "dropped invalid messages from the slave; the last: {e}"
                );
            }
            self.invalid = s.counters.wire.invalid;
        }
    }
}

fn log_status(
    session: u64,
    link_up: bool,
    s: &MasterStatus,
    force_n: f64,
    x_mm: f64,
    p: &PeriodSummary,
) {
    info!(
        session,
        link_up,
        mode = %s.active_mode,
        force_n = format_args!("{force_n:.3}"),
        x_mm = format_args!("{x_mm:.2}"),
        fade = format_args!("{:.2}", s.fade),
        k = format_args!("{:.4}", s.k),
        b = format_args!("{:.2e}", s.b),
        n = format_args!("{:.2}", s.n),
        confidence = format_args!("{:.2}", s.confidence),
        link_age_ms = format_args!("{:.1}", s.link_age_ms.unwrap_or(f64::NAN)),
        rtt_us = s.rtt_us.unwrap_or(0),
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
