//! The slave's devices, `[devices] kind`: the simulated robot axis, force sensor and tissue,
//! the very [`SlaveWorld`] the lab's virtual-time harness steps — the physics at the sensor's
//! raw rate (10 kHz) up to each control tick, the sensor averaging it into that tick's
//! reading (`sim`) — or an external robot controller over the UDP bridge (`udp`,
//! [`UdpRobot`]). The loop sees one [`Devices`] either way.

use super::bridge::UdpRobot;
use super::config_file::DevicesSection;
use teleop_sim::environment::Environment;
use teleop_sim::robot::SlaveRobot;
use teleop_sim::sensor::ForceSensor;
use teleop_sim::world::SlaveWorld;
use teleop_slave_core::core::SlaveSample;
use teleop_wire::bridge::DeviceKind;

/// The robot side of `[devices] kind`. Each tick: [`Devices::sample`] (if there is one, to
/// the core), then [`Devices::actuate`] the core's target.
#[derive(Debug)]
pub enum Devices {
    /// The simulated robot, sensor and tissue.
    Sim(SlaveWorld),
    /// An external robot controller over the bridge.
    Udp(UdpRobot),
}

impl Devices {
    /// The devices of the configuration at station time `start_us`; `env` is the simulated
    /// tissue (unused with an external controller).
    pub fn new(devices: &DevicesSection, env: Environment, start_us: u64) -> anyhow::Result<Self> {
        Ok(match devices.kind {
            DeviceKind::Sim => Devices::Sim(sim_world(devices, env, start_us)?),
            DeviceKind::Udp => Devices::Udp(UdpRobot::open(&devices.udp, start_us)?),
        })
    }

    /// This tick's sample, if one arrived: the simulated world always has one; the external
    /// controller's newest valid packet, none on a quiet tick, a non-finite one once silent.
    pub fn sample(&mut self, now_us: u64) -> Option<SlaveSample> {
        match self {
            Devices::Sim(world) => {
                let r = world.sample(now_us);
                Some(SlaveSample {
                    x_mm: r.x_mm,
                    xdot_mm_s: r.xdot_mm_s,
                    force_n: r.force_n,
                })
            }
            Devices::Udp(robot) => robot.sample(now_us),
        }
    }

    /// The robot's new position target, mm, and velocity command, mm/s (0 but in wave mode;
    /// the bridge's `Command` carries the target only, docs/BRIDGE.md).
    pub fn actuate(&mut self, x_target_mm: f64, xdot_mm_s: f64) {
        match self {
            Devices::Sim(world) => world.actuate(x_target_mm, xdot_mm_s),
            Devices::Udp(robot) => robot.actuate(x_target_mm),
        }
    }

    /// The bridge's counters (received, valid, invalid by reason, …) with an external
    /// device; None with the simulated one. For status pages and metrics.
    pub fn bridge_counters(&self) -> Option<crate::bridge::endpoint::BridgeCounters> {
        match self {
            Devices::Sim(_) => None,
            Devices::Udp(robot) => Some(robot.counters()),
        }
    }

    /// The tissue surface at `now_us`, mm: the simulated one; 0 (the frame's origin) with an
    /// external controller, whose true surface the station cannot know.
    pub fn surface_mm(&self, now_us: u64) -> f64 {
        match self {
            Devices::Sim(world) => world.surface_mm(now_us),
            Devices::Udp(_) => 0.0,
        }
    }
}

/// The simulated robot (`[devices.robot]`), its sensor (`[devices.sensor]`, seeded with
/// `[devices] seed`) and `env`, at station time `start_us`.
fn sim_world(
    devices: &DevicesSection,
    env: Environment,
    start_us: u64,
) -> anyhow::Result<SlaveWorld> {
    let robot =
        SlaveRobot::new(devices.robot).map_err(|e| anyhow::anyhow!("[devices.robot] {e}"))?;
    let sensor = ForceSensor::new(devices.sensor, devices.seed)
        .map_err(|e| anyhow::anyhow!("[devices.sensor] {e}"))?;
    Ok(SlaveWorld::new(env, robot, sensor, start_us))
}
