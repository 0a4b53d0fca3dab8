//! `[devices] kind = "udp"`: the stylus of an external haptic-device process, over the UDP
//! bridge of [`teleop_wire::bridge`] (docs/BRIDGE.md).
//!
//! Each tick the loop reads the newest valid `Stylus` packet; between packets the last one
//! holds. When none has arrived for `timeout_ms` (or none yet), the core is handed a
//! non-finite sample — its documented "no device" input: it renders zero force (through the
//! slew limit) and sends no position command, so the slave's watchdog holds and then
//! retracts, as for a lost link. The core's force goes back to the device as a `Force` packet
//! every tick.

use super::Master;
use crate::bridge::endpoint::BridgeCounters;
use crate::bridge::section::UdpDeviceSection;
use crate::bridge::station::StationLink;
use teleop_master_core::core::DeviceSample;
use teleop_wire::bridge::{Force, Payload};

/// The external haptic device (its newest stylus packet held by the link).
#[derive(Debug)]
pub struct UdpStylus {
    link: StationLink,
}

impl UdpStylus {
    /// Binds the bridge at station time `now_us`.
    pub fn open(section: &UdpDeviceSection<Master>, now_us: u64) -> anyhow::Result<Self> {
        Ok(UdpStylus {
            link: section.open_link(now_us)?,
        })
    }

    /// The stylus for this tick: the newest valid packet, the last one within the timeout,
    /// or a non-finite sample (the core's "no device") once silent.
    pub fn read(&mut self, now_us: u64) -> DeviceSample {
        self.link.poll(now_us);
        match self.link.held() {
            Some(Payload::Stylus(s)) => DeviceSample {
                x_mm: s.x_mm,
                xdot_mm_s: s.v_mm_s,
            },
            _ => DeviceSample {
                x_mm: f64::NAN,
                xdot_mm_s: f64::NAN,
            },
        }
    }

    /// Sends the core's force to the device; returns it (the device saturates on its own).
    pub fn render(&mut self, force_n: f64) -> f64 {
        self.link.send(Payload::Force(Force { f_n: force_n }));
        force_n
    }

    /// The last valid stylus position, mm (NaN before the first).
    pub fn x_mm(&self) -> f64 {
        match self.link.newest() {
            Some(Payload::Stylus(s)) => s.x_mm,
            _ => f64::NAN,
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
    use teleop_wire::bridge::{Kind, Stylus};

    #[test]
    fn holds_the_last_stylus_then_reports_no_device_and_sends_the_force() {
        let (dev, section) = FakeDevice::bind::<Master>();
        let mut stylus = UdpStylus::open(&section, 0).unwrap();
        assert!(stylus.read(0).x_mm.is_nan(), "no device yet");
        dev.connect(stylus.link.local_addr().unwrap());
        let send = |seq, x_mm| dev.send(seq, Payload::Stylus(Stylus { x_mm, v_mm_s: 1.0 }));
        send(1, 99.0); // outside x_range_mm: refused
        send(2, -4.0);
        let s = poll_until(|| stylus.read(1_000), |s| !s.x_mm.is_nan());
        assert_eq!(
            s,
            DeviceSample {
                x_mm: -4.0,
                xdot_mm_s: 1.0
            }
        );
        assert_eq!(stylus.counters().by_reason.out_of_range, 1);
        // Held within the timeout (100 ms), then no device.
        assert_eq!(stylus.read(101_000).x_mm, -4.0);
        assert!(stylus.read(101_001).x_mm.is_nan());
        assert!(stylus.read(101_001).xdot_mm_s.is_nan());
        stylus.render(1.25);
        let p = dev.recv(Kind::Force);
        assert_eq!(p.payload, Payload::Force(Force { f_n: 1.25 }));
        assert_eq!(p.t_us, 101_001);
    }

    #[test]
    fn the_device_renders_the_stations_force_and_zero_after_50_ms_of_silence() {
        use teleop_wire::bridge::silence::SILENCE_US;
        let (mut dev, section) = FakeDevice::bind::<Master>();
        let mut stylus = UdpStylus::open(&section, 0).unwrap();
        // The station renders 1.5 N every 1 ms for 10 ms; the device hears each at once.
        let mut felt = Vec::new();
        for ms in 1..=10u64 {
            stylus.read(ms * 1000);
            stylus.render(1.5);
            dev.hear(Kind::Force, ms * 1000);
            felt.push(dev.force_at(ms * 1000));
        }
        assert_eq!(felt[..5], [0.0, 0.5, 1.0, 1.5, 1.5], "up at 0.5 N per ms");
        // Then the station is gone (stopped, killed, stalled) while the device ticks on: the
        // force stays until the deadline, then ramps to 0 at 0.5 N per ms and stays there.
        let last_us = 10_000;
        let mut ms = 11;
        while ms * 1000 <= last_us + SILENCE_US {
            assert_eq!(dev.force_at(ms * 1000), 1.5, "{ms} ms");
            ms += 1;
        }
        let after: Vec<f64> = (ms..ms + 4).map(|ms| dev.force_at(ms * 1000)).collect();
        assert_eq!(after, [1.0, 0.5, 0.0, 0.0]);
        for ms in ms + 4..200 {
            assert_eq!(dev.force_at(ms * 1000), 0.0);
        }
        // The station is back: followed again, rising at the same rate.
        stylus.read(200_000);
        stylus.render(1.5);
        dev.hear(Kind::Force, 200_000);
        assert_eq!(dev.force_at(200_000), 0.5);
    }
}
