//! Opens a station's recording (`--record FILE.mcap`, `[record] path`) from its settings,
//! for either role: one [`Role::Sample`] per loop tick plus the shared topics of
//! [`teleop_record`] (messages sent and received, mode changes, safety events, clock
//! samples). `teleop-lab export` turns it into the record CSV.

use crate::config_file::RoleSections;
use crate::role::{FileOf, Role, SampleOf};
use crate::StationClock;
use std::path::Path;
use teleop_record::{Manifest, RecordSink, Recorder};

/// Starts the recorder for `path`: the manifest holds the configuration, the role's seed
/// ([`Role::recorded_seed`]) and the versions.
pub fn start<R: Role>(
    path: &Path,
    settings: &FileOf<R>,
    clock: &StationClock,
) -> anyhow::Result<(Recorder, RecordSink<SampleOf<R>>)> {
    let (seed_name, seed) = settings.recorded_seed();
    let manifest = Manifest::new(
        <SampleOf<R> as teleop_record::Sample>::ROLE,
        toml::to_string(settings)?,
    )
    .with_seed(seed_name, seed)
    .with_version(R::SPEC.program(), env!("CARGO_PKG_VERSION"));
    Ok(Recorder::start(path, manifest, clock.epoch())?)
}
