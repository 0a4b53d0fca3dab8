//! What a recording is of: the [`Manifest`], written as the [`MANIFEST_METADATA`] metadata
//! record, its [`MANIFEST_TOML_KEY`] entry holding the whole manifest as TOML.

use serde::Serialize;
use std::collections::BTreeMap;

/// The metadata record that holds the manifest.
pub const MANIFEST_METADATA: &str = "manifest";
/// The manifest metadata key whose value is the whole manifest as a TOML document.
pub const MANIFEST_TOML_KEY: &str = "manifest_toml";

/// What a recording is of, written as the [`MANIFEST_METADATA`] metadata record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Manifest {
    /// `master` or `slave`.
    pub role: String,
    /// The git commit the station was built from ([`git_commit`]), or `unknown`.
    pub git_commit: String,
    /// When the station clock read 0, ns since the Unix epoch.
    pub clock_epoch_unix_ns: u64,
    /// Every seed the station uses, by name.
    pub seeds: BTreeMap<String, u64>,
    /// Crate (and protocol) versions, by name.
    pub versions: BTreeMap<String, String>,
    /// The station's configuration as TOML text (after the command-line overrides).
    pub config_toml: String,
}

impl Manifest {
    /// A manifest for `role` with the git commit, this crate's and mcap's versions filled in
    /// (add the station's own to [`Manifest::versions`]).
    pub fn new(role: &str, config_toml: String) -> Self {
        let mut versions = BTreeMap::new();
        versions.insert("teleop".to_string(), teleop_build_info::VERSION.to_string());
        versions.insert(
            "teleop-record".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        );
        versions.insert("mcap".to_string(), "0.26.0".to_string());
        versions.insert(
            "protocol".to_string(),
            teleop_wire::PROTOCOL_VERSION.to_string(),
        );
        Manifest {
            role: role.to_string(),
            git_commit: git_commit(),
            clock_epoch_unix_ns: 0,
            seeds: BTreeMap::new(),
            versions,
            config_toml,
        }
    }

    /// With the seed `name` (e.g. `operator`, `sensor`).
    pub fn with_seed(mut self, name: &str, seed: u64) -> Self {
        self.seeds.insert(name.to_string(), seed);
        self
    }

    /// With the version of `name` (e.g. the station binary).
    pub fn with_version(mut self, name: &str, version: &str) -> Self {
        self.versions.insert(name.to_string(), version.to_string());
        self
    }

    /// The manifest as one TOML document: `role`, `git_commit`, `clock_epoch_unix_ns`,
    /// `[seeds]`, `[versions]`, and the configuration under `[config]`.
    pub fn to_toml(&self) -> String {
        #[derive(Serialize)]
        struct Doc<'a> {
            role: &'a str,
            git_commit: &'a str,
            clock_epoch_unix_ns: u64,
            seeds: &'a BTreeMap<String, u64>,
            versions: &'a BTreeMap<String, String>,
            config: toml::Value,
        }
        let config = toml::from_str::<toml::Value>(&self.config_toml)
            .unwrap_or_else(|_| toml::Value::String(self.config_toml.clone()));
        let doc = Doc {
            role: &self.role,
            git_commit: &self.git_commit,
            clock_epoch_unix_ns: self.clock_epoch_unix_ns,
            seeds: &self.seeds,
            versions: &self.versions,
            config,
        };
        toml::to_string(&doc).unwrap_or_else(|e| format!("# manifest not serialisable: {e}\n"))
    }

    /// The metadata record's key–value pairs.
    pub(crate) fn metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("role".to_string(), self.role.clone());
        m.insert("git_commit".to_string(), self.git_commit.clone());
        m.insert(
            "clock_epoch_unix_ns".to_string(),
            self.clock_epoch_unix_ns.to_string(),
        );
        m.insert("config_toml".to_string(), self.config_toml.clone());
        for (k, v) in &self.seeds {
            m.insert(format!("seed.{k}"), v.to_string());
        }
        for (k, v) in &self.versions {
            m.insert(format!("version.{k}"), v.clone());
        }
        m.insert(MANIFEST_TOML_KEY.to_string(), self.to_toml());
        m
    }
}

/// The git commit this binary was built from ([`teleop_build_info::GIT_COMMIT`]: `git
/// rev-parse HEAD` at build time), or `unknown` when it was built without git or outside a
/// checkout. It does not depend on where the station runs.
pub fn git_commit() -> String {
    teleop_build_info::GIT_COMMIT.to_string()
}
