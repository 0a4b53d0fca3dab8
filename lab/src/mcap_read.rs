//! Reading a station's MCAP recording (`master-station --record`, `slave-station --record`;
//! the format is documented in `teleop_record`).
//!
//! One pass with the mcap crate's sans-IO linear reader over the file, which needs neither
//! the summary section nor the end magic: a file whose station was killed (SIGKILL, power
//! loss) reads up to its last complete chunk, and the half-written chunk after it ends the
//! reading ([`StationLog::stopped_early`] says why). A finished file reads to its footer.

use anyhow::{bail, Context};
use mcap::records::Record as McapRecord;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::path::Path;
use teleop_control::metrics::prediction::TissueFrame;
use teleop_control::record::Record;
use teleop_record::{
    MasterSample, Sample, SlaveSample, MANIFEST_METADATA, MANIFEST_TOML_KEY, TOPIC_CLOCK,
    TOPIC_SAFETY,
};

/// One station's recording as the record format needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct StationRecord {
    /// `master` or `slave` (from the manifest).
    pub role: String,
    /// The loop samples as records, time in s on the station's clock. Master: x is the raw
    /// stylus position (see [`StationLog::master_frame`] for the tissue frame), force the
    /// predicted force; slave: x is the penetration below the
    /// simulated environment's true surface, force the measured force. Samples with a
    /// non-finite value are left out.
    pub records: Vec<Record>,
    /// The master's clock samples from the heartbeats, slave clock − master clock, µs, in
    /// recording order (empty for a slave recording).
    pub clock_offsets_us: Vec<i64>,
    /// The manifest as a TOML document (role, git commit, seeds, versions, `[config]`).
    pub manifest_toml: String,
}

/// Everything [`read_station_log`] takes from a recording.
#[derive(Debug, Clone, Default)]
pub struct StationLog {
    /// `master` or `slave`.
    pub role: String,
    /// The manifest's key–value pairs.
    pub manifest: BTreeMap<String, String>,
    /// The master's loop samples (empty for a slave).
    pub master: Vec<MasterSample>,
    /// The slave's loop samples (empty for a master).
    pub slave: Vec<SlaveSample>,
    /// `(t_us, clock_offset_us, rtt_us)` from the master's heartbeats.
    pub clock: Vec<(u64, i64, u64)>,
    /// The safety events (`/safety`), in recording order.
    pub safety: Vec<SafetyEvent>,
    /// Messages on every topic, by topic name.
    pub counts: BTreeMap<String, u64>,
    /// Why reading ended before the file's footer (a truncated, unfinished file), if it did.
    pub stopped_early: Option<String>,
}

impl StationLog {
    /// The manifest TOML document.
    pub fn manifest_toml(&self) -> &str {
        self.manifest
            .get(MANIFEST_TOML_KEY)
            .map_or("", String::as_str)
    }

    /// A master's loop samples as records in the tissue frame: the stylus less the position
    /// offset it recorded, the re-index steps as breaks ([`TissueFrame`]); the samples with a
    /// non-finite value left out, as in [`StationLog::records`].
    pub fn master_frame(&self) -> TissueFrame {
        TissueFrame::new(
            self.master
                .iter()
                .map(|s| {
                    let r = Record {
                        time_s: s.motion.t_us as f64 / 1e6,
                        x_mm: s.motion.x_mm,
                        xdot_mm_s: s.motion.xdot_mm_s,
                        force_n: s.predicted_n,
                    };
                    (r, s.offset_mm)
                })
                .filter(|(r, o)| {
                    r.x_mm.is_finite()
                        && r.xdot_mm_s.is_finite()
                        && r.force_n.is_finite()
                        && o.is_finite()
                }),
        )
    }

    /// The loop samples as records (see [`StationRecord::records`]).
    pub fn records(&self) -> Vec<Record> {
        let row = |t_us: u64, x_mm: f64, xdot_mm_s: f64, force_n: f64| Record {
            time_s: t_us as f64 / 1e6,
            x_mm,
            xdot_mm_s,
            force_n,
        };
        let rows: Vec<Record> = if self.role == "master" {
            let m = self.master.iter();
            m.map(|s| {
                row(
                    s.motion.t_us,
                    s.motion.x_mm,
                    s.motion.xdot_mm_s,
                    s.predicted_n,
                )
            })
            .collect()
        } else {
            let sl = self.slave.iter();
            sl.map(|s| row(s.motion.t_us, s.motion.x_mm, s.motion.xdot_mm_s, s.force_n))
                .collect()
        };
        rows.into_iter()
            .filter(|r| r.x_mm.is_finite() && r.xdot_mm_s.is_finite() && r.force_n.is_finite())
            .collect()
    }
}

/// One recorded safety event (`/safety`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct SafetyEvent {
    /// µs on the station's clock.
    pub t_us: u64,
    /// `watchdog`, `estop`, `limit` or `link`.
    pub kind: String,
    /// The new state.
    pub state: String,
    /// Details.
    pub detail: String,
}

#[derive(Deserialize)]
struct ClockJson {
    t_us: u64,
    clock_offset_us: i64,
    rtt_us: u64,
}

/// What a channel's messages are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Master,
    Slave,
    Clock,
    Safety,
    Other,
}

/// Hands every record of the MCAP file at `path` to `each`, in file order (the records inside
/// chunks as well), with the sans-IO linear reader that needs neither the summary nor the end
/// magic. Returns why reading ended before the footer (damage, an unfinished file), if it
/// did; `each`'s errors end the reading and are returned.
pub fn for_each_record(
    path: &Path,
    mut each: impl FnMut(McapRecord<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<Option<String>> {
    let name = path.display();
    let mut file =
        std::fs::File::open(path).with_context(|| format!("cannot open the recording {name}"))?;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_skip_end_magic(true));
    let mut saw_footer = false;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = file
                    .read(reader.insert(need))
                    .with_context(|| format!("cannot read {name}"))?;
                reader.notify_read(n);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => return Ok(Some(e.to_string())),
        };
        match mcap::parse_record(opcode, data) {
            Ok(McapRecord::Footer(_)) => saw_footer = true,
            Ok(record) => each(record)?,
            Err(e) => return Ok(Some(e.to_string())),
        }
    }
    Ok((!saw_footer).then(|| "the file ends without a footer".to_string()))
}

/// Reads a station recording: the manifest, the samples and the clock samples.
pub fn read_station_log(path: &Path) -> anyhow::Result<StationLog> {
    let name = path.display();
    let mut log = StationLog::default();
    let mut channels: HashMap<u16, (Kind, String)> = HashMap::new();
    let stopped_early = for_each_record(path, |record| {
        match record {
            McapRecord::Channel(c) => {
                let kind = match c.topic.as_str() {
                    t if t == MasterSample::TOPIC.topic => Kind::Master,
                    t if t == SlaveSample::TOPIC.topic => Kind::Slave,
                    TOPIC_CLOCK => Kind::Clock,
                    TOPIC_SAFETY => Kind::Safety,
                    _ => Kind::Other,
                };
                channels.insert(c.id, (kind, c.topic));
            }
            McapRecord::Message { header, data } => {
                let Some((kind, topic)) = channels.get(&header.channel_id) else {
                    bail!(
                        "{name}: a message on channel {} before that channel's record: not a \
                         station recording",
                        header.channel_id
                    );
                };
                *log.counts.entry(topic.clone()).or_default() += 1;
                let what = |e: serde_json::Error| {
                    format!(
                        "{name}: message {} on {topic} is not the expected JSON ({e})",
                        header.sequence
                    )
                };
                match kind {
                    Kind::Master => log
                        .master
                        .push(serde_json::from_slice(&data).map_err(|e| anyhow::anyhow!(what(e)))?),
                    Kind::Slave => log
                        .slave
                        .push(serde_json::from_slice(&data).map_err(|e| anyhow::anyhow!(what(e)))?),
                    Kind::Clock => {
                        let c: ClockJson =
                            serde_json::from_slice(&data).map_err(|e| anyhow::anyhow!(what(e)))?;
                        log.clock.push((c.t_us, c.clock_offset_us, c.rtt_us));
                    }
                    Kind::Safety => log
                        .safety
                        .push(serde_json::from_slice(&data).map_err(|e| anyhow::anyhow!(what(e)))?),
                    Kind::Other => {}
                }
            }
            McapRecord::Metadata(m) if m.name == MANIFEST_METADATA => log.manifest = m.metadata,
            _ => {}
        }
        Ok(())
    })?;
    log.stopped_early = stopped_early;
    log.role = match log.manifest.get("role").map(String::as_str) {
        Some(role @ ("master" | "slave")) => role.to_string(),
        Some(other) => {
            bail!("{name}: the manifest names the role {other:?}, expected master or slave")
        }
        None => {
            bail!("{name}: no manifest (metadata \"{MANIFEST_METADATA}\"): not a station recording")
        }
    };
    Ok(log)
}

/// Reads a station recording as records (see [`StationRecord`]).
pub fn read_station_record(path: &Path) -> anyhow::Result<StationRecord> {
    let log = read_station_log(path)?;
    Ok(StationRecord {
        role: log.role.clone(),
        records: log.records(),
        clock_offsets_us: log.clock.iter().map(|c| c.1).collect(),
        manifest_toml: log.manifest_toml().to_string(),
    })
}

/// The median of the master's recorded clock offsets (slave − master, µs).
pub fn median_offset_us(offsets: &[i64]) -> Option<i64> {
    let mut v = offsets.to_vec();
    v.sort_unstable();
    match v.len() {
        0 => None,
        n if n % 2 == 1 => Some(v[n / 2]),
        n => Some(((i128::from(v[n / 2 - 1]) + i128::from(v[n / 2])) / 2) as i64),
    }
}

/// The slave's records on the master's clock: a slave time t corresponds to master time
/// t − offset (offset = slave − master).
pub fn to_master_clock(slave: &[Record], offset_us: i64) -> Vec<Record> {
    let shift_s = offset_us as f64 * 1e-6;
    slave
        .iter()
        .map(|r| Record {
            time_s: r.time_s - shift_s,
            ..*r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;
    use teleop_record::{Entry, Manifest, Recorder};

    fn master_sample(k: u64) -> MasterSample {
        MasterSample {
            motion: teleop_record::Motion {
                t_us: 1_000 + k * 1_000,
                x_mm: k as f64 * 0.01,
                xdot_mm_s: 10.0,
            },
            predicted_n: if k == 3 { f64::NAN } else { 0.5 },
            rendered_n: 0.5,
            mode: "hc".into(),
            blend_hc: 1.0,
            fade: 1.0,
            energy_mj: 0.0,
            phase: Some("palpation".into()),
            operator_s: Some(k as f64 * 1e-3),
            offset_mm: 1.5,
            rendered_surface_mm: Some(2.0),
            model_version: Some(k),
        }
    }

    #[test]
    fn a_master_recording_reads_back_and_a_truncated_one_up_to_its_damage() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.mcap");
        let manifest = Manifest::new("master", "[station]\nrate_hz = 1000.0\n".into());
        let (rec, sink) = Recorder::start(&path, manifest, Instant::now()).unwrap();
        for k in 0..2_000 {
            sink.record(Entry::Sample(master_sample(k)));
            if k % 100 == 0 {
                sink.record(Entry::Clock {
                    t_us: k * 1_000,
                    clock_offset_us: 5_000 + k as i64,
                    rtt_us: 300,
                });
            }
        }
        drop(sink);
        rec.finish().unwrap();

        let r = read_station_record(&path).unwrap();
        assert_eq!(r.role, "master");
        assert_eq!(r.records.len(), 1_999, "the NaN force is left out");
        assert_eq!(r.records[0].time_s, 0.002 - 0.001);
        assert_eq!(r.records[0].force_n, 0.5);
        assert_eq!(r.clock_offsets_us.len(), 20);
        assert_eq!(r.clock_offsets_us[1], 5_100);
        assert!(r.manifest_toml.contains("role = \"master\""));
        let log = read_station_log(&path).unwrap();
        assert_eq!(log.stopped_early, None);

        // Cut the file in the middle: what precedes the damage still reads.
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let log = read_station_log(&cut).unwrap();
        assert!(log.stopped_early.is_some());
        assert!(log.master.len() < 2_000);
        assert!(!log.master.is_empty(), "the first chunk survives");
        assert_eq!(log.master[0], master_sample(0));
    }

    #[test]
    fn median_and_clock_shift() {
        assert_eq!(median_offset_us(&[]), None);
        assert_eq!(median_offset_us(&[5, -3, 100]), Some(5));
        assert_eq!(median_offset_us(&[1, 2, 3, 10]), Some(2));
        let r = Record {
            time_s: 2.0,
            x_mm: 1.0,
            xdot_mm_s: 0.0,
            force_n: 0.5,
        };
        // Slave clock 1.5 s ahead of the master's: slave 2.0 s is master 0.5 s.
        let shifted = to_master_clock(&[r], 1_500_000);
        assert!((shifted[0].time_s - 0.5).abs() < 1e-12);
        assert_eq!(shifted[0].force_n, 0.5);
    }
}
