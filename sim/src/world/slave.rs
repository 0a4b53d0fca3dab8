//! The slave side's physical world: robot, tissue and force sensor.

use crate::environment::Environment;
use crate::robot::SlaveRobot;
use crate::sensor::ForceSensor;

/// What the slave's control loop reads at a tick: the tool's state and the sensor's newest
/// reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlaveReading {
    /// Tool position, mm.
    pub x_mm: f64,
    /// Tool velocity, mm/s.
    pub xdot_mm_s: f64,
    /// The force sensor's newest reading, N (0 before its first block is full).
    pub force_n: f64,
}

/// The robot, its force sensor and what it touches.
///
/// Each control tick: [`SlaveWorld::sample`] steps the physics up to the tick's time under
/// the current target, then [`SlaveWorld::actuate`] sets the target for the next stretch.
#[derive(Debug, Clone)]
pub struct SlaveWorld {
    env: Environment,
    robot: SlaveRobot,
    sensor: ForceSensor,
    /// The physics has been stepped up to this time, µs.
    physics_us: u64,
    /// One physics step, µs: the sensor's raw sample period.
    step_us: u64,
    target_mm: f64,
    /// The velocity command, mm/s (0 but in wave mode).
    velocity_mm_s: f64,
    force_n: f64,
}

impl SlaveWorld {
    /// The world at time `start_us`: the tool at rest at its configured `x0_mm` and aiming
    /// there, the sensor's block empty.
    pub fn new(env: Environment, robot: SlaveRobot, sensor: ForceSensor, start_us: u64) -> Self {
        let step_us = (1e6 / sensor.config().sample_rate_hz).round().max(1.0) as u64;
        let target_mm = robot.config().x0_mm;
        SlaveWorld {
            env,
            robot,
            sensor,
            physics_us: start_us,
            step_us,
            target_mm,
            velocity_mm_s: 0.0,
            force_n: 0.0,
        }
    }

    /// Steps the physics up to `now_us` under the current target — the contact force from
    /// the tool's state at each step's start, the sensor fed it, the robot stepped under it —
    /// and returns what the loop reads.
    pub fn sample(&mut self, now_us: u64) -> SlaveReading {
        let h_s = self.step_us as f64 * 1e-6;
        while self.physics_us < now_us {
            let t_s = self.physics_us as f64 * 1e-6;
            let st = self.robot.state();
            let f_n = self.env.force_n(t_s, st.x_mm, st.xdot_mm_s);
            if let Some(reading) = self.sensor.push(f_n) {
                self.force_n = reading;
            }
            self.robot
                .step_velocity(h_s, self.target_mm, self.velocity_mm_s, f_n);
            self.physics_us += self.step_us;
        }
        let st = self.robot.state();
        SlaveReading {
            x_mm: st.x_mm,
            xdot_mm_s: st.xdot_mm_s,
            force_n: self.force_n,
        }
    }

    /// The robot's new position target, mm, and velocity command, mm/s
    /// ([`SlaveRobot::step_velocity`]; 0 for a position target alone).
    pub fn actuate(&mut self, x_target_mm: f64, velocity_mm_s: f64) {
        self.target_mm = x_target_mm;
        self.velocity_mm_s = velocity_mm_s;
    }

    /// The robot's position target, mm.
    pub fn target_mm(&self) -> f64 {
        self.target_mm
    }

    /// The tissue surface at `now_us`, mm (depth = x − surface).
    pub fn surface_mm(&self, now_us: u64) -> f64 {
        self.env.surface_mm(now_us as f64 * 1e-6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotConfig;
    use crate::sensor::SensorConfig;

    fn world(x0_mm: f64) -> SlaveWorld {
        let robot = SlaveRobot::new(RobotConfig {
            x0_mm,
            ..RobotConfig::default()
        })
        .unwrap();
        let sensor = ForceSensor::new(SensorConfig::default(), 7).unwrap();
        SlaveWorld::new(Environment::preset("foam").unwrap(), robot, sensor, 0)
    }

    #[test]
    fn a_tick_is_the_sub_steps_up_to_it_and_the_block_they_fill() {
        // 200 Hz ticks over the 10 kHz physics: 50 sub-steps, one sensor block, per tick.
        let mut w = world(0.0);
        let mut robot = SlaveRobot::new(RobotConfig::default()).unwrap();
        let mut sensor = ForceSensor::new(SensorConfig::default(), 7).unwrap();
        let mut env = Environment::preset("foam").unwrap();
        w.actuate(8.0, 0.0);
        let mut reading = 0.0;
        for tick in 1..=200u64 {
            let got = w.sample(tick * 5_000);
            for k in (tick - 1) * 50..tick * 50 {
                let st = robot.state();
                let f = env.force_n(k as f64 * 100.0 * 1e-6, st.x_mm, st.xdot_mm_s);
                reading = sensor.push(f).unwrap_or(reading);
                robot.step(100.0 * 1e-6, 8.0, f);
            }
            let st = robot.state();
            assert_eq!(
                (got.x_mm, got.xdot_mm_s, got.force_n),
                (st.x_mm, st.xdot_mm_s, reading)
            );
        }
        assert!(reading > 1.0, "8 mm deep in foam pushes back: {reading} N");
    }

    #[test]
    fn the_reading_holds_between_blocks_and_the_target_starts_at_x0() {
        let mut w = world(3.0);
        assert_eq!(w.target_mm(), 3.0);
        assert_eq!(w.sample(0).force_n, 0.0, "no physics yet");
        w.actuate(5.0, 0.0);
        let full = w.sample(5_000).force_n;
        assert!(full > 0.1, "3 mm deep in foam, one block: {full} N");
        assert_eq!(
            w.sample(5_050).force_n,
            full,
            "half a step: no new sub-step"
        );
        assert_eq!(
            w.sample(6_000).force_n,
            full,
            "10 of 50 sub-steps: still the last block"
        );
    }
}
