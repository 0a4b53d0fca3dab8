//! `[devices] kind = "udp"`: an external robot controller (robot, environment and force
//! sensor) over the UDP bridge of [`teleop_wire::bridge`] (docs/BRIDGE.md), in place of
//! the simulated world at the same point of the loop.
//!
//! Each tick the newest valid `RobotState` packet is the core's sample; a tick without one
//! gives the core no sample (it is driven per sensor sample). When none has arrived for
//! `timeout_ms` (or none yet), the core is handed a non-finite sample — its documented
//! "sensor failed" input: it holds the target and publishes nothing upstream, so the master's
//! stale-link fade takes the force away. The newest target goes back to the controller as a
//! `Command` packet every tick, from the first valid sample on.

use super::Slave;
use crate::bridge::endpoint::BridgeCounters;
use crate::bridge::section::UdpDeviceSection;
use crate::bridge::station::StationLink;
use teleop_slave_core::core::SlaveSample;
use teleop_wire::bridge::{Command, Payload};

/// The external robot controller.
#[derive(Debug)]
pub struct UdpRobot {
    link: StationLink,
    target_mm: Option<f64>,
}

impl UdpRobot {
    /// Binds the bridge at station time `now_us`.
    pub fn open(section: &UdpDeviceSection<Slave>, now_us: u64) -> anyhow::Result<Self> {
        let link = section.open_link(now_us)?;
        Ok(UdpRobot {
            link,
            target_mm: None,
        })
    }

    /// The sample for this tick: the newest valid packet; none on a tick without one (the
    /// last target is sent again); a non-finite sample (the core's "sensor failed") once
    /// silent.
    pub fn sample(&mut self, now_us: u64) -> Option<SlaveSample> {
        let fresh = match self.link.poll(now_us) {
            Some(Payload::RobotState(r)) => Some(SlaveSample {
                x_mm: r.x_mm,
                xdot_mm_s: r.v_mm_s,
                force_n: r.f_n,
            }),
            _ => None,
        };
        if fresh.is_some() {
            return fresh;
        }
        if self.link.is_silent() {
            return Some(SlaveSample {
                x_mm: f64::NAN,
                xdot_mm_s: f64::NAN,
                force_n: f64::NAN,
            });
        }
        // No sample this tick: the core does not act, the controller keeps its target.
        self.send_target();
        None
    }

    /// The core's new position target, mm: sent now.
    pub fn actuate(&mut self, x_target_mm: f64) {
        self.target_mm = Some(x_target_mm);
        self.send_target();
    }

    fn send_target(&mut self) {
        if let Some(x_cmd_mm) = self.target_mm {
            self.link.send(Payload::Command(Command { x_cmd_mm }));
        }
    }

    /// The bridge's counters.
    pub fn counters(&self) -> BridgeCounters {
        self.link.counters()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::fake_device::{poll_until, FakeDevice};
    use teleop_wire::bridge::{Kind, RobotState};

    #[test]
    fn samples_skip_quiet_ticks_fail_when_silent_and_commands_repeat() {
        let (robot, section) = FakeDevice::bind::<Slave>();
        let mut udp = UdpRobot::open(&section, 0).unwrap();
        robot.connect(udp.link.local_addr().unwrap());
        assert_eq!(udp.sample(0), None, "nothing yet, within the timeout");
        let send = |seq, f_n| {
            let state = RobotState {
                x_mm: 2.0,
                v_mm_s: 0.5,
                f_n,
            };
            robot.send(seq, Payload::RobotState(state));
        };
        send(1, 1e6); // beyond f_max_n: refused
        send(2, 1.5);
        let s = poll_until(|| udp.sample(5_000), Option::is_some);
        assert_eq!(
            s,
            Some(SlaveSample {
                x_mm: 2.0,
                xdot_mm_s: 0.5,
                force_n: 1.5
            })
        );
        assert_eq!(udp.counters().by_reason.out_of_range, 1);
        udp.actuate(2.25);
        assert_eq!(udp.sample(10_000), None, "a quiet tick");
        assert_eq!(udp.sample(105_000), None, "still within the timeout");
        let s = udp.sample(105_001).expect("silent: a failed sample");
        assert!(s.x_mm.is_nan() && s.force_n.is_nan());
        for t_us in [5_000, 10_000, 105_000] {
            let p = robot.recv(Kind::Command);
            assert_eq!(p.payload, Payload::Command(Command { x_cmd_mm: 2.25 }));
            assert_eq!(p.t_us, t_us);
        }
    }

    #[test]
    fn the_robot_follows_the_stations_target_and_holds_where_it_is_after_50_ms_of_silence() {
        use teleop_wire::bridge::silence::SILENCE_US;
        let (mut robot, section) = FakeDevice::bind::<Slave>();
        let mut udp = UdpRobot::open(&section, 0).unwrap();
        let mut x_mm = 0.0;
        for tick in 1..=10u64 {
            let now_us = tick * 5_000;
            udp.actuate(tick as f64 * 0.4);
            robot.hear(Kind::Command, now_us);
            x_mm += 0.5 * (robot.target_at(now_us, x_mm) - x_mm);
        }
        assert_eq!(robot.target_at(50_000, x_mm), 4.0, "following the station");
        // Silent after the last command at 50 ms: still following at the deadline, then the
        // target is where the tool is, held while it coasts.
        assert_eq!(robot.target_at(50_000 + SILENCE_US, x_mm), 4.0);
        let held = robot.target_at(50_001 + SILENCE_US, x_mm);
        assert_eq!(held, x_mm);
        assert!(held < 4.0, "the tool lagged the target: {held}");
        assert_eq!(robot.target_at(200_000, x_mm + 0.1), held);
    }
}
