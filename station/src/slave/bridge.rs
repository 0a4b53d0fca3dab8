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
use crate::bridge::section::{ForceMax, UdpDefaults};
use crate::bridge::station::{Device, StationLink};
use teleop_slave_core::core::SlaveSample;
use teleop_wire::bridge::{Command, Kind, Payload};

/// `[devices.udp]`: the bridge to an external robot controller.
pub type UdpDeviceSection = crate::bridge::section::UdpDeviceSection<Slave>;

impl UdpDefaults for Slave {
    const BIND_PORT: u16 = 7092;
    const PEER_PORT: u16 = 7093;
    const X_RANGE_MM: [f64; 2] = [-100.0, 100.0];
    type Force = ForceMax;
}

/// The robot controller, for the bridge's log lines.
const ROBOT: Device = Device {
    name: "robot controller",
    sends: Kind::RobotState,
    when_silent: "holding the target, nothing goes to the master",
    when_heard: "sampling it",
};

/// The external robot controller.
#[derive(Debug)]
pub struct UdpRobot {
    link: StationLink,
    target_mm: Option<f64>,
}

impl UdpRobot {
    /// Binds the bridge at station time `now_us`.
    pub fn open(section: &UdpDeviceSection, now_us: u64) -> anyhow::Result<Self> {
        let link = StationLink::open(&section.keys().endpoint, ROBOT, section.limits(), now_us)?;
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
    use std::net::UdpSocket;
    use std::time::{Duration, Instant};
    use teleop_wire::bridge::{decode, encode, Limits, Packet, RobotState};

    #[test]
    fn bad_sections_are_refused_by_key() {
        UdpDeviceSection::default().validate().unwrap();
        let e = |s: UdpDeviceSection| s.validate().unwrap_err().to_string();
        let s = e(UdpDeviceSection {
            bind: "0.0.0.0:7092".parse().unwrap(),
            ..Default::default()
        });
        assert!(
            s.starts_with("[devices.udp] bind = 0.0.0.0:7092: expected a loopback"),
            "{s}"
        );
        assert!(e(UdpDeviceSection {
            f_max_n: ForceMax(-1.0),
            ..Default::default()
        })
        .contains("f_max_n = -1"));
        assert!(e(UdpDeviceSection {
            x_range_mm: [f64::NAN, 1.0],
            ..Default::default()
        })
        .contains("x_range_mm"));
    }

    #[test]
    fn samples_skip_quiet_ticks_fail_when_silent_and_commands_repeat() {
        let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
        let section = UdpDeviceSection {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: robot.local_addr().unwrap(),
            ..Default::default()
        };
        let mut udp = UdpRobot::open(&section, 0).unwrap();
        robot.connect(udp.link.local_addr().unwrap()).unwrap();
        assert_eq!(udp.sample(0), None, "nothing yet, within the timeout");
        let send = |seq, f_n| {
            let p = Packet {
                seq,
                t_us: 0,
                payload: Payload::RobotState(RobotState {
                    x_mm: 2.0,
                    v_mm_s: 0.5,
                    f_n,
                }),
            };
            robot.send(&encode(&p)).unwrap();
        };
        send(1, 1e6); // beyond f_max_n: refused
        send(2, 1.5);
        let deadline = Instant::now() + Duration::from_secs(5);
        let mut s = udp.sample(5_000);
        while s.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
            s = udp.sample(5_000);
        }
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
        robot
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let mut buf = [0; 64];
        for t_us in [5_000, 10_000, 105_000] {
            let n = robot.recv(&mut buf).unwrap();
            let p = decode(&buf[..n], Kind::Command, &Limits::WIRE).unwrap();
            assert_eq!(p.payload, Payload::Command(Command { x_cmd_mm: 2.25 }));
            assert_eq!(p.t_us, t_us);
        }
    }
}
