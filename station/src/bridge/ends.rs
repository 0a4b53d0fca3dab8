//! The two ends of the bridge, as data: which device each station talks to, the packets it
//! sends, what the station does while it is silent or heard, and the `[devices.udp]`
//! defaults (ports on 127.0.0.1 as in docs/BRIDGE.md, the accepted position range).

use crate::bridge::station::Device;
use teleop_wire::bridge::Kind;

/// One station's end of the bridge: its device and its section's defaults.
#[derive(Debug, Clone, Copy)]
pub struct BridgeEnd {
    /// The device, for the bridge's log lines.
    pub device: Device,
    /// The default `bind` port (on 127.0.0.1).
    pub bind_port: u16,
    /// The default `peer` port (on 127.0.0.1).
    pub peer_port: u16,
    /// The default `x_range_mm`.
    pub x_range_mm: [f64; 2],
}

/// The master's end: an external haptic device sending the stylus, taking the force.
pub const HAPTIC_DEVICE: BridgeEnd = BridgeEnd {
    device: Device {
        name: "haptic device",
        sends: Kind::Stylus,
        when_silent: "rendering zero force, no commands to the slave",
        when_heard: "tracking the stylus",
    },
    bind_port: 7090,
    peer_port: 7091,
    x_range_mm: [-60.0, 60.0],
};

/// The slave's end: an external robot controller sending the robot's state and the
/// measured force, taking position commands.
pub const ROBOT_CONTROLLER: BridgeEnd = BridgeEnd {
    device: Device {
        name: "robot controller",
        sends: Kind::RobotState,
        when_silent: "holding the target, nothing goes to the master",
        when_heard: "sampling it",
    },
    bind_port: 7092,
    peer_port: 7093,
    x_range_mm: [-100.0, 100.0],
};
