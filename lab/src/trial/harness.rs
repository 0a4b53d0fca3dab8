//! The virtual-time loop.

use super::config::TrialConfig;
use super::records::{MasterRow, ParamsRow, Records, SlaveRow};
use teleop_control::energy::EnergyObserver;
use teleop_master_core::{DeviceSample, MasterCore};
use teleop_netem::{derive_seed, Netem};
use teleop_sim::device::{DeviceConfig, HapticDevice};
use teleop_sim::operator::{Operator, OperatorKind, OperatorParams, Phase};
use teleop_sim::robot::{RobotConfig, SlaveRobot};
use teleop_sim::sensor::{ForceSensor, SensorConfig};
use teleop_sim::world::{MasterWorld, SlaveWorld};
use teleop_slave_core::{SlaveCore, SlaveSample};
use teleop_wire::{Channel, SessionCore, SessionId};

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
    hand: MasterWorld,
    tool: SlaveWorld,
    energy: EnergyObserver,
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
    let [down, up, down_ctl, up_ctl] = cfg.netems().map_err(|e| e.to_string())?;
    let mut params = OperatorParams::default();
    if cfg.env.switches() {
        // Chapter 6: insert, palpate, retract in the first material, then again in the second.
        params.palpation.cycles = 2;
        params.palpation.palpation_s = 12.0;
    }
    let operator = Operator::new(cfg.operator, derive_seed(cfg.seed, 10), params)
        .map_err(|e| e.to_string())?;
    let x0 = match cfg.operator {
        OperatorKind::Palpation | OperatorKind::Hold => params.palpation.start_mm,
        OperatorKind::Sine => params.sine.x0_mm,
    };
    let mut env = cfg.env.env.clone();
    env.set_reference_physics(cfg.reference_physics);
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
        down,
        up,
        down_ctl,
        up_ctl,
        hand: MasterWorld::new(
            operator,
            HapticDevice::new(DeviceConfig::default()).map_err(|e| e.to_string())?,
        ),
        // 10 kHz physics and force sensor, averaged to the sensor's 200 Hz.
        tool: SlaveWorld::new(
            env,
            SlaveRobot::new(RobotConfig {
                x0_mm: x0,
                ..RobotConfig::default()
            })
            .map_err(|e| e.to_string())?,
            ForceSensor::new(SensorConfig::default(), derive_seed(cfg.seed, 5))
                .map_err(|e| e.to_string())?,
            0,
        ),
        energy: EnergyObserver::default(),
        uplink: 0,
    };
    let master_dt_us = (1e6 / cfg.master.rate_hz).round() as u64;
    let slave_dt_us = (1e6 / cfg.slave.rate_hz).round() as u64;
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
            // Physics from the last sample to now; the sensor's newest reading.
            let st = w.tool.sample(t);
            w.slave.handle_sample(
                t,
                SlaveSample {
                    x_mm: st.x_mm,
                    xdot_mm_s: st.xdot_mm_s,
                    force_n: st.force_n,
                },
            );
            if let Some(a) = w.slave.poll_actuation() {
                w.tool.actuate(a.x_target_mm, a.xdot_mm_s);
            }
            let ts = t as f64 * 1e-6;
            let surface = w.tool.surface_mm(t);
            let status = w.slave.status();
            rec.slave.push(SlaveRow {
                time_s: ts,
                x_mm: st.x_mm - surface,
                xdot_mm_s: st.xdot_mm_s,
                force_n: st.force_n,
                target_mm: w.tool.target_mm() - surface,
                in_contact: status.in_contact,
                surface_mm: surface,
                estimate: status.estimate,
                model_version: status.updates,
            });
            if let Some(e) = w.slave.last_estimate().filter(|_| w.slave.in_contact()) {
                rec.params.push(ParamsRow::from_estimate(ts, &e));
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
            let tick = if t == 0 {
                w.hand.rest()
            } else {
                w.hand.step(ts, dt)
            };
            let (hand, reading) = (tick.hand, tick.reading);
            match w.hand.phase() {
                Phase::Palpation if palpation.0.is_none() => palpation.0 = Some(ts),
                Phase::Retraction | Phase::Done
                    if palpation.0.is_some() && palpation.1.is_none() =>
                {
                    palpation.1 = Some(ts)
                }
                _ => {}
            }
            w.master.handle_device(
                t,
                DeviceSample {
                    x_mm: reading.x_mm,
                    xdot_mm_s: reading.xdot_mm_s,
                },
            );
            let force = w.master.poll_force().expect("one force per tick");
            let felt_n = w.hand.render(force.rendered_n);
            // The work of the force felt over the hand's last move, at the true hand.
            let energy_mj = w.energy.step_position(hand.x_mm, felt_n);
            let surface = w.tool.surface_mm(t);
            rec.master.push(MasterRow {
                time_s: ts,
                x_mm: hand.x_mm - surface,
                xdot_mm_s: hand.xdot_mm_s,
                force_n: force.predicted_n,
                rendered_n: felt_n,
                energy_mj,
                blend_hc: w.master.blend_hc(),
                fade: w.master.fade(),
                mode: w.master.active_mode(),
                phase: Some(w.hand.phase()),
                offset_mm: w.master.offset_mm(),
                surface_mm: w.master.tank_spring().map_or(f64::NAN, |s| {
                    s.model.surface_mm - w.master.offset_mm() - surface
                }),
                model: w.master.rendered_model_version().is_some(),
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
        energy_mj: w.energy.energy_mj(),
        energy_min_mj: w.energy.min_mj(),
        invalid,
    })
}

use teleop_master_core::MasterConfig;
use teleop_slave_core::SlaveConfig;
