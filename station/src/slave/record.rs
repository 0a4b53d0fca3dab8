//! Opens the slave's recording (`--record FILE.mcap`, `[record] path`) from its settings: one
//! [`SlaveSample`] per control tick plus the shared topics of [`teleop_record`] (messages
//! sent and received, mode changes, safety events). `teleop-lab export` turns it into the
//! record CSV.

use super::config_file::SlaveFile;
use crate::StationClock;
use std::path::Path;
use teleop_record::{Manifest, RecordSink, Recorder, Sample, SlaveSample};

/// Starts the recorder for `path`: the manifest holds the configuration, the sensor seed and
/// the versions.
pub fn start(
    path: &Path,
    settings: &SlaveFile,
    clock: &StationClock,
) -> anyhow::Result<(Recorder, RecordSink<SlaveSample>)> {
    let manifest = Manifest::new(SlaveSample::ROLE, toml::to_string(settings)?)
        .with_seed("sensor", settings.devices.seed)
        .with_version("slave-station", env!("CARGO_PKG_VERSION"));
    Ok(Recorder::start(path, manifest, clock.epoch())?)
}
