//! The slave's sections of the TOML file (`[network]`, `[devices]`, `[environment]`; the
//! shared ones are in [`crate::config_file`]), its whole file [`SlaveFile`] and defaults.
//!
//! `slave-station --print-default-config` prints [`DEFAULT_TOML`], which documents every
//! key (unit, default, meaning) and parses back to [`SlaveFile::default`] (a test checks
//! both).

use crate::bridge::ends::{BridgeEnd, ROBOT_CONTROLLER};
use crate::bridge::section::{ForceMax, UdpDefaults, UdpDeviceSection};
use crate::config_file::{station_file, RoleSections};
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::PathBuf;
use teleop_api::http_section::Slave;
use teleop_sim::environment::{presets::PRESETS, Environment};
use teleop_sim::robot::RobotConfig;
use teleop_sim::sensor::SensorConfig;
use teleop_slave_core::config::SlaveConfig;

/// The documented default configuration.
pub const DEFAULT_TOML: &str = include_str!("default.toml");

station_file! {
    /// The whole file.
    pub struct SlaveFile for "slave" {
        network: NetworkSection,
        station: SlaveConfig,
        devices: DevicesSection,
        /// `[environment]`: the simulated tissue.
        environment: EnvironmentSection,
        http: Slave,
    }
}

/// `[network]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkSection {
    /// The listening address.
    pub listen: SocketAddr,
    /// Directory with `ca.pem`, `slave.pem`, `slave.key`.
    pub cert_dir: PathBuf,
    /// Use `slave.key` even if other users can read it (else refused at start-up).
    pub allow_readable_keys: bool,
}

impl Default for NetworkSection {
    fn default() -> Self {
        NetworkSection {
            listen: SocketAddr::from(([127, 0, 0, 1], 4433)),
            cert_dir: "certs".into(),
            allow_readable_keys: false,
        }
    }
}

/// `[devices]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DevicesSection {
    /// Seed of the sensor noise.
    pub seed: u64,
    /// `sim` (the simulated robot, sensor and tissue) or `udp` (an external robot
    /// controller, `[devices.udp]`).
    pub kind: teleop_wire::bridge::DeviceKind,
    /// `[devices.robot]`.
    pub robot: RobotConfig,
    /// `[devices.sensor]`.
    pub sensor: SensorConfig,
    /// `[devices.udp]`: the bridge to an external robot controller.
    pub udp: UdpDeviceSection<super::Slave>,
}

impl Default for DevicesSection {
    fn default() -> Self {
        DevicesSection {
            seed: 1,
            robot: RobotConfig {
                x0_mm: -5.0,
                ..RobotConfig::default()
            },
            sensor: SensorConfig::default(),
            kind: Default::default(),
            udp: Default::default(),
        }
    }
}

/// `[environment]`: exactly one of `preset` and `file` (a missing section means the `foam`
/// preset; a section names its own choice, so neither key defaults inside it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentSection {
    /// A preset name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// An environment TOML file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
}

impl Default for EnvironmentSection {
    fn default() -> Self {
        EnvironmentSection {
            preset: Some("foam".into()),
            file: None,
        }
    }
}

impl EnvironmentSection {
    /// `--env`: a preset name, or a path ending in `.toml`.
    pub fn from_flag(spec: &str) -> Self {
        if spec.ends_with(".toml") {
            EnvironmentSection {
                preset: None,
                file: Some(spec.into()),
            }
        } else {
            EnvironmentSection {
                preset: Some(spec.into()),
                file: None,
            }
        }
    }

    /// The environment, with a name for the log.
    pub fn load(&self) -> anyhow::Result<(String, Environment)> {
        match (&self.preset, &self.file) {
            (Some(name), None) => {
                let env = Environment::preset(name).map_err(|_| {
                    anyhow::anyhow!(
                        "[environment] preset = {name:?}: expected one of {} (or file = \"X.toml\")",
                        PRESETS.join(", ")
                    )
                })?;
                Ok((name.clone(), env))
            }
            (None, Some(path)) => {
                let text = std::fs::read_to_string(path).with_context(|| {
                    format!("[environment] file = {:?}: cannot be read", path.display())
                })?;
                let env = Environment::from_toml_str(&text)
                    .with_context(|| format!("[environment] file = {:?}", path.display()))?;
                Ok((path.display().to_string(), env))
            }
            (Some(_), Some(_)) => bail!("[environment]: give `preset` or `file`, not both"),
            (None, None) => bail!(
                "[environment]: give `preset` ({}) or `file`",
                PRESETS.join(", ")
            ),
        }
    }
}

impl RoleSections for SlaveFile {
    const DEFAULT_TOML: &'static str = DEFAULT_TOML;

    fn recorded_seed(&self) -> (&'static str, u64) {
        ("sensor", self.devices.seed)
    }

    /// Also loads the environment once.
    fn validate_sections(&self) -> anyhow::Result<()> {
        self.devices
            .robot
            .validate()
            .map_err(|e| anyhow::anyhow!("[devices.robot] {e}"))?;
        let s = &self.devices.sensor;
        s.validate()
            .map_err(|e| anyhow::anyhow!("[devices.sensor] {e}"))?;
        self.devices.udp.validate()?;
        let reading_hz = s.sample_rate_hz / s.block as f64;
        if (reading_hz - self.station.rate_hz).abs() > 1e-9 * self.station.rate_hz {
            bail!(
                "[devices.sensor] sample_rate_hz / block = {} / {} = {reading_hz} Hz: expected \
                 the control rate, [station] rate_hz = {} Hz (one reading per tick)",
                s.sample_rate_hz,
                s.block,
                self.station.rate_hz
            );
        }
        self.environment.load()?;
        Ok(())
    }
}

/// `[devices.udp]`'s defaults: the robot controller at the other end of the bridge.
impl UdpDefaults for super::Slave {
    const END: BridgeEnd = ROBOT_CONTROLLER;
    type Force = ForceMax;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let e = SlaveFile::parse("[station.safety]\nhold_ms = 1.0\n", "x.toml").unwrap_err();
        assert!(format!("{e:#}").contains("hold_ms"), "{e:#}");
        let f = SlaveFile::parse("[station]\nfilter_hz = 500.0\n", "x").unwrap();
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("[station]") && e.contains("filter_hz"), "{e}");
        let f = SlaveFile::parse("[devices.sensor]\nblock = 10\n", "x").unwrap();
        assert!(f.validate().unwrap_err().to_string().contains("rate_hz"));
        let f = SlaveFile::parse("[environment]\npreset = \"jelly\"\n", "x").unwrap();
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("jelly") && e.contains("tissue"), "{e}");
        let f = SlaveFile::parse("[http]\nlisten = \"7081\"\n", "x").unwrap();
        let e = f.validate().unwrap_err().to_string();
        assert!(e.contains("[http] listen") && e.contains("\"7081\""), "{e}");
        let both = "[environment]\npreset = \"foam\"\nfile = \"x.toml\"\n";
        let f = SlaveFile::parse(both, "x").unwrap();
        assert!(f.validate().unwrap_err().to_string().contains("not both"));
        assert_eq!(
            EnvironmentSection::from_flag("t.toml").file,
            Some(PathBuf::from("t.toml"))
        );
    }
}
