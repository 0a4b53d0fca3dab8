//! The control loop's skeleton, for either role: a dedicated thread on absolute deadlines
//! that owns the role's [`RoleLoop`] (its core and devices).
//!
//! Per tick, in the cores' documented call order: take the link events and control-stream
//! messages (a new session is announced to the role, which starts it afresh), then the
//! datagrams, then the commands of the console and the HTTP API; step the devices and the
//! core; queue every transmit for the network while the link is up (without a link the
//! core's messages have nowhere to go: a new session starts afresh); then record, publish
//! and log. Time for the core is the tick's deadline in µs since the station started.
//! Nothing here blocks but the ticker: with `--record` every sample, message, mode change
//! and safety event goes to the recorder's bounded queue ([`Tap`](crate::tap::Tap)), dropped (and counted)
//! when full.
//!
//! Once the stop flag is set (Ctrl-C, SIGTERM, `--duration-s`, or a network error that ends
//! the station) the loop does not just end: it ticks on, for at most [`STOP_BOUND_US`], until the
//! role has stopped its devices safely ([`RoleLoop::stopping`]: the master ramps the force to
//! 0 and sends a final zero, the slave sends the robot a hold). Nothing is sent to the peer
//! meanwhile; the link is closing.

use crate::config_file::StationFile;
use crate::role::{
    ApiOf, CommandOf, FileOf, LoopStart, Publish, Role, RoleApi, RoleLoop, SampleOf, SansIoCore,
};
use crate::tap::Tap;
use crate::{Exchange, Inbound, Ring, SessionEnd, Shutdown, StationClock, Ticker};
use std::sync::Arc;
use teleop_record::{LogLevel, RecordSink};
use teleop_wire::{Channel, SessionCore};

/// The longest the loop ticks on after the stop flag, µs: the master's stop ramp is at most
/// 50 ms (`stop_ramp_ms`), and a few ticks more.
pub const STOP_BOUND_US: u64 = 60_000;

/// What the loop needs.
pub struct LoopContext<R: Role> {
    /// The station's configuration.
    pub settings: FileOf<R>,
    /// The station clock.
    pub clock: StationClock,
    /// Bytes to and from the network.
    pub exchange: Arc<Exchange>,
    /// Commands from the console and the HTTP API.
    pub commands: Arc<Ring<CommandOf<R>>>,
    /// The stop flag.
    pub shutdown: Shutdown,
    /// Where to record, with `--record`.
    pub record: Option<RecordSink<SampleOf<R>>>,
    /// The HTTP API's publisher (absent with `--http off`).
    pub api: Option<ApiOf<R>>,
}

/// Starts the loop thread. It runs until the stop flag is set; an error (a core or a device
/// that cannot be built) sets the flag too.
pub fn spawn<R: Role>(
    ctx: LoopContext<R>,
) -> std::io::Result<std::thread::JoinHandle<anyhow::Result<()>>>
where
    FileOf<R>: Send,
    CommandOf<R>: Send,
{
    ctx.shutdown
        .clone()
        .spawn_loop(&R::SPEC.loop_thread(), move || run::<R>(ctx))
}

fn run<R: Role>(ctx: LoopContext<R>) -> anyhow::Result<()> {
    let LoopContext {
        settings,
        clock,
        exchange,
        commands,
        shutdown,
        record,
        mut api,
    } = ctx;
    let mut tap = Tap::new(record);
    let realtime = settings.realtime();
    if let Some(policy) = realtime.policy() {
        policy
            .apply_to_current_thread()
            .map_err(|e| anyhow::anyhow!("[realtime] the {}: {e}", R::SPEC.loop_name))?;
        tracing::info!(
            priority = policy.priority,
            cpu = ?policy.cpu,
            lock_memory = policy.lock_memory,
            spin_margin_us = realtime.spin_margin().as_micros() as u64,
            "{} runs under SCHED_FIFO",
            R::SPEC.loop_name
        );
    }
    let mut ticker =
        Ticker::at_rate(clock, settings.rate_hz()).with_spin_margin(realtime.spin_margin());
    let start_us = clock.now_us();
    let mut role = R::Loop::new(LoopStart {
        settings: &settings,
        start_us,
        period_us: ticker.period_us(),
    })?;
    let status_every_us = settings.log().status_every_us();
    let mut next_status_us = start_us + status_every_us;
    let mut session = 0u64;
    let mut link_up = false;
    let (mut ordered, mut datagrams, mut cmds) = (Vec::new(), Vec::new(), Vec::new());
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
                    let id = role.session_id(s);
                    role.core().handle_connected(now, id);
                    if let Some(a) = &mut api {
                        a.new_session(s, id);
                    }
                    role.session_up(now, s, peer);
                    let line = format!("session {id} up with {peer}");
                    tap.log(now, LogLevel::Info, "link", line);
                }
                Inbound::Stream(p) if p.session == session => {
                    role.core().handle_stream(now, &p.bytes);
                    if let Some(a) = &mut api {
                        a.received(now, &p.bytes, true);
                    }
                    tap.message(now, false, Channel::Stream, &p.bytes);
                    heard_stream = true;
                }
                Inbound::Stream(_) => {}
                Inbound::Down { session: s, end } if s == session => {
                    link_up = false;
                    role.core().handle_disconnected(now);
                    role.session_down(s, &end);
                    let level = match end {
                        SessionEnd::Stopped | SessionEnd::PeerClosed => LogLevel::Info,
                        SessionEnd::Lost(_) | SessionEnd::Overflow => LogLevel::Error,
                    };
                    tap.log(now, level, "link", format!("session ended: {end}"));
                }
                Inbound::Down { .. } => {}
            }
        }
        exchange.take_datagrams(&mut datagrams);
        for p in datagrams.drain(..).filter(|p| p.session == session) {
            role.core().handle_datagram(now, &p.bytes);
            if let Some(a) = &mut api {
                a.received(now, &p.bytes, false);
            }
            tap.message(now, false, Channel::Datagram, &p.bytes);
        }
        commands.drain_into(&mut cmds);
        for c in cmds.drain(..) {
            role.handle_command(now, c);
        }

        role.step(now, &tick);
        if role.core().poll_timeout().is_some_and(|due| due <= now) {
            role.core().handle_timeout(now);
        }
        role.core().log_events();
        while let Some(t) = role.core().poll_transmit() {
            if link_up {
                tap.message(now, true, t.channel, &t.bytes);
                exchange.send(session, t);
            }
        }
        role.after_transmit();

        let publish = Publish {
            tick: &tick,
            link_up,
            heard_stream,
            exchange: &exchange,
            tap: &mut tap,
            api: api.as_mut(),
        };
        role.publish(now, publish);
        if status_every_us > 0 && now >= next_status_us {
            next_status_us = now + status_every_us;
            role.log_status(now, session, link_up, &ticker.take_stats());
        }
    }
    stop::<R>(&mut role, &mut ticker);
    role.stopped(ticker.take_stats().overruns);
    Ok(())
}

/// The stop: the role's [`RoleLoop::stopping`] on every tick until it is done, for at most
/// [`STOP_BOUND_US`]. The core's transmits are dropped (the link is closing); the role's
/// device outputs go out ([`RoleLoop::after_transmit`]).
fn stop<R: Role>(role: &mut R::Loop, ticker: &mut Ticker) {
    let mut since_us = None;
    loop {
        let tick = ticker.wait();
        let now = tick.due_us;
        let since_us = *since_us.get_or_insert(now);
        let done = role.stopping(now, &tick);
        while role.core().poll_transmit().is_some() {}
        role.after_transmit();
        if done || now.saturating_sub(since_us) >= STOP_BOUND_US {
            break;
        }
    }
}

/// The `status` line every `[log] status_every_s`: the role's fields (`session`, `link_up`,
/// …, each followed by a comma), then the wire counters `wire` (received, invalid) and the
/// loop timing `period` (a [`PeriodSummary`](crate::PeriodSummary)) both roles end it with.
macro_rules! status_line {
    (wire: $wire:expr, period: $p:expr; $($fields:tt)*) => {
        tracing::info!(
            $($fields)*
            received = $wire.received,
            invalid = $wire.invalid,
            period_mean_us = format_args!("{:.1}", $p.mean_us),
            period_max_us = $p.max_us,
            period_p99_err_us = $p.p99_error_us,
            late_max_us = $p.late_max_us,
            busy_max_us = $p.busy_max_us,
            overruns = $p.overruns,
            "status"
        )
    };
}
pub(crate) use status_line;
