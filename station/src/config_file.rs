//! The TOML file of either station: the sections both roles have, the whole-file type each
//! role declares with `station_file!`, and the loading and validation they share.
//!
//! A role's file is `[network] [log] [realtime] [station] [devices] [record] [http]` plus one
//! section of its own (`[operator]` on the master, `[environment]` on the slave). `[log]`,
//! `[realtime]` and `[record]` are the same on both; `[http]` differs only in its default address (its limits
//! and allow-lists are `teleop_api::http_section`'s); the
//! others hold the role's own keys (in the role's `config_file`). Every section is
//! `deny_unknown_fields`, so a misspelt key is refused by name, with the file and line.
//!
//! `--print-default-config` prints the role's `DEFAULT_TOML`, which documents every key
//! (unit, default, meaning) and parses back to the role's defaults (each role tests that).

use anyhow::{bail, Context};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use teleop_api::http_section::{HttpSection, StationDefaults};
use teleop_wire::bridge::DeviceKind;
use teleop_wire::Mode;

/// `[record]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSection {
    /// Record to this MCAP file (absent: no recording).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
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

impl LogSection {
    /// Checks `status_every_s`.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.status_every_s >= 0.0 && self.status_every_s.is_finite()) {
            bail!(
                "[log] status_every_s = {}: expected seconds >= 0",
                self.status_every_s
            );
        }
        Ok(())
    }

    /// The period of the status line, µs; 0 = none.
    pub fn status_every_us(&self) -> u64 {
        (self.status_every_s * 1e6) as u64
    }
}

/// `[realtime]`: the loop thread under `SCHED_FIFO` (Linux), off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSection {
    /// Run the loop thread under `SCHED_FIFO`.
    pub enabled: bool,
    /// Its priority, 1–99.
    pub priority: u8,
    /// Pin it to this CPU (0-based); only with `enabled`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    /// `mlockall` the process's memory.
    pub lock_memory: bool,
    /// The ticker's spin margin, µs (absent: [`SPIN_MARGIN`](crate::SPIN_MARGIN), or
    /// [`REALTIME_SPIN_MARGIN`](crate::REALTIME_SPIN_MARGIN) with `enabled`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spin_margin_us: Option<u64>,
}

impl Default for RealtimeSection {
    fn default() -> Self {
        RealtimeSection {
            enabled: false,
            priority: 80,
            cpu: None,
            lock_memory: true,
            spin_margin_us: None,
        }
    }
}

/// The longest spin margin `[realtime] spin_margin_us` takes, µs: a whole period of a 1 kHz
/// loop (the loop would never sleep).
pub const SPIN_MARGIN_MAX_US: u64 = 1_000;

impl RealtimeSection {
    /// Checks the priority, the CPU and the margin.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(1..=99).contains(&self.priority) {
            bail!(
                "[realtime] priority = {}: expected a SCHED_FIFO priority 1 to 99",
                self.priority
            );
        }
        if let (Some(cpu), false) = (self.cpu, self.enabled) {
            bail!("[realtime] cpu = {cpu}: only with enabled = true (or --rt-priority)");
        }
        if let Some(m) = self.spin_margin_us {
            if m > SPIN_MARGIN_MAX_US {
                bail!("[realtime] spin_margin_us = {m}: expected 0 to {SPIN_MARGIN_MAX_US} µs");
            }
        }
        Ok(())
    }

    /// The policy to apply to the loop thread, when enabled.
    pub fn policy(&self) -> Option<teleop_deadline::RealtimePolicy> {
        self.enabled.then_some(teleop_deadline::RealtimePolicy {
            priority: self.priority,
            cpu: self.cpu,
            lock_memory: self.lock_memory,
        })
    }

    /// The loop ticker's spin margin.
    pub fn spin_margin(&self) -> std::time::Duration {
        match (self.spin_margin_us, self.enabled) {
            (Some(us), _) => std::time::Duration::from_micros(us),
            (None, true) => crate::REALTIME_SPIN_MARGIN,
            (None, false) => crate::SPIN_MARGIN,
        }
    }
}

/// The keys both roles' files have, for the command line to override.
pub struct SharedKeys<'a> {
    /// `[network] cert_dir`.
    pub cert_dir: &'a mut PathBuf,
    /// `[network] allow_readable_keys`.
    pub allow_readable_keys: &'a mut bool,
    /// `[station] mode`.
    pub mode: &'a mut Mode,
    /// `[devices] kind`.
    pub device: &'a mut DeviceKind,
    /// `[record] path`.
    pub record: &'a mut Option<PathBuf>,
    /// `[http] listen`.
    pub http_listen: &'a mut String,
    /// `[http] allowed_origins`.
    pub http_allowed_origins: &'a mut Vec<teleop_api::Origin>,
    /// `[http] allowed_hosts`.
    pub http_allowed_hosts: &'a mut Vec<teleop_api::AllowedHost>,
    /// `[realtime]`.
    pub realtime: &'a mut RealtimeSection,
}

/// A role's whole file, as the runtime sees it (implemented by `station_file!`).
pub trait StationFile:
    Serialize
    + DeserializeOwned
    + Default
    + Clone
    + PartialEq
    + std::fmt::Debug
    + Send
    + RoleSections
    + 'static
{
    /// `master` or `slave`, for messages.
    const ROLE: &'static str;
    /// Which station's `[http]` defaults apply.
    type Http: StationDefaults;
    /// `[network] cert_dir`.
    fn cert_dir(&self) -> &Path;
    /// `[network] allow_readable_keys`: use a private key other users can read.
    fn allow_readable_keys(&self) -> bool;
    /// `[station] rate_hz`: the loop rate, Hz.
    fn rate_hz(&self) -> f64;
    /// `[station] mode`: the mode at start-up.
    fn mode(&self) -> Mode;
    /// `[log]`.
    fn log(&self) -> &LogSection;
    /// `[realtime]`.
    fn realtime(&self) -> &RealtimeSection;
    /// `[record]`.
    fn record(&self) -> &RecordSection;
    /// `[http]`.
    fn http(&self) -> &HttpSection<Self::Http>;
    /// The keys the shared flags override.
    fn shared_keys(&mut self) -> SharedKeys<'_>;
    /// Checks the role's own sections (`[station]`, then [`RoleSections`]); the error
    /// names the section and key.
    fn validate_role(&self) -> anyhow::Result<()>;

    /// Parses `text` (from `origin`, for messages) without validating values.
    fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        toml::from_str(text)
            .with_context(|| format!("{origin}: not a valid {} configuration", Self::ROLE))
    }

    /// Reads and parses a file.
    fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the configuration {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Checks every value; the error names the section and key.
    fn validate(&self) -> anyhow::Result<()> {
        self.validate_role()?;
        self.log().validate()?;
        self.realtime().validate()?;
        self.http().validate()?;
        Ok(())
    }
}

/// Declares a role's whole file: the struct (`[network] [log] [realtime] [station]
/// [devices]`, the role's own section, `[record] [http]`, in that order) and its [`StationFile`] impl. The
/// role implements `validate_role` in a `RoleSections` impl of its own.
macro_rules! station_file {
    (
        $(#[$doc:meta])*
        pub struct $name:ident for $role:literal {
            network: $network:ty,
            station: $station:ty,
            devices: $devices:ty,
            $(#[$own_doc:meta])*
            $own:ident: $own_ty:ty,
            http: $http:ty $(,)?
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            /// `[network]`: the link's address and the certificates.
            pub network: $network,
            /// `[log]`: the status line.
            pub log: $crate::config_file::LogSection,
            /// `[realtime]`: the loop thread under SCHED_FIFO.
            pub realtime: $crate::config_file::RealtimeSection,
            /// `[station]`: the core's configuration.
            pub station: $station,
            /// `[devices]`: simulated or external, and their parameters.
            pub devices: $devices,
            $(#[$own_doc])*
            pub $own: $own_ty,
            /// `[record]`: the MCAP recording.
            pub record: $crate::config_file::RecordSection,
            /// `[http]`: the HTTP API.
            pub http: teleop_api::http_section::HttpSection<$http>,
        }

        impl $crate::config_file::StationFile for $name {
            const ROLE: &'static str = $role;
            type Http = $http;

            fn cert_dir(&self) -> &std::path::Path {
                &self.network.cert_dir
            }

            fn allow_readable_keys(&self) -> bool {
                self.network.allow_readable_keys
            }

            fn rate_hz(&self) -> f64 {
                self.station.rate_hz
            }

            fn mode(&self) -> teleop_wire::Mode {
                self.station.mode
            }

            fn log(&self) -> &$crate::config_file::LogSection {
                &self.log
            }

            fn realtime(&self) -> &$crate::config_file::RealtimeSection {
                &self.realtime
            }

            fn record(&self) -> &$crate::config_file::RecordSection {
                &self.record
            }

            fn http(&self) -> &teleop_api::http_section::HttpSection<$http> {
                &self.http
            }

            fn shared_keys(&mut self) -> $crate::config_file::SharedKeys<'_> {
                $crate::config_file::SharedKeys {
                    cert_dir: &mut self.network.cert_dir,
                    allow_readable_keys: &mut self.network.allow_readable_keys,
                    mode: &mut self.station.mode,
                    device: &mut self.devices.kind,
                    record: &mut self.record.path,
                    http_listen: &mut self.http.listen,
                    http_allowed_origins: &mut self.http.allowed_origins,
                    http_allowed_hosts: &mut self.http.allowed_hosts,
                    realtime: &mut self.realtime,
                }
            }

            fn validate_role(&self) -> anyhow::Result<()> {
                self.station
                    .validate()
                    .map_err(|e| anyhow::anyhow!("[station] {e}"))?;
                $crate::config_file::RoleSections::validate_sections(self)
            }
        }

        impl $name {
            /// Parses `text` (from `origin`, for messages) without validating values.
            pub fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
                <Self as $crate::config_file::StationFile>::parse(text, origin)
            }

            /// Reads and parses a file.
            pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
                <Self as $crate::config_file::StationFile>::load(path)
            }

            /// Checks every value; the error names the section and key.
            pub fn validate(&self) -> anyhow::Result<()> {
                <Self as $crate::config_file::StationFile>::validate(self)
            }
        }
    };
}
pub(crate) use station_file;

/// What a role's file adds to the shared ones: its documented default text, the seed its recording names, and the checks of its own sections (which
/// `station_file!` calls).
pub trait RoleSections {
    /// The documented default file (`--print-default-config`).
    const DEFAULT_TOML: &'static str;
    /// The seed the recording's manifest names: its name (`operator`, `sensor`) and value.
    fn recorded_seed(&self) -> (&'static str, u64);
    /// Checks `[network]`, `[devices]` and the role's own section (`[station]` is checked
    /// before).
    fn validate_sections(&self) -> anyhow::Result<()>;
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn the_status_period_must_be_finite_and_not_negative() {
        LogSection::default().validate().unwrap();
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            let e = LogSection {
                status_every_s: bad,
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.starts_with("[log] status_every_s"), "{e}");
        }
        assert_eq!(LogSection::default().status_every_us(), 1_000_000);
    }

    #[test]
    fn realtime_is_off_by_default_and_its_values_are_checked() {
        let off = RealtimeSection::default();
        off.validate().unwrap();
        assert_eq!(off.policy(), None);
        assert_eq!(off.spin_margin(), crate::SPIN_MARGIN);
        let on = RealtimeSection {
            enabled: true,
            cpu: Some(1),
            ..RealtimeSection::default()
        };
        on.validate().unwrap();
        let policy = on.policy().unwrap();
        assert_eq!(
            (policy.priority, policy.cpu, policy.lock_memory),
            (80, Some(1), true)
        );
        assert_eq!(on.spin_margin(), crate::REALTIME_SPIN_MARGIN);
        let margin = RealtimeSection {
            spin_margin_us: Some(20),
            ..on.clone()
        };
        assert_eq!(margin.spin_margin(), std::time::Duration::from_micros(20));
        for (bad, key) in [
            (
                RealtimeSection {
                    priority: 0,
                    ..on.clone()
                },
                "priority = 0",
            ),
            (
                RealtimeSection {
                    priority: 100,
                    ..on.clone()
                },
                "priority = 100",
            ),
            (
                RealtimeSection {
                    spin_margin_us: Some(1_001),
                    ..on.clone()
                },
                "spin_margin_us = 1001",
            ),
            (
                RealtimeSection {
                    cpu: Some(0),
                    ..off.clone()
                },
                "cpu = 0",
            ),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.starts_with(&format!("[realtime] {key}")), "{e}");
        }
    }
}
