//! For the stations' bridge tests: a device process's socket on loopback, and the
//! `[devices.udp]` section that points a station at it. Like any device on the bridge it
//! follows the silence rule of [`teleop_wire::bridge::silence`]: what it renders (a haptic
//! device's force) or holds (a robot controller's target) comes from the station's packets as
//! they arrive ([`FakeDevice::hear`], at the test's own µs), and goes to zero force or a hold
//! once the station has been silent for longer than
//! [`SILENCE_US`](teleop_wire::bridge::silence::SILENCE_US).

use crate::bridge::section::{UdpDefaults, UdpDeviceSection};
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};
use teleop_wire::bridge::silence::{HapticOutput, RobotTarget};
use teleop_wire::bridge::{decode, encode, Kind, Limits, Packet, Payload};

/// The device's end of a bridge.
pub struct FakeDevice {
    socket: UdpSocket,
    force: HapticOutput,
    target: RobotTarget,
}

impl FakeDevice {
    /// A device socket on loopback, and a section with the station on any free port and
    /// the device as its peer (the other keys the station's defaults).
    pub fn bind<D: UdpDefaults>() -> (FakeDevice, UdpDeviceSection<D>) {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let section = UdpDeviceSection {
            bind: "127.0.0.1:0".parse().unwrap(),
            peer: socket.local_addr().unwrap(),
            ..Default::default()
        };
        let device = FakeDevice {
            socket,
            force: HapticOutput::new(),
            target: RobotTarget::new(),
        };
        (device, section)
    }

    /// Sends only to the station at `station` from now on.
    pub fn connect(&self, station: SocketAddr) {
        self.socket.connect(station).unwrap();
    }

    /// Sends one packet, stamped 0.
    pub fn send(&self, seq: u64, payload: Payload) {
        let p = Packet {
            seq,
            t_us: 0,
            payload,
        };
        self.socket.send(&encode(&p)).unwrap();
    }

    /// The next packet of `kind` from the station (within 5 s).
    pub fn recv(&self, kind: Kind) -> Packet {
        let mut buf = [0; 64];
        let n = self.socket.recv(&mut buf).unwrap();
        decode(&buf[..n], kind, &Limits::WIRE).unwrap()
    }

    /// [`FakeDevice::recv`], as heard at device time `now_us`: a `Force` or `Command` feeds
    /// the device's silence rule.
    pub fn hear(&mut self, kind: Kind, now_us: u64) -> Packet {
        let p = self.recv(kind);
        match p.payload {
            Payload::Force(f) => self.force.heard(now_us, f),
            Payload::Command(c) => self.target.heard(now_us, c),
            Payload::Stylus(_) | Payload::RobotState(_) => {}
        }
        p
    }

    /// The force this haptic device renders at `now_us`, N ([`HapticOutput::at`]).
    pub fn force_at(&mut self, now_us: u64) -> f64 {
        self.force.at(now_us)
    }

    /// The target this robot's position loop follows at `now_us` with the tool at `x_mm`
    /// ([`RobotTarget::at`]).
    pub fn target_at(&mut self, now_us: u64, x_mm: f64) -> f64 {
        self.target.at(now_us, x_mm)
    }
}

/// Calls `read` until it gives what `arrived` accepts (packets take a moment on loopback),
/// for at most 5 s; returns the last reading.
pub fn poll_until<T>(mut read: impl FnMut() -> T, arrived: impl Fn(&T) -> bool) -> T {
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut r = read();
    while !arrived(&r) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
        r = read();
    }
    r
}
