//! A station's recording: every loop sample, every message sent and received, mode changes,
//! safety events and clock samples, written to an MCAP file by a thread of its own
//! (DESIGN.md §9).
//!
//! - **Format**: MCAP, JSON-encoded messages (`message_encoding = "json"`) with JSON schemas
//!   (`schema encoding = "jsonschema"`), zstd-compressed chunks, so the official `mcap`
//!   readers and Foxglove open it. The manifest is a metadata record named
//!   [`MANIFEST_METADATA`]; its [`MANIFEST_TOML_KEY`] entry holds the whole manifest as TOML.
//! - **Topics**: the station's sample topic (given by the station, with its schema), and the
//!   shared [`TOPIC_SENT`], [`TOPIC_RECEIVED`], [`TOPIC_MODE`], [`TOPIC_SAFETY`],
//!   [`TOPIC_CLOCK`] and [`TOPIC_RECORDER`]. Every message carries `t_us`, µs on the
//!   station clock; its MCAP log time is that instant on the wall clock (ns since the Unix
//!   epoch), so Foxglove shows real dates.
//! - **Never slows the loop**: the loop hands [`Entry`]s to a bounded channel with
//!   [`RecordSink::record`], which never blocks: when the channel is full the entry is
//!   dropped and counted ([`RecordSink::dropped`]). Encoding to JSON (and decoding the
//!   envelopes' bytes) happens on the recorder thread.
//! - **Flush policy**: the recorder thread ends the current chunk and flushes the file at
//!   least every [`FLUSH_EVERY`] (500 ms), and whenever a chunk reaches
//!   [`CHUNK_SIZE`]. After a SIGKILL the file holds every chunk completed before the kill
//!   — at most 0.5 s plus the channel's backlog is lost — and no summary section. Read such a
//!   file with a linear reader that does not require the end magic, e.g.
//!   `mcap::sans_io::LinearReader` with `LinearReaderOptions::with_skip_end_magic(true)`
//!   (what `teleop-lab export` does) or `mcap::io::MessageReader::new_with_options(file,
//!   LinearReaderOptions::default().with_skip_end_magic(true))`, stopping at the first error:
//!   the half-written last chunk. `mcap recover` (the CLI) rewrites it as a complete file.
//! - **Orderly end**: when every [`RecordSink`] is dropped, the thread writes what is queued,
//!   the summary section and the footer ([`Recorder::finish`] waits for it).

use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use teleop_wire::{decode, Channel, Envelope};
use tracing::{info, warn};

/// The metadata record that holds the manifest.
pub const MANIFEST_METADATA: &str = "manifest";
/// The manifest metadata key whose value is the whole manifest as a TOML document.
pub const MANIFEST_TOML_KEY: &str = "manifest_toml";
/// Messages the station sent: `{t_us, channel, seq, kind, envelope}`.
pub const TOPIC_SENT: &str = "/messages/sent";
/// Messages the station received (after the link's validation), same schema.
pub const TOPIC_RECEIVED: &str = "/messages/received";
/// Mode changes: `{t_us, mode, requested}`.
pub const TOPIC_MODE: &str = "/mode";
/// Safety events: `{t_us, kind, state, detail}`.
pub const TOPIC_SAFETY: &str = "/safety";
/// Clock offset (peer − local) and round trip from the heartbeats: `{t_us, clock_offset_us,
/// rtt_us}`.
pub const TOPIC_CLOCK: &str = "/clock";
/// The recorder's own counters, at each flush: `{t_us, written, dropped}`.
pub const TOPIC_RECORDER: &str = "/recorder";

/// Entries the channel between the loop and the recorder holds: about 20 s of a 1 kHz
/// station's traffic (three or four entries a tick).
pub const QUEUE_SLOTS: usize = 65_536;
/// The longest time between two flushes of the file.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);
/// A chunk ends (and the file is flushed) once it holds this many uncompressed bytes.
pub const CHUNK_SIZE: u64 = 256 * 1024;

/// One topic of a recording: its name and the JSON Schema of its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSpec {
    /// The MCAP topic, e.g. `/master/sample`.
    pub topic: &'static str,
    /// The schema's name, e.g. `teleop.MasterSample`.
    pub schema_name: &'static str,
    /// The JSON Schema (draft 2020-12) text.
    pub schema: &'static str,
}

const MESSAGE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.Message",
  "description": "One envelope sent or received on the teleop link.",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "When it was sent or handled, µs on this station's clock"},
    "channel": {"type": "string", "enum": ["datagram", "stream"]},
    "seq": {"type": "integer", "description": "The sender's sequence number"},
    "kind": {"type": "string", "description": "The message kind, e.g. PositionCommand"},
    "envelope": {"type": "object", "description": "The envelope: version, seq, sent_us (sender's clock, µs), body"}
  },
  "required": ["t_us", "channel", "seq", "kind", "envelope"]
}"#;

const MODE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.ModeChange",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "mode": {"type": "string", "description": "The mode now in force"},
    "requested": {"type": ["string", "null"], "description": "The mode asked for, if another"}
  },
  "required": ["t_us", "mode"]
}"#;

const SAFETY_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.SafetyEvent",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "kind": {"type": "string", "description": "watchdog, estop, limit or link"},
    "state": {"type": "string", "description": "The new state, e.g. holding, latched, force"},
    "detail": {"type": "string"}
  },
  "required": ["t_us", "kind", "state", "detail"]
}"#;

const CLOCK_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.ClockSample",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "clock_offset_us": {"type": "integer", "description": "Peer clock minus this station's clock, µs"},
    "rtt_us": {"type": "integer", "description": "Round-trip time, µs"}
  },
  "required": ["t_us", "clock_offset_us", "rtt_us"]
}"#;

const RECORDER_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "teleop.RecorderStats",
  "type": "object",
  "properties": {
    "t_us": {"type": "integer", "description": "µs on this station's clock"},
    "written": {"type": "integer", "description": "Messages written so far"},
    "dropped": {"type": "integer", "description": "Entries dropped so far because the queue was full"}
  },
  "required": ["t_us", "written", "dropped"]
}"#;

/// The shared topics, in channel order after the station's sample topic.
const SHARED_TOPICS: [TopicSpec; 6] = [
    TopicSpec {
        topic: TOPIC_SENT,
        schema_name: "teleop.Message",
        schema: MESSAGE_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_RECEIVED,
        schema_name: "teleop.Message",
        schema: MESSAGE_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_MODE,
        schema_name: "teleop.ModeChange",
        schema: MODE_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_SAFETY,
        schema_name: "teleop.SafetyEvent",
        schema: SAFETY_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_CLOCK,
        schema_name: "teleop.ClockSample",
        schema: CLOCK_SCHEMA,
    },
    TopicSpec {
        topic: TOPIC_RECORDER,
        schema_name: "teleop.RecorderStats",
        schema: RECORDER_SCHEMA,
    },
];

/// What a recording is of, written as the [`MANIFEST_METADATA`] metadata record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Manifest {
    /// `master` or `slave`.
    pub role: String,
    /// The output of `git rev-parse HEAD` at start-up, or `unknown`.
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
        versions.insert(
            "teleop-runtime".to_string(),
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
    fn metadata(&self) -> BTreeMap<String, String> {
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

/// `git rev-parse HEAD` in the working directory, else beside the executable, else
/// `unknown`.
pub fn git_commit() -> String {
    let mut dirs: Vec<PathBuf> = vec![PathBuf::from(".")];
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
    {
        dirs.push(dir);
    }
    for dir in dirs {
        let out = std::process::Command::new("git")
            .args(["rev-parse", "HEAD"])
            .current_dir(&dir)
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .output();
        if let Ok(out) = out {
            let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
            if out.status.success() && !text.is_empty() {
                return text;
            }
        }
    }
    "unknown".to_string()
}

/// A safety event's kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SafetyKind {
    /// The slave's command watchdog changed state.
    Watchdog,
    /// The e-stop latched or cleared.
    Estop,
    /// A limit held the target back (force, workspace, speed).
    Limit,
    /// The master's link went silent or was heard again (force fade).
    Link,
}

/// What the loop hands to the recorder. `S` is the station's loop sample.
#[derive(Debug, Clone)]
pub enum Entry<S> {
    /// One loop sample, on the station's sample topic.
    Sample(S),
    /// An envelope the station sent (`sent = true`) or received, as encoded bytes.
    Message {
        /// µs on the station clock.
        t_us: u64,
        /// Sent or received.
        sent: bool,
        /// Datagram or control stream.
        channel: Channel,
        /// The encoded envelope (decoded on the recorder thread).
        bytes: Vec<u8>,
    },
    /// The mode in force changed.
    Mode {
        /// µs on the station clock.
        t_us: u64,
        /// The mode now in force.
        mode: String,
        /// The mode requested, when it differs.
        requested: Option<String>,
    },
    /// A safety event.
    Safety {
        /// µs on the station clock.
        t_us: u64,
        /// What kind.
        kind: SafetyKind,
        /// The new state.
        state: String,
        /// Details for a reader.
        detail: String,
    },
    /// A clock sample from the heartbeats.
    Clock {
        /// µs on the station clock.
        t_us: u64,
        /// Peer clock − this station's clock, µs.
        clock_offset_us: i64,
        /// Round trip, µs.
        rtt_us: u64,
    },
}

/// Deserialises an `f64` that JSON may hold as `null` (serde_json writes NaN and the
/// infinities as `null`): `null` reads back as NaN. For `#[serde(deserialize_with = …)]` on
/// the sample types' float fields.
pub fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A loop sample: it knows its time.
pub trait Sample: Serialize + Send + 'static {
    /// µs on the station clock.
    fn t_us(&self) -> u64;
}

/// The loop's end of the recorder: cheap to clone, never blocks.
#[derive(Debug)]
pub struct RecordSink<S> {
    tx: SyncSender<Entry<S>>,
    dropped: Arc<AtomicU64>,
}

impl<S> Clone for RecordSink<S> {
    fn clone(&self) -> Self {
        RecordSink {
            tx: self.tx.clone(),
            dropped: Arc::clone(&self.dropped),
        }
    }
}

impl<S> RecordSink<S> {
    /// Queues `entry`; drops and counts it when the queue is full (or the recorder failed).
    #[inline]
    pub fn record(&self, entry: Entry<S>) {
        match self.tx.try_send(entry) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Entries dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// What the recorder thread reports when it ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecorderStats {
    /// MCAP messages written.
    pub written: u64,
    /// Entries dropped because the queue was full.
    pub dropped: u64,
    /// Entries that could not be encoded (an envelope that does not decode).
    pub unencodable: u64,
}

/// The recorder thread.
#[derive(Debug)]
pub struct Recorder {
    handle: JoinHandle<anyhow::Result<RecorderStats>>,
    path: PathBuf,
}

/// Builds the MCAP writer: zstd chunks of [`CHUNK_SIZE`].
fn open_writer(path: &Path) -> anyhow::Result<mcap::Writer<BufWriter<File>>> {
    use anyhow::Context;
    let file = File::create(path)
        .with_context(|| format!("cannot create the recording {}", path.display()))?;
    let writer = mcap::WriteOptions::new()
        .profile("")
        .chunk_size(Some(CHUNK_SIZE))
        .create(BufWriter::new(file))
        .with_context(|| format!("cannot start the recording {}", path.display()))?;
    Ok(writer)
}

impl Recorder {
    /// Creates `path`, writes the schemas, channels and `manifest`, and starts the recorder
    /// thread. `epoch` is the instant the station clock reads 0 (the manifest's
    /// `clock_epoch_unix_ns` is filled from it). Errors (the file cannot be created) come
    /// back here, before the loop starts.
    pub fn start<S: Sample>(
        path: &Path,
        sample_topic: TopicSpec,
        mut manifest: Manifest,
        epoch: Instant,
    ) -> anyhow::Result<(Recorder, RecordSink<S>)> {
        let epoch_unix_ns = unix_ns_at(epoch);
        manifest.clock_epoch_unix_ns = epoch_unix_ns;
        let mut writer = open_writer(path)?;
        let mut channels = Vec::with_capacity(1 + SHARED_TOPICS.len());
        for spec in std::iter::once(sample_topic).chain(SHARED_TOPICS) {
            let schema =
                writer.add_schema(spec.schema_name, "jsonschema", spec.schema.as_bytes())?;
            channels.push(writer.add_channel(schema, spec.topic, "json", &BTreeMap::new())?);
        }
        writer.write_metadata(&mcap::records::Metadata {
            name: MANIFEST_METADATA.to_string(),
            metadata: manifest.metadata(),
        })?;
        writer.flush()?;
        let (tx, rx) = mpsc::sync_channel(QUEUE_SLOTS);
        let dropped = Arc::new(AtomicU64::new(0));
        let thread = Thread {
            writer,
            channels,
            epoch,
            epoch_unix_ns,
            dropped: Arc::clone(&dropped),
            stats: RecorderStats::default(),
            sequence: 0,
            buf: Vec::with_capacity(1024),
        };
        let handle = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || thread.run(rx))?;
        info!(path = %path.display(), "recording");
        Ok((
            Recorder {
                handle,
                path: path.to_path_buf(),
            },
            RecordSink { tx, dropped },
        ))
    }

    /// Waits for the thread to write what is queued and finish the file (call after every
    /// [`RecordSink`] is dropped, or this waits forever).
    pub fn finish(self) -> anyhow::Result<RecorderStats> {
        let stats = self
            .handle
            .join()
            .map_err(|_| anyhow::anyhow!("the recorder thread panicked"))??;
        if stats.dropped > 0 {
            warn!(
                dropped = stats.dropped,
                "the recorder could not keep up: entries were dropped"
            );
        }
        info!(
            path = %self.path.display(),
            written = stats.written,
            dropped = stats.dropped,
            "recording finished"
        );
        Ok(stats)
    }
}

fn unix_ns_at(instant: Instant) -> u64 {
    let now_sys = SystemTime::now();
    let ago = instant.elapsed();
    let at = now_sys.checked_sub(ago).unwrap_or(UNIX_EPOCH);
    at.duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

// Positions in `Thread::channels`: the sample topic, then SHARED_TOPICS in order.
const CH_SAMPLE: usize = 0;
const CH_SENT: usize = 1;
const CH_RECEIVED: usize = 2;
const CH_MODE: usize = 3;
const CH_SAFETY: usize = 4;
const CH_CLOCK: usize = 5;
const CH_RECORDER: usize = 6;

struct Thread {
    writer: mcap::Writer<BufWriter<File>>,
    /// Channel ids: the sample topic, then [`SHARED_TOPICS`] in order.
    channels: Vec<u16>,
    epoch: Instant,
    epoch_unix_ns: u64,
    dropped: Arc<AtomicU64>,
    stats: RecorderStats,
    sequence: u32,
    buf: Vec<u8>,
}

#[derive(Serialize)]
struct MessageJson<'a> {
    t_us: u64,
    channel: &'static str,
    seq: u64,
    kind: &'static str,
    envelope: &'a Envelope,
}

impl Thread {
    fn run<S: Sample>(mut self, rx: Receiver<Entry<S>>) -> anyhow::Result<RecorderStats> {
        let mut next_flush = Instant::now() + FLUSH_EVERY;
        let result = loop {
            let wait = next_flush.saturating_duration_since(Instant::now());
            match rx.recv_timeout(wait) {
                Ok(entry) => {
                    if let Err(e) = self.write(entry) {
                        break Err(e);
                    }
                    // Take what else is queued without waking up once per entry.
                    let mut failed = None;
                    while let Ok(entry) = rx.try_recv() {
                        if let Err(e) = self.write(entry) {
                            failed = Some(e);
                            break;
                        }
                        if Instant::now() >= next_flush {
                            break;
                        }
                    }
                    if let Some(e) = failed {
                        break Err(e);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break Ok(()),
            }
            if Instant::now() >= next_flush {
                if let Err(e) = self.flush() {
                    break Err(e);
                }
                next_flush = Instant::now() + FLUSH_EVERY;
            }
        };
        if let Err(e) = result {
            // Dropping the receiver makes the loop's sends fail fast, counted as dropped.
            warn!("recording stopped: {e:#}");
            return Err(e);
        }
        self.write_stats()?;
        self.writer.finish()?;
        self.stats.dropped = self.dropped.load(Ordering::Relaxed);
        Ok(self.stats)
    }

    fn flush(&mut self) -> anyhow::Result<()> {
        self.write_stats()?;
        self.writer.flush()?;
        Ok(())
    }

    fn write_stats(&mut self) -> anyhow::Result<()> {
        #[derive(Serialize)]
        struct Stats {
            t_us: u64,
            written: u64,
            dropped: u64,
        }
        let t_us = u64::try_from(self.epoch.elapsed().as_micros()).unwrap_or(u64::MAX);
        let stats = Stats {
            t_us,
            written: self.stats.written,
            dropped: self.dropped.load(Ordering::Relaxed),
        };
        self.put(CH_RECORDER, t_us, &stats)
    }

    fn write<S: Sample>(&mut self, entry: Entry<S>) -> anyhow::Result<()> {
        match entry {
            Entry::Sample(s) => self.put(CH_SAMPLE, s.t_us(), &s),
            Entry::Message {
                t_us,
                sent,
                channel,
                bytes,
            } => match decode(&bytes) {
                Ok(envelope) => {
                    let json = MessageJson {
                        t_us,
                        channel: match channel {
                            Channel::Datagram => "datagram",
                            Channel::Stream => "stream",
                        },
                        seq: envelope.seq,
                        kind: envelope.body.name(),
                        envelope: &envelope,
                    };
                    self.put(if sent { CH_SENT } else { CH_RECEIVED }, t_us, &json)
                }
                Err(_) => {
                    self.stats.unencodable += 1;
                    Ok(())
                }
            },
            Entry::Mode {
                t_us,
                mode,
                requested,
            } => {
                #[derive(Serialize)]
                struct ModeJson {
                    t_us: u64,
                    mode: String,
                    requested: Option<String>,
                }
                self.put(
                    CH_MODE,
                    t_us,
                    &ModeJson {
                        t_us,
                        mode,
                        requested,
                    },
                )
            }
            Entry::Safety {
                t_us,
                kind,
                state,
                detail,
            } => {
                #[derive(Serialize)]
                struct SafetyJson {
                    t_us: u64,
                    kind: SafetyKind,
                    state: String,
                    detail: String,
                }
                self.put(
                    CH_SAFETY,
                    t_us,
                    &SafetyJson {
                        t_us,
                        kind,
                        state,
                        detail,
                    },
                )
            }
            Entry::Clock {
                t_us,
                clock_offset_us,
                rtt_us,
            } => {
                #[derive(Serialize)]
                struct ClockJson {
                    t_us: u64,
                    clock_offset_us: i64,
                    rtt_us: u64,
                }
                self.put(
                    CH_CLOCK,
                    t_us,
                    &ClockJson {
                        t_us,
                        clock_offset_us,
                        rtt_us,
                    },
                )
            }
        }
    }

    /// Writes one JSON message on channel number `index` at station time `t_us`.
    fn put<T: Serialize>(&mut self, index: usize, t_us: u64, value: &T) -> anyhow::Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)?;
        let log_time = self
            .epoch_unix_ns
            .saturating_add(t_us.saturating_mul(1_000));
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[index],
                sequence: self.sequence,
                log_time,
                publish_time: log_time,
            },
            &self.buf,
        )?;
        self.stats.written += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_wire::{encode, Message, PositionCommand};

    #[derive(Debug, Clone, Serialize)]
    struct TestSample {
        t_us: u64,
        x_mm: f64,
    }

    impl Sample for TestSample {
        fn t_us(&self) -> u64 {
            self.t_us
        }
    }

    const TEST_TOPIC: TopicSpec = TopicSpec {
        topic: "/test/sample",
        schema_name: "teleop.TestSample",
        schema: r#"{"type":"object","properties":{"t_us":{"type":"integer"},"x_mm":{"type":"number"}}}"#,
    };

    #[test]
    fn records_read_back_with_the_mcap_reader_with_schemas_and_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.mcap");
        let manifest = Manifest::new("master", "[station]\nrate_hz = 1000.0\n".into());
        let (rec, sink) =
            Recorder::start::<TestSample>(&path, TEST_TOPIC, manifest, Instant::now()).unwrap();
        const N: u64 = 500;
        for k in 0..N {
            sink.record(Entry::Sample(TestSample {
                t_us: k * 1_000,
                x_mm: k as f64 * 0.5,
            }));
        }
        let cmd = Message::PositionCommand(PositionCommand {
            x_mm: [0.0, 0.0, 1.5],
            xdot_mm_s: [0.0; 3],
        });
        sink.record(Entry::Message {
            t_us: 7,
            sent: true,
            channel: Channel::Datagram,
            bytes: encode(&Envelope::new(42, 7, cmd)),
        });
        sink.record(Entry::Clock {
            t_us: 9,
            clock_offset_us: -1234,
            rtt_us: 150,
        });
        assert_eq!(sink.dropped(), 0);
        drop(sink);
        let stats = rec.finish().unwrap();
        assert_eq!(stats.dropped, 0);
        assert!(stats.written >= N + 2);

        let bytes = std::fs::read(&path).unwrap();
        // A finished file has its summary: schemas and channels are indexed there.
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let topics: Vec<&str> = summary
            .channels
            .values()
            .map(|c| c.topic.as_str())
            .collect();
        for t in ["/test/sample", TOPIC_SENT, TOPIC_CLOCK, TOPIC_SAFETY] {
            assert!(topics.contains(&t), "{t} in {topics:?}");
        }
        let mut samples = 0u64;
        let mut sent = None;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.channel.message_encoding, "json");
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            assert_eq!(schema.encoding, "jsonschema");
            serde_json::from_slice::<serde_json::Value>(&schema.data).expect("schema is JSON");
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            match m.channel.topic.as_str() {
                "/test/sample" => {
                    assert_eq!(v["t_us"].as_u64(), Some(samples * 1_000));
                    assert_eq!(v["x_mm"].as_f64(), Some(samples as f64 * 0.5));
                    samples += 1;
                }
                TOPIC_SENT => sent = Some(v),
                _ => {}
            }
        }
        assert_eq!(samples, N);
        let sent = sent.expect("the sent message");
        assert_eq!(sent["seq"], 42);
        assert_eq!(sent["kind"], "PositionCommand");
        assert_eq!(sent["channel"], "datagram");
        assert_eq!(
            sent["envelope"]["body"]["PositionCommand"]["x_mm"][2].as_f64(),
            Some(1.5)
        );
        // The manifest metadata record.
        let index = summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == MANIFEST_METADATA)
            .expect("a manifest");
        let meta = mcap::read::metadata(&bytes, index).unwrap();
        assert_eq!(meta.metadata["role"], "master");
        let doc: toml::Value = toml::from_str(&meta.metadata[MANIFEST_TOML_KEY]).unwrap();
        assert_eq!(doc["config"]["station"]["rate_hz"].as_float(), Some(1000.0));
        assert!(!doc["git_commit"].as_str().unwrap().is_empty());
    }

    #[test]
    fn a_full_queue_drops_and_counts_without_blocking() {
        let (tx, _rx) = mpsc::sync_channel::<Entry<TestSample>>(2);
        let sink = RecordSink {
            tx,
            dropped: Arc::new(AtomicU64::new(0)),
        };
        for k in 0..5 {
            sink.record(Entry::Sample(TestSample { t_us: k, x_mm: 0.0 }));
        }
        assert_eq!(sink.dropped(), 3);
    }
}
