//! The slave's devices, `[devices] kind`: the simulated robot axis, force sensor and tissue,
//! stepped as the lab's virtual-time harness steps them — the physics at the sensor's raw
//! rate (10 kHz) up to each control tick, the sensor averaging it into that tick's reading
//! (`sim`) — or an external robot controller over the UDP bridge (`udp`, [`UdpRobot`]). The
//! loop sees one [`Devices`] either way.

use super::bridge::UdpRobot;
use super::config_file::DevicesSection;
use teleop_sim::environment::Environment;
use teleop_sim::robot::SlaveRobot;
use teleop_sim::sensor::ForceSensor;
use teleop_slave_core::core::SlaveSample;
use teleop_wire::bridge::DeviceKind;

/// The robot side of `[devices] kind`. Each tick: [`Devices::sample`] (if there is one, to
/// the core), then [`Devices::actuate`] the core's target.
#[derive(Debug)]
pub enum Devices {
    /// The simulated robot, sensor and tissue.
    Sim(SimWorld),
    /// An external robot controller over the bridge.
    Udp(UdpRobot),
}

impl Devices {
    /// The devices of the configuration at station time `start_us`; `env` is the simulated
    /// tissue (unused with an external controller).
    pub fn new(devices: &DevicesSection, env: Environment, start_us: u64) -> anyhow::Result<Self> {
        Ok(match devices.kind {
            DeviceKind::Sim => Devices::Sim(SimWorld::new(devices, env, start_us)?),
            DeviceKind::Udp => Devices::Udp(UdpRobot::open(&devices.udp, start_us)?),
        })
    }

    /// This tick's sample, if one arrived: the simulated world always has one; the external
    /// controller's newest valid packet, none on a quiet tick, a non-finite one once silent.
    pub fn sample(&mut self, now_us: u64) -> Option<SlaveSample> {
        match self {
            Devices::Sim(world) => Some(world.sample(now_us)),
            Devices::Udp(robot) => robot.sample(now_us),
        }
    }

    /// The robot's new position target, mm.
    pub fn actuate(&mut self, x_target_mm: f64) {
        match self {
            Devices::Sim(world) => world.actuate(x_target_mm),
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

/// The robot, its sensor and what it touches.
#[derive(Debug)]
pub struct SimWorld {
    env: Environment,
    robot: SlaveRobot,
    sensor: ForceSensor,
    /// The physics has been stepped up to this time, µs on the station clock.
    physics_us: u64,
    /// One physics step, µs (the sensor's raw sample period).
    step_us: u64,
    target_mm: f64,
    force_n: f64,
}

impl SimWorld {
    /// The world at station time `start_us`, the tool at `[devices.robot] x0_mm`.
    pub fn new(devices: &DevicesSection, env: Environment, start_us: u64) -> anyhow::Result<Self> {
        let robot =
            SlaveRobot::new(devices.robot).map_err(|e| anyhow::anyhow!("[devices.robot] {e}"))?;
        let sensor = ForceSensor::new(devices.sensor, devices.seed)
            .map_err(|e| anyhow::anyhow!("[devices.sensor] {e}"))?;
        let step_us = (1e6 / devices.sensor.sample_rate_hz).round().max(1.0) as u64;
        Ok(SimWorld {
            env,
            robot,
            sensor,
            physics_us: start_us,
            step_us,
            target_mm: devices.robot.x0_mm,
            force_n: 0.0,
        })
    }

    /// Steps the physics up to `now_us` under the current target and returns the sample the
    /// core gets: the tool's position and velocity and the sensor's newest reading.
    pub fn sample(&mut self, now_us: u64) -> SlaveSample {
        let h = self.step_us as f64 * 1e-6;
        while self.physics_us < now_us {
            let t_s = self.physics_us as f64 * 1e-6;
            let st = self.robot.state();
            let f = self.env.force_n(t_s, st.x_mm, st.xdot_mm_s);
            if let Some(reading) = self.sensor.push(f) {
                self.force_n = reading;
            }
            self.robot.step(h, self.target_mm, f);
            self.physics_us += self.step_us;
        }
        let st = self.robot.state();
        SlaveSample {
            x_mm: st.x_mm,
            xdot_mm_s: st.xdot_mm_s,
            force_n: self.force_n,
        }
    }

    /// The robot's new position target, mm.
    pub fn actuate(&mut self, x_target_mm: f64) {
        self.target_mm = x_target_mm;
    }

    /// The tissue surface at `now_us`, mm (for the status line: depth = x − surface).
    pub fn surface_mm(&self, now_us: u64) -> f64 {
        self.env.surface_mm(now_us as f64 * 1e-6)
    }
}
