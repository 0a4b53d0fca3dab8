//! The master station's TOML file: sections, defaults, loading and validation.
//!
//! `master-station --print-default-config` prints [`DEFAULT_TOML`], which documents every
//! key (unit, default, meaning) and parses back to [`MasterFile::default`] (a test checks
//! both). Unknown keys are refused by name (every section is `deny_unknown_fields`), and
//! [`MasterFile::validate`] checks every value, naming the section and key.

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::{Path, PathBuf};
use teleop_api::http_section::{HttpSection, Master};
use teleop_master_core::config::MasterConfig;
use teleop_sim::device::DeviceConfig;
use teleop_sim::operator::{HandParams, OperatorKind, OperatorParams, PalpationParams, SineParams};

/// The documented default configuration.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// The whole file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MasterFile {
    /// `[network]`: where the slave is, and the certificates.
    pub network: NetworkSection,
    /// `[log]`: the status line.
    pub log: LogSection,
    /// `[station]`: the core's configuration ([`MasterConfig`]).
    pub station: MasterConfig,
    /// `[devices]`: the haptic device.
    pub devices: DevicesSection,
    /// `[operator]`: the simulated surgeon.
    pub operator: OperatorSection,
    /// `[record]`: the MCAP recording.
    pub record: RecordSection,
    /// `[http]`: the HTTP API.
    pub http: HttpSection<Master>,
}

/// `[record]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSection {
    /// Record to this MCAP file (absent: no recording).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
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
}

impl Default for NetworkSection {
    fn default() -> Self {
        NetworkSection {
            connect: "127.0.0.1:4433".into(),
            server_name: "slave".into(),
            cert_dir: "certs".into(),
        }
    }
}

/// `[log]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogSection {
    /// Seconds between status lines; 0 = none.
    pub status_every_s: f64,
}

impl Default for LogSection {
    fn default() -> Self {
        LogSection {
            status_every_s: 1.0,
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
    pub udp: super::bridge::UdpDeviceSection,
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

impl MasterFile {
    /// Parses `text` (from `origin`, for messages) without validating values.
    pub fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        toml::from_str(text).with_context(|| format!("{origin}: not a valid master configuration"))
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the configuration {}", path.display()))?;
        MasterFile::parse(&text, &path.display().to_string())
    }

    /// Checks every value; the error names the section and key.
    pub fn validate(&self) -> anyhow::Result<()> {
        self.station
            .validate()
            .map_err(|e| anyhow::anyhow!("[station] {e}"))?;
        self.devices
            .omni
            .validate()
            .map_err(|e| anyhow::anyhow!("[devices.omni] {e}"))?;
        self.devices.udp.validate()?;
        teleop_sim::operator::Operator::new(self.operator.kind, 0, self.operator.params())
            .map_err(|e| anyhow::anyhow!("[operator] {e}"))?;
        if !(self.log.status_every_s >= 0.0 && self.log.status_every_s.is_finite()) {
            bail!(
                "[log] status_every_s = {}: expected seconds >= 0",
                self.log.status_every_s
            );
        }
        self.connect_addr()?;
        self.http.listen()?;
        Ok(())
    }

    /// `[network] connect`, resolved.
    pub fn connect_addr(&self) -> anyhow::Result<SocketAddr> {
        let c = &self.network.connect;
        c.to_socket_addrs()
            .with_context(|| format!("[network] connect = {c:?}: expected host:port"))?
            .next()
            .with_context(|| format!("[network] connect = {c:?}: the name has no address"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_default_parses_back_to_the_defaults_and_lists_every_key() {
        let parsed = MasterFile::parse(DEFAULT_TOML, "default.toml").unwrap();
        assert_eq!(parsed, MasterFile::default());
        // Every key the defaults serialise to is written out in the template (absent
        // optional keys such as filter_x_hz are commented there).
        let written: toml::Value = toml::from_str(DEFAULT_TOML).unwrap();
        let defaults = toml::Value::try_from(MasterFile::default()).unwrap();
        assert_eq!(written, defaults);
        parsed.validate().unwrap();
    }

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
