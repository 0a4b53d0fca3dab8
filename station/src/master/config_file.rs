//! The master's sections of the TOML file (`[network]`, `[devices]`, `[operator]`; the
//! shared ones are in [`crate::config_file`]), its whole file [`MasterFile`] and defaults.
//!
//! `master-station --print-default-config` prints [`DEFAULT_TOML`], which documents every
//! key (unit, default, meaning) and parses back to [`MasterFile::default`] (a test checks
//! both).

use crate::bridge::ends::{BridgeEnd, HAPTIC_DEVICE};
use crate::bridge::section::{NoForceKey, UdpDefaults, UdpDeviceSection};
use crate::config_file::{station_file, RoleSections};
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use teleop_api::http_section::Master;
use teleop_master_core::config::MasterConfig;
use teleop_sim::device::DeviceConfig;
use teleop_sim::operator::{HandParams, OperatorKind, OperatorParams, PalpationParams, SineParams};

/// The documented default configuration.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

station_file! {
    /// The whole file.
    pub struct MasterFile for "master" {
        network: NetworkSection,
        station: MasterConfig,
        devices: DevicesSection,
        /// `[operator]`: the simulated surgeon.
        operator: OperatorSection,
        http: Master,
    }
}

/// `[network]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkSection {
    /// The slave's address, `host:port`.
    pub connect: String,
    /// The name the slave's certificate must carry.
    pub server_name: String,
    /// Directory with `ca.pem`, `master.pem`, `master.key`.
    pub cert_dir: PathBuf,
    /// Use `master.key` even if other users can read it (else refused at start-up).
    pub allow_readable_keys: bool,
}

impl Default for NetworkSection {
    fn default() -> Self {
        NetworkSection {
            connect: "127.0.0.1:4433".into(),
            server_name: "slave".into(),
            cert_dir: "certs".into(),
            allow_readable_keys: false,
        }
    }
}

/// `[devices]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DevicesSection {
    /// `sim` (the simulated Omni and operator) or `udp` (an external device, `[devices.udp]`).
    pub kind: teleop_wire::bridge::DeviceKind,
    /// `[devices.omni]`: the simulated Phantom Omni.
    pub omni: DeviceConfig,
    /// `[devices.udp]`: the bridge to an external haptic device.
    pub udp: UdpDeviceSection<super::Master>,
}

/// `[operator]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorSection {
    /// `palpation` or `sine`.
    pub kind: OperatorKind,
    /// Seed of the operator and of the reconnect jitter.
    pub seed: u64,
    /// `[operator.hand]`.
    pub hand: HandParams,
    /// `[operator.palpation]`.
    pub palpation: PalpationParams,
    /// `[operator.sine]`.
    pub sine: SineParams,
}

impl Default for OperatorSection {
    fn default() -> Self {
        OperatorSection {
            kind: OperatorKind::Palpation,
            seed: 1,
            hand: HandParams::default(),
            palpation: PalpationParams {
                cycles: 1000,
                ..PalpationParams::default()
            },
            sine: SineParams::default(),
        }
    }
}

impl OperatorSection {
    /// The simulator's parameter set.
    pub fn params(&self) -> OperatorParams {
        OperatorParams {
            hand: self.hand,
            palpation: self.palpation,
            sine: self.sine,
        }
    }
}

impl RoleSections for MasterFile {
    const DEFAULT_TOML: &'static str = DEFAULT_TOML;

    fn recorded_seed(&self) -> (&'static str, u64) {
        ("operator", self.operator.seed)
    }

    fn validate_sections(&self) -> anyhow::Result<()> {
        self.devices
            .omni
            .validate()
            .map_err(|e| anyhow::anyhow!("[devices.omni] {e}"))?;
        self.devices.udp.validate()?;
        teleop_sim::operator::Operator::new(self.operator.kind, 0, self.operator.params())
            .map_err(|e| anyhow::anyhow!("[operator] {e}"))?;
        self.connect_addr()?;
        Ok(())
    }
}

impl MasterFile {
    /// `[network] connect`, resolved.
    pub fn connect_addr(&self) -> anyhow::Result<SocketAddr> {
        let c = &self.network.connect;
        c.to_socket_addrs()
            .with_context(|| format!("[network] connect = {c:?}: expected host:port"))?
            .next()
            .with_context(|| format!("[network] connect = {c:?}: the name has no address"))
    }
}

/// `[devices.udp]`'s defaults: the haptic device at the other end of the bridge.
impl UdpDefaults for super::Master {
    const END: BridgeEnd = HAPTIC_DEVICE;
    type Force = NoForceKey;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let e = MasterFile::parse("[station]\nrate_hzz = 1000.0\n", "x.toml").unwrap_err();
        assert!(format!("{e:#}").contains("rate_hzz"), "{e:#}");
        let e = MasterFile::parse("[operater]\n", "x.toml").unwrap_err();
        assert!(format!("{e:#}").contains("operater"), "{e:#}");
        let f = MasterFile::parse("[station]\nrate_hz = -1.0\n", "x.toml").unwrap();
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("[station]") && e.contains("rate_hz"), "{e}");
        let f = MasterFile::parse("[operator.palpation]\ntarget_force_n = -1.0\n", "x").unwrap();
        assert!(f
            .validate()
            .unwrap_err()
            .to_string()
            .contains("target_force_n"));
        let f = MasterFile::parse("[network]\nconnect = \"nowhere\"\n", "x").unwrap();
        assert!(f.validate().unwrap_err().to_string().contains("connect"));
        let f = MasterFile::parse("[http]\nlisten = \"localhost\"\n", "x").unwrap();
        let e = f.validate().unwrap_err().to_string();
        assert!(
            e.contains("[http] listen") && e.contains("localhost"),
            "{e}"
        );
        let f = MasterFile::parse("[http]\nlisten = \"off\"\n", "x").unwrap();
        assert_eq!(f.http.listen().unwrap(), teleop_api::HttpListen::Off);
    }
}
