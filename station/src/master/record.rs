//! Opens the master's recording (`--record FILE.mcap`, `[record] path`) from its settings: one
//! [`MasterSample`] per haptic loop tick plus the shared topics of [`teleop_record`]
//! (messages sent and received, mode changes, safety events, clock samples).
//! `teleop-lab export` turns it into the record CSV.

use super::config_file::MasterFile;
use crate::StationClock;
use std::path::Path;
use teleop_record::{Manifest, MasterSample, RecordSink, Recorder, Sample};

/// Starts the recorder for `path`: the manifest holds the configuration, the operator seed
/// and the versions.
pub fn start(
    path: &Path,
    settings: &MasterFile,
    clock: &StationClock,
) -> anyhow::Result<(Recorder, RecordSink<MasterSample>)> {
    let manifest = Manifest::new(MasterSample::ROLE, toml::to_string(settings)?)
        .with_seed("operator", settings.operator.seed)
        .with_version("master-station", env!("CARGO_PKG_VERSION"));
    Ok(Recorder::start(path, manifest, clock.epoch())?)
}
