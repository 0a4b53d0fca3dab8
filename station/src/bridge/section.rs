//! `[devices.udp]`, the same section on both stations: the endpoint's keys and the accepted
//! ranges of the device's packets, with each station's defaults ([`UdpDefaults`]). The
//! slave's section has one key more, `f_max_n` (the measured force it accepts); the master
//! has none (a stylus carries no force) and refuses the key as unknown ([`NoForceKey`]).

use crate::bridge::endpoint::EndpointConfig;
use crate::bridge::station::{positive, OpenError, SectionError, SectionKeys, StationLink};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt::Debug;
use std::net::SocketAddr;
use teleop_wire::bridge::Limits;
use teleop_wire::validate::{Bounds, FORCE_N};

pub use crate::bridge::ends::BridgeEnd;

/// A station's side of `[devices.udp]`: the defaults, and the device at the other end.
pub trait UdpDefaults {
    /// The device at the other end and the section's defaults: one of [`crate::bridge::ends`].
    const END: BridgeEnd;
    /// The force key: `f_max_n` or none.
    type Force: ForceKey;
}

/// The section's force key, `f_max_n`, or its absence.
pub trait ForceKey:
    Debug + Clone + Copy + PartialEq + Default + Serialize + DeserializeOwned
{
    /// The accepted forces.
    fn bounds(&self) -> Bounds;
    /// Checks the value; the error names the key.
    fn validate(&self) -> Result<(), SectionError>;
    /// True when the section has no such key (nothing to write out).
    fn is_absent(&self) -> bool;
}

/// `f_max_n`: accepted measured force, N (symmetric).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ForceMax(pub f64);

impl Default for ForceMax {
    fn default() -> Self {
        ForceMax(100.0)
    }
}

impl ForceKey for ForceMax {
    fn bounds(&self) -> Bounds {
        Bounds::symmetric(self.0, "N")
    }

    fn validate(&self) -> Result<(), SectionError> {
        positive("f_max_n", self.0, "N")
    }

    fn is_absent(&self) -> bool {
        false
    }
}

/// No `f_max_n` key: forces are bounded by the wire's [`FORCE_N`], and the key is refused
/// as unknown, as any other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NoForceKey;

/// The keys of a section without `f_max_n`, for the "unknown field" message.
const KEYS: &[&str] = &[
    "bind",
    "peer",
    "allow_remote",
    "timeout_ms",
    "x_range_mm",
    "v_max_mm_s",
];

impl Serialize for NoForceKey {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_unit()
    }
}

impl<'de> Deserialize<'de> for NoForceKey {
    fn deserialize<D: Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        Err(serde::de::Error::unknown_field("f_max_n", KEYS))
    }
}

impl ForceKey for NoForceKey {
    fn bounds(&self) -> Bounds {
        FORCE_N
    }

    fn validate(&self) -> Result<(), SectionError> {
        Ok(())
    }

    fn is_absent(&self) -> bool {
        true
    }
}

/// `[devices.udp]`: the bridge to an external device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound = "")]
pub struct UdpDeviceSection<D: UdpDefaults> {
    /// Where the station listens for the device's packets (port 0: any free port, logged).
    pub bind: SocketAddr,
    /// The device process's address: the only source accepted, where the station's packets
    /// go.
    pub peer: SocketAddr,
    /// Allow non-loopback addresses (the bridge is not authenticated).
    pub allow_remote: bool,
    /// No valid packet for longer than this: the device counts as silent, ms.
    pub timeout_ms: f64,
    /// Accepted positions, `[min, max]` mm.
    pub x_range_mm: [f64; 2],
    /// Accepted speed, mm/s (symmetric).
    pub v_max_mm_s: f64,
    /// Accepted measured force, N (symmetric); the slave's only.
    #[serde(skip_serializing_if = "ForceKey::is_absent")]
    pub f_max_n: D::Force,
}

impl<D: UdpDefaults> Default for UdpDeviceSection<D> {
    fn default() -> Self {
        UdpDeviceSection {
            bind: SocketAddr::from(([127, 0, 0, 1], D::END.bind_port)),
            peer: SocketAddr::from(([127, 0, 0, 1], D::END.peer_port)),
            allow_remote: false,
            timeout_ms: 100.0,
            x_range_mm: D::END.x_range_mm,
            v_max_mm_s: 1000.0,
            f_max_n: D::Force::default(),
        }
    }
}

impl<D: UdpDefaults> UdpDeviceSection<D> {
    /// The keys both stations' sections check alike.
    pub fn keys(&self) -> SectionKeys {
        SectionKeys {
            endpoint: EndpointConfig {
                bind: self.bind,
                peer: self.peer,
                allow_remote: self.allow_remote,
                timeout_ms: self.timeout_ms,
            },
            x_range_mm: self.x_range_mm,
            v_max_mm_s: self.v_max_mm_s,
        }
    }

    /// The accepted ranges of the device's packets.
    pub fn limits(&self) -> Limits {
        self.keys().limits(self.f_max_n.bounds())
    }

    /// Binds the bridge to the station's device ([`BridgeEnd::device`]) at station time
    /// `now_us` ([`StationLink::open`]).
    pub fn open_link(&self, now_us: u64) -> Result<StationLink, OpenError> {
        StationLink::open(&self.keys().endpoint, D::END.device, self.limits(), now_us)
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), SectionError> {
        self.keys().validate()?;
        self.f_max_n.validate()
    }
}
