//! The external-device UDP bridge on the station side: the socket [`endpoint`] that refuses
//! what a station must not act on, and the [`station`] glue both roles put on top of it, their `[devices.udp]` [`section`],
//! and the two [`ends`] (which device, which defaults). The
//! packet format itself is pure and lives in `teleop_wire::bridge`.

pub mod endpoint;
pub mod ends;
#[cfg(test)]
pub mod fake_device;
pub mod section;
pub mod station;
