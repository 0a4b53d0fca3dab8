//! The master's devices, `[devices] kind`: the simulated surgeon ([`Operator`]) holding a
//! simulated Phantom Omni ([`HapticDevice`]), the lab's virtual-time harness's own
//! [`MasterWorld`] (`sim`), or an external haptic-device process over the UDP bridge (`udp`,
//! [`UdpStylus`]). The loop sees one [`Devices`] either way.

use super::bridge::UdpStylus;
use super::config_file::{DevicesSection, OperatorSection};
use teleop_master_core::core::DeviceSample;
use teleop_sim::device::HapticDevice;
use teleop_sim::operator::{Operator, Phase};
use teleop_sim::world::MasterWorld;
use teleop_wire::bridge::DeviceKind;

/// The haptic device of `[devices] kind`. Each tick: [`Devices::read`], give the sample to
/// the core, then [`Devices::render`] the core's force.
#[derive(Debug)]
pub enum Devices {
    /// The simulated surgeon and Omni.
    Sim(SimHand),
    /// An external device over the bridge.
    Udp(Box<UdpStylus>),
}

impl Devices {
    /// The devices of the configuration; `now_us` (station time) starts the bridge's
    /// silence clock.
    pub fn new(
        operator: &OperatorSection,
        devices: &DevicesSection,
        now_us: u64,
    ) -> anyhow::Result<Self> {
        Ok(match devices.kind {
            DeviceKind::Sim => Devices::Sim(SimHand::new(operator, devices)?),
            DeviceKind::Udp => Devices::Udp(Box::new(UdpStylus::open(&devices.udp, now_us)?)),
        })
    }

    /// The stylus reading at station time `now_us`, `dt_s` after the last. `go`: the
    /// simulated operator may start (the link is up); an external device moves on its own.
    pub fn read(&mut self, now_us: u64, dt_s: f64, go: bool) -> DeviceSample {
        match self {
            Devices::Sim(hand) => hand.read(dt_s, go),
            Devices::Udp(stylus) => stylus.read(now_us),
        }
    }

    /// The simulated operator's protocol phase; None with an external device.
    pub fn phase(&self) -> Option<Phase> {
        match self {
            Devices::Sim(hand) => Some(hand.phase()),
            Devices::Udp(_) => None,
        }
    }

    /// The simulated operator's clock, s, once it has started (None before, and with an
    /// external device): the lab's trial time, recorded so that analysis never replays.
    pub fn operator_s(&self) -> Option<f64> {
        match self {
            Devices::Sim(hand) => hand.operator_s(),
            Devices::Udp(_) => None,
        }
    }

    /// Applies the core's force; returns what the device exerts, N (the simulated Omni
    /// saturates it; an external device is sent it as it is).
    pub fn render(&mut self, force_n: f64) -> f64 {
        match self {
            Devices::Sim(hand) => hand.render(force_n),
            Devices::Udp(stylus) => stylus.render(force_n),
        }
    }

    /// The bridge's counters (received, valid, invalid by reason, …) with an external
    /// device; None with the simulated one. For status pages and metrics.
    pub fn bridge_counters(&self) -> Option<crate::bridge::endpoint::BridgeCounters> {
        match self {
            Devices::Sim(_) => None,
            Devices::Udp(stylus) => Some(stylus.counters()),
        }
    }

    /// The stylus position, mm.
    pub fn x_mm(&self) -> f64 {
        match self {
            Devices::Sim(hand) => hand.x_mm(),
            Devices::Udp(stylus) => stylus.x_mm(),
        }
    }
}

/// The hand on the stylus: the lab harness's [`MasterWorld`] on the station's clock. Each
/// tick: [`SimHand::read`], give the sample to the core, then [`SimHand::render`] the core's
/// force; the hand moves over the next tick under it.
#[derive(Debug)]
pub struct SimHand {
    world: MasterWorld,
    /// Operator time, s: runs only once the operator has started.
    t_s: f64,
    started: bool,
    x_mm: f64,
}

impl SimHand {
    /// The operator and device of the configuration.
    pub fn new(operator: &OperatorSection, devices: &DevicesSection) -> anyhow::Result<Self> {
        let op = Operator::new(operator.kind, operator.seed, operator.params())
            .map_err(|e| anyhow::anyhow!("[operator] {e}"))?;
        let device =
            HapticDevice::new(devices.omni).map_err(|e| anyhow::anyhow!("[devices.omni] {e}"))?;
        Ok(SimHand {
            world: MasterWorld::new(op, device),
            t_s: 0.0,
            started: false,
            x_mm: f64::NAN,
        })
    }

    /// The stylus reading after `dt_s` more of operator time. Until `go` is first true the
    /// operator rests at the start (a surgeon waits for the link before palpating).
    pub fn read(&mut self, dt_s: f64, go: bool) -> DeviceSample {
        self.started |= go;
        let tick = if self.started {
            self.t_s += dt_s;
            self.world.step(self.t_s, dt_s)
        } else {
            self.world.rest()
        };
        self.x_mm = tick.hand.x_mm;
        DeviceSample {
            x_mm: tick.reading.x_mm,
            xdot_mm_s: tick.reading.xdot_mm_s,
        }
    }

    /// Applies the core's force; returns what the motors exert (saturated), N.
    pub fn render(&mut self, force_n: f64) -> f64 {
        self.world.render(force_n)
    }

    /// The stylus position, mm.
    pub fn x_mm(&self) -> f64 {
        self.x_mm
    }

    /// The protocol phase the operator is in.
    pub fn phase(&self) -> Phase {
        self.world.phase()
    }

    /// Operator time, s, once the operator has started (None while it waits for the link).
    pub fn operator_s(&self) -> Option<f64> {
        self.started.then_some(self.t_s)
    }
}
