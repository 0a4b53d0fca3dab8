//! Session-lifecycle scenarios in virtual time: the real cores, the simulated world and the
//! impairment model as in [`run`](super::run), plus what a live link does to a session — the
//! path going dark, the session ending (both shells told), a new session coming up — the
//! operator's e-stop, reset and mode requests, the slave's own e-stop and reset, and a hand
//! that leaves the operator model to move the stylus to a scripted place, each at a scripted
//! time.
//!
//! The driver makes exactly the core calls a live shell makes (see the core modules' docs):
//! per wake-up `handle_timeout` when `poll_timeout` is due, the received bytes of the current
//! session only, the device or sensor tick, then drains `poll_transmit` and `poll_event`; per
//! session `handle_connected` / `handle_disconnected`. Packets carry their session: what is
//! still in flight from an ended session is dropped on arrival, as a dead QUIC connection's
//! would be.

use super::config::TrialConfig;
use teleop_master_core::{DeviceSample, MasterConfig, MasterCore, MasterEvent};
use teleop_netem::{derive_seed, Netem, Payload};
use teleop_sim::device::{DeviceConfig, HapticDevice};
use teleop_sim::operator::{HandOutput, Operator, OperatorKind, OperatorParams, Phase};
use teleop_sim::robot::{RobotConfig, SlaveRobot};
use teleop_sim::sensor::{ForceSensor, SensorConfig};
use teleop_slave_core::{Engagement, SlaveConfig, SlaveCore, SlaveEvent, SlaveSample, Watchdog};
use teleop_wire::{Channel, EStopReason, Latches, Mode, SessionCore, SessionId};

/// What happens to the link, at the master's console, at the slave, or to the hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// The path goes dark both ways; neither shell notices (datagrams are lost, the reliable
    /// stream holds its messages).
    Cut,
    /// The path comes back within the same session (the held stream messages are delivered).
    Heal,
    /// The session ends (as a QUIC idle timeout or a close): both cores are told, what was in
    /// flight or held is lost. The path stays dark.
    Down,
    /// A new session comes up on a working path: both cores are told.
    Up,
    /// The operator latches the e-stop at the master.
    EStop,
    /// The operator resets the e-stop at the master.
    Reset,
    /// The operator asks the master for a mode.
    Mode(Mode),
    /// An e-stop latched at the slave (its HTTP API or button).
    SlaveEStop,
    /// The slave's own reset (its HTTP API): clears the slave's own latch only.
    SlaveReset,
    /// From now on the hand leaves the operator model: the stylus moves at `speed_mm_s` to
    /// `offset_mm` from where the slave's target is at this moment (in the frame of the
    /// commands: the stylus less the master's position offset), and stays there.
    HandToSlave {
        /// Where to, relative to the slave's target now, mm (positive: deeper).
        offset_mm: f64,
        /// How fast, mm/s.
        speed_mm_s: f64,
    },
}

/// A trial and what happens during it: (time s, action).
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The trial (its `outages_s` and `switches` are ignored: use the actions).
    pub trial: TrialConfig,
    /// The actions, at their times (s); applied at the first master tick at or after them.
    pub actions: Vec<(f64, Action)>,
}

/// One master tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterTick {
    /// µs.
    pub t_us: u64,
    /// The force the device rendered, N.
    pub rendered_n: f64,
    /// The fade factor.
    pub fade: f64,
    /// The e-stop is latched at the master.
    pub estop: bool,
    /// The latches in force at the master (its own, and what the slave reports).
    pub latches: Latches,
    /// While the slave waits for alignment, the stylus's distance from it as the master
    /// sees it, mm.
    pub alignment_mm: Option<f64>,
    /// The mode rendered.
    pub active: Mode,
    /// The hand's position relative to the true surface, mm.
    pub x_mm: f64,
    /// The stylus reading less the master's position offset (absolute, the frame of the
    /// commands), mm.
    pub stylus_mm: f64,
}

/// One slave tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlaveTick {
    /// µs.
    pub t_us: u64,
    /// The watchdog's state after the sample.
    pub watchdog: Watchdog,
    /// The robot's position target, mm (absolute).
    pub target_mm: f64,
    /// The e-stop is latched at the slave.
    pub estop: bool,
    /// The latches the slave holds, by origin.
    pub latches: Latches,
    /// Whether the slave follows the commands or waits for alignment.
    pub engagement: Engagement,
    /// The force the slave's sensor measured this sample, N.
    pub force_n: f64,
    /// Samples the force limit has held the target back, so far.
    pub force_limited: u64,
    /// The slave's mode.
    pub mode: Mode,
    /// Commands and wave variables the slave accepted so far this session.
    pub received: u64,
}

/// What a scenario did.
#[derive(Debug, Clone, Default)]
pub struct ScenarioOutput {
    /// Every master tick.
    pub master: Vec<MasterTick>,
    /// Every slave tick.
    pub slave: Vec<SlaveTick>,
    /// The master's events, with their time (µs).
    pub master_events: Vec<(u64, MasterEvent)>,
    /// The slave's events, with their time (µs).
    pub slave_events: Vec<(u64, SlaveEvent)>,
    /// When the operator's palpation phase began and ended (s), if it did.
    pub palpation_s: Option<(f64, f64)>,
}

/// Bytes of one session on the simulated path.
#[derive(Debug, Clone)]
struct Tagged {
    session: u64,
    bytes: Vec<u8>,
}

impl Payload for Tagged {
    fn wire_len(&self) -> usize {
        self.bytes.len()
    }
}

/// The four one-way paths (datagrams and the control stream, each direction).
struct Paths {
    down: Netem<Tagged>,
    up: Netem<Tagged>,
    down_ctl: Netem<Tagged>,
    up_ctl: Netem<Tagged>,
}

/// The link as the scenario has made it.
#[derive(Debug, Default)]
struct LinkState {
    session: u64,
    dark: bool,
    held_down: Vec<Tagged>,
    held_up: Vec<Tagged>,
}

/// Runs a scenario to its end. Deterministic: the same scenario gives the same output.
pub fn run_scenario(sc: &Scenario) -> Result<ScenarioOutput, String> {
    let cfg = &sc.trial;
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let mut params = OperatorParams::default();
    if cfg.env.switches() {
        params.palpation.cycles = 2;
        params.palpation.palpation_s = 12.0;
    }
    let mut operator =
        Operator::new(cfg.operator, derive_seed(cfg.seed, 10), params).map_err(|x| e(&x))?;
    let x0 = match cfg.operator {
        OperatorKind::Palpation | OperatorKind::Hold => params.palpation.start_mm,
        OperatorKind::Sine => params.sine.x0_mm,
    };
    let mut env = cfg.env.env.clone();
    let mut link = LinkState {
        session: cfg.seed,
        ..LinkState::default()
    };
    let mut master = MasterCore::new(
        MasterConfig {
            mode: cfg.mode,
            ..cfg.master
        },
        SessionId(link.session),
    )
    .map_err(|x| e(&x))?;
    let mut slave = SlaveCore::new(
        SlaveConfig {
            mode: cfg.mode,
            ..cfg.slave
        },
        SessionId(link.session),
    )
    .map_err(|x| e(&x))?;
    let [down, up, down_ctl, up_ctl] = cfg.netems().map_err(|x| e(&x))?;
    let mut p = Paths {
        down,
        up,
        down_ctl,
        up_ctl,
    };
    let mut device = HapticDevice::new(DeviceConfig::default()).map_err(|x| e(&x))?;
    let mut robot = SlaveRobot::new(RobotConfig {
        x0_mm: x0,
        ..RobotConfig::default()
    })
    .map_err(|x| e(&x))?;
    let mut sensor =
        ForceSensor::new(SensorConfig::default(), derive_seed(cfg.seed, 5)).map_err(|x| e(&x))?;
    let (mut felt_n, mut target_mm, mut xdot_cmd_mm_s) = (0.0, x0, 0.0);
    let mut hand = Hand {
        last: HandOutput {
            x_mm: x0,
            xdot_mm_s: 0.0,
            x_intent_mm: x0,
        },
        script: None,
    };

    let master_dt_us = (1e6 / cfg.master.rate_hz).round() as u64;
    let slave_dt_us = (1e6 / cfg.slave.rate_hz).round() as u64;
    let sub_us = 100u64;
    let end_us = (cfg.duration_s * 1e6).round() as u64;
    let mut actions: Vec<(u64, Action)> = sc
        .actions
        .iter()
        .map(|&(t, a)| ((t * 1e6).round() as u64, a))
        .collect();
    actions.sort_by_key(|a| std::cmp::Reverse(a.0));
    let mut out = ScenarioOutput::default();
    let mut palpation: (Option<f64>, Option<f64>) = (None, None);
    let (mut next_master, mut next_slave) = (0u64, slave_dt_us);
    let mut physics_us = 0u64;
    let mut now = 0u64;
    loop {
        let t = [
            Some(next_master),
            Some(next_slave),
            master.poll_timeout(),
            slave.poll_timeout(),
            p.down.poll_timeout(),
            p.up.poll_timeout(),
            p.down_ctl.poll_timeout(),
            p.up_ctl.poll_timeout(),
        ]
        .into_iter()
        .flatten()
        .map(|t| t.max(now))
        .min()
        .expect("ticks are always scheduled");
        if t > end_us {
            break;
        }
        now = t;
        // Only the current session's packets arrive: an ended session's are dropped.
        let session = link.session;
        let mine = |x: Tagged| (x.session == session).then_some(x.bytes);
        while let Some(x) = p.down_ctl.poll_transmit(t) {
            mine(x).inspect(|b| slave.handle_stream(t, b));
        }
        while let Some(x) = p.down.poll_transmit(t) {
            mine(x).inspect(|b| slave.handle_datagram(t, b));
        }
        while let Some(x) = p.up_ctl.poll_transmit(t) {
            mine(x).inspect(|b| master.handle_stream(t, b));
        }
        while let Some(x) = p.up.poll_transmit(t) {
            mine(x).inspect(|b| master.handle_datagram(t, b));
        }
        if master.poll_timeout().is_some_and(|d| d <= t) {
            master.handle_timeout(t);
        }
        if slave.poll_timeout().is_some_and(|d| d <= t) {
            slave.handle_timeout(t);
        }

        if t == next_slave {
            let mut reading = None;
            while physics_us < t {
                let ts = physics_us as f64 * 1e-6;
                let st = robot.state();
                let f = env.force_n(ts, st.x_mm, st.xdot_mm_s);
                reading = sensor.push(f).or(reading);
                robot.step_velocity(sub_us as f64 * 1e-6, target_mm, xdot_cmd_mm_s, f);
                physics_us += sub_us;
            }
            let st = robot.state();
            let force_n = reading.unwrap_or(0.0);
            slave.handle_sample(
                t,
                SlaveSample {
                    x_mm: st.x_mm,
                    xdot_mm_s: st.xdot_mm_s,
                    force_n,
                },
            );
            if let Some(a) = slave.poll_actuation() {
                target_mm = a.x_target_mm;
                xdot_cmd_mm_s = a.xdot_mm_s;
            }
            let s = slave.status();
            out.slave.push(SlaveTick {
                t_us: t,
                watchdog: s.watchdog,
                target_mm,
                estop: s.estop.is_some(),
                latches: s.latches,
                engagement: s.engagement,
                force_n,
                force_limited: s.limits.force,
                mode: s.mode,
                received: s.counters.wire.received,
            });
            next_slave += slave_dt_us;
        }
        if t == next_master {
            let ts = t as f64 * 1e-6;
            while actions.last().is_some_and(|a| a.0 <= t) {
                let (_, a) = actions.pop().expect("checked");
                match a {
                    Action::HandToSlave {
                        offset_mm,
                        speed_mm_s,
                    } => {
                        // In the frame the master commands: the stylus less its offset.
                        let goal = target_mm + offset_mm + master.offset_mm();
                        hand.script = Some((goal, speed_mm_s))
                    }
                    a => act(a, t, &mut link, &mut p, &mut master, &mut slave),
                }
            }
            let dt = master_dt_us as f64 * 1e-6;
            let hand = match hand.script {
                Some((goal, speed)) => hand.scripted(goal, speed, dt),
                None if t == 0 => hand.set(operator.step(0.0, 0.0, 0.0)),
                None => hand.set(operator.step(ts - dt, dt, felt_n)),
            };
            match operator.phase() {
                Phase::Palpation if palpation.0.is_none() => palpation.0 = Some(ts),
                Phase::Retraction | Phase::Done
                    if palpation.0.is_some() && palpation.1.is_none() =>
                {
                    palpation.1 = Some(ts)
                }
                _ => {}
            }
            let reading = device.read(ts, hand.x_mm, hand.xdot_mm_s);
            master.handle_device(
                t,
                DeviceSample {
                    x_mm: reading.x_mm,
                    xdot_mm_s: reading.xdot_mm_s,
                },
            );
            let force = master.poll_force().expect("one force per tick");
            felt_n = device.render_force(force.rendered_n);
            let s = master.status(t);
            out.master.push(MasterTick {
                t_us: t,
                rendered_n: felt_n,
                fade: s.fade,
                estop: s.estop.is_some(),
                latches: s.latches,
                alignment_mm: s.alignment.and_then(|a| a.distance_mm),
                active: s.active_mode,
                x_mm: hand.x_mm - env.surface_mm(ts),
                stylus_mm: reading.x_mm - master.offset_mm(),
            });
            next_master += master_dt_us;
        }

        // Send what the cores queued, on the current session's path.
        let tag = |bytes| Tagged {
            session: link.session,
            bytes,
        };
        while let Some(tx) = master.poll_transmit() {
            match tx.channel {
                Channel::Datagram if link.dark => {}
                Channel::Datagram => p.down.handle_packet(t, tag(tx.bytes)),
                Channel::Stream if link.dark => link.held_down.push(tag(tx.bytes)),
                Channel::Stream => p.down_ctl.handle_packet(t, tag(tx.bytes)),
            }
        }
        while let Some(tx) = slave.poll_transmit() {
            match tx.channel {
                Channel::Datagram if link.dark => {}
                Channel::Datagram => p.up.handle_packet(t, tag(tx.bytes)),
                Channel::Stream if link.dark => link.held_up.push(tag(tx.bytes)),
                Channel::Stream => p.up_ctl.handle_packet(t, tag(tx.bytes)),
            }
        }
        out.master_events
            .extend(std::iter::from_fn(|| master.poll_event()).map(|e| (t, e)));
        out.slave_events
            .extend(std::iter::from_fn(|| slave.poll_event()).map(|e| (t, e)));
    }
    let end_s = end_us as f64 * 1e-6;
    out.palpation_s = palpation.0.map(|a| (a, palpation.1.unwrap_or(end_s)));
    Ok(out)
}

/// The hand on the stylus: the operator model's, or, once scripted, moved to a goal at a
/// speed (mm, mm/s).
struct Hand {
    last: HandOutput,
    script: Option<(f64, f64)>,
}

impl Hand {
    fn set(&mut self, h: HandOutput) -> HandOutput {
        self.last = h;
        h
    }

    /// One tick of `dt_s` towards `goal_mm` at `speed_mm_s`.
    fn scripted(&mut self, goal_mm: f64, speed_mm_s: f64, dt_s: f64) -> HandOutput {
        let step = (goal_mm - self.last.x_mm).clamp(-speed_mm_s * dt_s, speed_mm_s * dt_s);
        let x_mm = self.last.x_mm + step;
        self.set(HandOutput {
            x_mm,
            xdot_mm_s: step / dt_s,
            x_intent_mm: x_mm,
        })
    }
}

/// Applies one scripted action at `t_us` (the hand's are the driver's own).
fn act(
    a: Action,
    t_us: u64,
    link: &mut LinkState,
    p: &mut Paths,
    master: &mut MasterCore,
    slave: &mut SlaveCore,
) {
    match a {
        Action::Cut => link.dark = true,
        Action::Heal => {
            link.dark = false;
            for b in link.held_down.drain(..) {
                p.down_ctl.handle_packet(t_us, b);
            }
            for b in link.held_up.drain(..) {
                p.up_ctl.handle_packet(t_us, b);
            }
        }
        Action::Down => {
            link.dark = true;
            link.held_down.clear();
            link.held_up.clear();
            master.handle_disconnected(t_us);
            slave.handle_disconnected(t_us);
        }
        Action::Up => {
            link.dark = false;
            link.session += 1;
            let id = SessionId(link.session);
            slave.handle_connected(t_us, id);
            master.handle_connected(t_us, id);
        }
        Action::EStop => master.estop(t_us, EStopReason::Operator),
        Action::Reset => master.reset(t_us),
        Action::Mode(m) => master.request_mode(t_us, m),
        Action::SlaveEStop => slave.estop(t_us, EStopReason::Operator),
        Action::SlaveReset => slave.reset(t_us),
        Action::HandToSlave { .. } => {}
    }
}
