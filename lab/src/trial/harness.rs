//! The virtual-time loop.

use super::config::TrialConfig;
use super::records::{MasterRow, ParamsRow, Records, SlaveRow};
use teleop_master_core::{DeviceSample, MasterCore};
use teleop_netem::{derive_seed, Netem};
use teleop_sim::device::{DeviceConfig, HapticDevice};
use teleop_sim::operator::{Operator, OperatorKind, OperatorParams, Phase};
use teleop_sim::robot::{RobotConfig, SlaveRobot};
use teleop_sim::sensor::{ForceSensor, SensorConfig};
use teleop_slave_core::{SlaveCore, SlaveSample};
use teleop_wire::{Channel, SessionId};

/// A trial's records and the facts the metrics need.
#[derive(Debug, Clone)]
pub struct TrialOutput {
    /// Everything recorded.
    pub records: Records,
    /// When the operator's palpation phase began and ended (s), if it did.
    pub palpation_s: Option<(f64, f64)>,
    /// Upstream datagrams the slave sent.
    pub uplink_datagrams: u64,
    /// Final energy absorbed at the master port, mJ.
    pub energy_mj: f64,
    /// Running minimum of that energy, mJ.
    pub energy_min_mj: f64,
    /// Invalid envelopes counted by master and slave (must be 0 in a clean run).
    pub invalid: u64,
}

/// One run's mutable world.
struct World {
    master: MasterCore,
    slave: SlaveCore,
    down: Netem<Vec<u8>>,
    up: Netem<Vec<u8>>,
    down_ctl: Netem<Vec<u8>>,
    up_ctl: Netem<Vec<u8>>,
    operator: Operator,
    device: HapticDevice,
    robot: SlaveRobot,
    sensor: ForceSensor,
    felt_n: f64,
    target_mm: f64,
    hand_x_mm: f64,
    energy_mj: f64,
    energy_min_mj: f64,
    uplink: u64,
}

/// Which core a [`run_observed`] observer is called after.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ticked {
    /// The master's 1 kHz tick.
    Master,
    /// The slave's 200 Hz tick.
    Slave,
}

/// Runs one trial to completion. Deterministic: the same config gives the same output.
pub fn run(cfg: &TrialConfig) -> Result<TrialOutput, String> {
    run_observed(cfg, |_, _, _, _| {})
}

/// [`run`], calling `observe(t_us, which, master, slave)` after every master and slave tick,
/// so a test can follow the cores' internal state (watchdog, fade, blend) in virtual time.
pub fn run_observed(
    cfg: &TrialConfig,
    mut observe: impl FnMut(u64, Ticked, &MasterCore, &SlaveCore),
) -> Result<TrialOutput, String> {
    let session = SessionId(cfg.seed);
    let mut params = OperatorParams::default();
    if cfg.env.switches() {
        // Chapter 6: insert, palpate, retract in the first material, then again in the second.
        params.palpation.cycles = 2;
        params.palpation.palpation_s = 12.0;
    }
    let operator = Operator::new(cfg.operator, derive_seed(cfg.seed, 10), params)
        .map_err(|e| e.to_string())?;
    let x0 = match cfg.operator {
        OperatorKind::Palpation => params.palpation.start_mm,
        OperatorKind::Sine => params.sine.x0_mm,
    };
    let mut env = cfg.env.env.clone();
    let mut w = World {
        master: MasterCore::new(
            MasterConfig {
                mode: cfg.mode,
                ..cfg.master
            },
            session,
        )
        .map_err(|e| e.to_string())?,
        slave: SlaveCore::new(
            SlaveConfig {
                mode: cfg.mode,
                ..cfg.slave
            },
            session,
        )
        .map_err(|e| e.to_string())?,
        down: Netem::new(cfg.datagram_link(), derive_seed(cfg.seed, 1))
            .map_err(|e| e.to_string())?,
        up: Netem::new(cfg.datagram_link(), derive_seed(cfg.seed, 2)).map_err(|e| e.to_string())?,
        down_ctl: Netem::new(cfg.stream_link(), derive_seed(cfg.seed, 3))
            .map_err(|e| e.to_string())?,
        up_ctl: Netem::new(cfg.stream_link(), derive_seed(cfg.seed, 4))
            .map_err(|e| e.to_string())?,
        operator,
        device: HapticDevice::new(DeviceConfig::default()).map_err(|e| e.to_string())?,
        robot: SlaveRobot::new(RobotConfig {
            x0_mm: x0,
            ..RobotConfig::default()
        })
        .map_err(|e| e.to_string())?,
        sensor: ForceSensor::new(SensorConfig::default(), derive_seed(cfg.seed, 5))
            .map_err(|e| e.to_string())?,
        felt_n: 0.0,
        target_mm: x0,
        hand_x_mm: x0,
        energy_mj: 0.0,
        energy_min_mj: 0.0,
        uplink: 0,
    };
    let master_dt_us = (1e6 / cfg.master.rate_hz).round() as u64;
    let slave_dt_us = (1e6 / cfg.slave.rate_hz).round() as u64;
    let sub_us = 100u64; // 10 kHz physics and force sensor
    let end_us = (cfg.duration_s * 1e6).round() as u64;
    let mut switches: Vec<(u64, teleop_wire::Mode)> = cfg
        .switches
        .iter()
        .map(|&(t, m)| ((t * 1e6) as u64, m))
        .collect();
    switches.sort_by_key(|s| std::cmp::Reverse(s.0));
    let mut rec = Records {
        master: Vec::with_capacity((end_us / master_dt_us) as usize + 1),
        slave: Vec::with_capacity((end_us / slave_dt_us) as usize + 1),
        params: Vec::new(),
    };
    let mut palpation: (Option<f64>, Option<f64>) = (None, None);
    let (mut next_master, mut next_slave) = (0u64, slave_dt_us);
    let mut physics_us = 0u64;
    let (mut held_down, mut held_up): (Vec<Vec<u8>>, Vec<Vec<u8>>) = (Vec::new(), Vec::new());
    loop {
        let t = [
            Some(next_master),
            Some(next_slave),
            w.down.poll_timeout(),
            w.up.poll_timeout(),
            w.down_ctl.poll_timeout(),
            w.up_ctl.poll_timeout(),
        ]
        .into_iter()
        .flatten()
        .min()
        .expect("ticks are always scheduled");
        if t > end_us {
            break;
        }
        // A link cut: what is sent now is lost (datagrams) or held (the reliable stream, sent
        // on when the cut ends).
        let cut = cfg.cut_at(t);
        if !cut {
            for b in held_down.drain(..) {
                w.down_ctl.handle_packet(t, b);
            }
            for b in held_up.drain(..) {
                w.up_ctl.handle_packet(t, b);
            }
        }
        while let Some(b) = w.down_ctl.poll_transmit(t) {
            w.slave.handle_stream(t, &b);
        }
        while let Some(b) = w.down.poll_transmit(t) {
            w.slave.handle_datagram(t, &b);
        }
        while let Some(b) = w.up_ctl.poll_transmit(t) {
            w.master.handle_stream(t, &b);
        }
        while let Some(b) = w.up.poll_transmit(t) {
            w.master.handle_datagram(t, &b);
        }
        if t == next_slave {
            // Physics from the last sample to now at 10 kHz; the sensor averages it to 200 Hz.
            let mut reading = None;
            while physics_us < t {
                let ts = physics_us as f64 * 1e-6;
                let st = w.robot.state();
                let f = env.force_n(ts, st.x_mm, st.xdot_mm_s);
                reading = w.sensor.push(f).or(reading);
                w.robot.step(sub_us as f64 * 1e-6, w.target_mm, f);
                physics_us += sub_us;
            }
            let st = w.robot.state();
            let force_n = reading.unwrap_or(0.0);
            w.slave.handle_sample(
                t,
                SlaveSample {
                    x_mm: st.x_mm,
                    xdot_mm_s: st.xdot_mm_s,
                    force_n,
                },
            );
            if let Some(a) = w.slave.poll_actuation() {
                w.target_mm = a.x_target_mm;
            }
            let ts = t as f64 * 1e-6;
            let surface = env.surface_mm(ts);
            rec.slave.push(SlaveRow {
                time_s: ts,
                x_mm: st.x_mm - surface,
                xdot_mm_s: st.xdot_mm_s,
                force_n,
                target_mm: w.target_mm - surface,
                in_contact: w.slave.in_contact(),
            });
            if let Some(e) = w.slave.last_estimate().filter(|_| w.slave.in_contact()) {
                rec.params.push(ParamsRow {
                    time_s: ts,
                    k: e.params.k,
                    b: e.params.b,
                    n: e.params.n,
                    lambda: e.lambda,
                    e_est_n: e.e_est_n,
                    updated: e.updated,
                });
            }
            while let Some(tx) = w.slave.poll_transmit() {
                match tx.channel {
                    Channel::Datagram => {
                        w.uplink += 1;
                        if !cut {
                            w.up.handle_packet(t, tx.bytes)
                        }
                    }
                    Channel::Stream if cut => held_up.push(tx.bytes),
                    Channel::Stream => w.up_ctl.handle_packet(t, tx.bytes),
                }
            }
            observe(t, Ticked::Slave, &w.master, &w.slave);
            next_slave += slave_dt_us;
        }
        if t == next_master {
            let ts = t as f64 * 1e-6;
            while switches.last().is_some_and(|s| s.0 <= t) {
                let (_, m) = switches.pop().expect("checked");
                w.master.request_mode(t, m);
            }
            // The hand moves over the last tick under the force the device rendered.
            let dt = master_dt_us as f64 * 1e-6;
            let hand = if t == 0 {
                w.operator.step(0.0, 0.0, 0.0)
            } else {
                w.operator.step(ts - dt, dt, w.felt_n)
            };
            w.energy_mj += w.felt_n * (hand.x_mm - w.hand_x_mm);
            w.energy_min_mj = w.energy_min_mj.min(w.energy_mj);
            w.hand_x_mm = hand.x_mm;
            match w.operator.phase() {
                Phase::Palpation if palpation.0.is_none() => palpation.0 = Some(ts),
                Phase::Retraction | Phase::Done
                    if palpation.0.is_some() && palpation.1.is_none() =>
                {
                    palpation.1 = Some(ts)
                }
                _ => {}
            }
            let reading = w.device.read(ts, hand.x_mm, hand.xdot_mm_s);
            w.master.handle_device(
                t,
                DeviceSample {
                    x_mm: reading.x_mm,
                    xdot_mm_s: reading.xdot_mm_s,
                },
            );
            let force = w.master.poll_force().expect("one force per tick");
            w.felt_n = w.device.render_force(force.rendered_n);
            let surface = env.surface_mm(ts);
            rec.master.push(MasterRow {
                time_s: ts,
                x_mm: hand.x_mm - surface,
                xdot_mm_s: hand.xdot_mm_s,
                force_n: force.predicted_n,
                rendered_n: w.felt_n,
                energy_mj: w.energy_mj,
                blend_hc: w.master.blend_hc(),
            });
            while let Some(tx) = w.master.poll_transmit() {
                match tx.channel {
                    Channel::Datagram if cut => {}
                    Channel::Datagram => w.down.handle_packet(t, tx.bytes),
                    Channel::Stream if cut => held_down.push(tx.bytes),
                    Channel::Stream => w.down_ctl.handle_packet(t, tx.bytes),
                }
            }
            observe(t, Ticked::Master, &w.master, &w.slave);
            next_master += master_dt_us;
        }
    }
    let end_s = end_us as f64 * 1e-6;
    let palpation_s = palpation.0.map(|a| (a, palpation.1.unwrap_or(end_s)));
    let invalid =
        w.master.status(end_us).counters.wire.invalid + w.slave.status().counters.wire.invalid;
    Ok(TrialOutput {
        records: rec,
        palpation_s,
        uplink_datagrams: w.uplink,
        energy_mj: w.energy_mj,
        energy_min_mj: w.energy_min_mj,
        invalid,
    })
}

use teleop_master_core::MasterConfig;
use teleop_slave_core::SlaveConfig;
