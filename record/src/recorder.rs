//! The recorder: a bounded channel from the loop ([`RecordSink`], never blocks) to a thread of
//! its own ([`Recorder`]) that encodes JSON and writes the MCAP file, flushing at least every
//! [`FLUSH_EVERY`].

use crate::entry::{Entry, LogLevel, SafetyKind, Sample};
use crate::manifest::{Manifest, MANIFEST_METADATA};
use crate::topics::{TopicSpec, SHARED_TOPICS};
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

/// Entries the channel between the loop and the recorder holds: about 20 s of a 1 kHz
/// station's traffic (three or four entries a tick).
pub const QUEUE_SLOTS: usize = 65_536;
/// The longest time between two flushes of the file.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);
/// A chunk ends (and the file is flushed) once it holds this many uncompressed bytes.
pub const CHUNK_SIZE: u64 = 256 * 1024;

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

/// Why a recording could not be started or written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("cannot create the recording {}", path.display())]
    Create {
        /// The recording's path.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (starting the file, writing or flushing it).
    #[error("cannot write the recording")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded as JSON.
    #[error("cannot encode a message as JSON")]
    Json(#[from] serde_json::Error),
    /// The recorder thread could not be started.
    #[error("cannot start the recorder thread")]
    Spawn(#[source] std::io::Error),
    /// The recorder thread panicked.
    #[error("the recorder thread panicked")]
    Panicked,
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
    handle: JoinHandle<Result<RecorderStats, RecordError>>,
    path: PathBuf,
}

/// Builds the MCAP writer: zstd chunks of [`CHUNK_SIZE`].
fn open_writer(path: &Path) -> Result<mcap::Writer<BufWriter<File>>, RecordError> {
    let file = File::create(path).map_err(|source| RecordError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let writer = mcap::WriteOptions::new()
        .profile("")
        .chunk_size(Some(CHUNK_SIZE))
        .create(BufWriter::new(file))?;
    Ok(writer)
}

impl Recorder {
    /// Creates `path`, writes the schemas, channels and `manifest`, and starts the recorder
    /// thread. `epoch` is the instant the station clock reads 0 (the manifest's
    /// `clock_epoch_unix_ns` is filled from it). Errors (the file cannot be created) come
    /// back here, before the loop starts.
    pub fn start<S: Sample>(
        path: &Path,
        mut manifest: Manifest,
        epoch: Instant,
    ) -> Result<(Recorder, RecordSink<S>), RecordError> {
        let epoch_unix_ns = unix_ns_at(epoch);
        manifest.clock_epoch_unix_ns = epoch_unix_ns;
        let mut writer = open_writer(path)?;
        let topics: Vec<TopicSpec> = std::iter::once(S::TOPIC).chain(SHARED_TOPICS).collect();
        let channels = vec![None; topics.len()];
        writer.write_metadata(&mcap::records::Metadata {
            name: MANIFEST_METADATA.to_string(),
            metadata: manifest.metadata(),
        })?;
        writer.flush()?;
        let (tx, rx) = mpsc::sync_channel(QUEUE_SLOTS);
        let dropped = Arc::new(AtomicU64::new(0));
        let thread = Thread {
            writer,
            topics,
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
            .spawn(move || thread.run(rx))
            .map_err(RecordError::Spawn)?;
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
    pub fn finish(self) -> Result<RecorderStats, RecordError> {
        let stats = self.handle.join().map_err(|_| RecordError::Panicked)??;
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

/// `error: cause: cause…`: an error and its sources on one line, for a log or a panic message.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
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
const CH_LOG: usize = 7;
const CH_CONTACT: usize = 8;

struct Thread {
    writer: mcap::Writer<BufWriter<File>>,
    /// The sample topic, then [`SHARED_TOPICS`] in order.
    topics: Vec<TopicSpec>,
    /// Their channel ids, once written: a channel (and its schema) is added with its first
    /// message, so no channel is empty.
    channels: Vec<Option<u16>>,
    epoch: Instant,
    epoch_unix_ns: u64,
    dropped: Arc<AtomicU64>,
    stats: RecorderStats,
    sequence: u32,
    buf: Vec<u8>,
}

#[derive(Serialize)]
struct MessageJson {
    t_us: u64,
    channel: &'static str,
    seq: u64,
    kind: &'static str,
    envelope: serde_json::Value,
}

/// The envelope as JSON, with the 64-bit session id of a `Hello` as its 16 hex digits: a
/// JSON number above 2^53 loses digits in JavaScript (Foxglove) and in every reader that
/// parses numbers as doubles.
fn envelope_json(envelope: &Envelope) -> Result<serde_json::Value, serde_json::Error> {
    let mut v = serde_json::to_value(envelope)?;
    if let teleop_wire::Message::Hello(h) = envelope.body {
        if let Some(id) = v.pointer_mut("/body/Hello/session_id") {
            *id = serde_json::Value::String(h.session_id.to_string());
        }
    }
    Ok(v)
}

/// `foxglove.Log`'s message, its timestamp on the wall clock.
#[derive(Serialize)]
struct LogJson<'a> {
    timestamp: Stamp,
    level: LogLevel,
    message: &'a str,
    name: &'a str,
    file: &'a str,
    line: u32,
}

/// Foxglove's `time`: s and ns since the Unix epoch.
#[derive(Serialize)]
struct Stamp {
    sec: u64,
    nsec: u32,
}

impl Thread {
    fn run<S: Sample>(mut self, rx: Receiver<Entry<S>>) -> Result<RecorderStats, RecordError> {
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
            warn!("recording stopped: {}", error_chain(&e));
            return Err(e);
        }
        self.write_stats()?;
        self.writer.finish()?;
        self.stats.dropped = self.dropped.load(Ordering::Relaxed);
        Ok(self.stats)
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        self.write_stats()?;
        self.writer.flush()?;
        Ok(())
    }

    fn write_stats(&mut self) -> Result<(), RecordError> {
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

    fn write<S: Sample>(&mut self, entry: Entry<S>) -> Result<(), RecordError> {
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
                        envelope: envelope_json(&envelope)?,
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
            Entry::Log {
                t_us,
                level,
                name,
                message,
                file,
                line,
            } => {
                let ns = self.log_time(t_us);
                let json = LogJson {
                    timestamp: Stamp {
                        sec: ns / 1_000_000_000,
                        nsec: (ns % 1_000_000_000) as u32,
                    },
                    level,
                    message: &message,
                    name: &name,
                    file,
                    line,
                };
                self.put(CH_LOG, t_us, &json)
            }
            Entry::Contact {
                t_us,
                in_contact,
                first,
                x_mm,
                force_n,
            } => {
                #[derive(Serialize)]
                struct ContactJson {
                    t_us: u64,
                    in_contact: bool,
                    first: bool,
                    x_mm: f64,
                    force_n: f64,
                }
                self.put(
                    CH_CONTACT,
                    t_us,
                    &ContactJson {
                        t_us,
                        in_contact,
                        first,
                        x_mm,
                        force_n,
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

    /// Station time `t_us` on the wall clock, ns since the Unix epoch.
    fn log_time(&self, t_us: u64) -> u64 {
        self.epoch_unix_ns
            .saturating_add(t_us.saturating_mul(1_000))
    }

    /// Channel number `index`'s id, adding its schema and channel first if this is its
    /// first message.
    fn channel(&mut self, index: usize) -> Result<u16, RecordError> {
        if let Some(id) = self.channels[index] {
            return Ok(id);
        }
        let spec = self.topics[index];
        let schema =
            self.writer
                .add_schema(spec.schema_name, "jsonschema", spec.schema.as_bytes())?;
        let id = self
            .writer
            .add_channel(schema, spec.topic, "json", &BTreeMap::new())?;
        self.channels[index] = Some(id);
        Ok(id)
    }

    /// Writes one JSON message on channel number `index` at station time `t_us`.
    fn put<T: Serialize>(&mut self, index: usize, t_us: u64, value: &T) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value)?;
        let log_time = self.log_time(t_us);
        let channel_id = self.channel(index)?;
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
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
    use crate::manifest::MANIFEST_TOML_KEY;
    use crate::topics::{
        TopicSpec, TOPIC_CLOCK, TOPIC_CONTACT, TOPIC_LOG, TOPIC_MODE, TOPIC_RECEIVED, TOPIC_SAFETY,
        TOPIC_SENT,
    };
    use teleop_wire::{encode, Hello, Message, PositionCommand, Role, SessionId};

    #[derive(Debug, Clone, Serialize)]
    struct TestSample {
        t_us: u64,
        x_mm: f64,
    }

    impl Sample for TestSample {
        const ROLE: &'static str = "master";
        const TOPIC: TopicSpec = TopicSpec {
            topic: "/test/sample",
            schema_name: "teleop.TestSample",
            schema: r#"{"type":"object","properties":{"t_us":{"type":"integer"},"x_mm":{"type":"number"}}}"#,
        };

        fn t_us(&self) -> u64 {
            self.t_us
        }
    }

    #[test]
    fn records_read_back_with_the_mcap_reader_with_schemas_and_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rec.mcap");
        let manifest = Manifest::new("master", "[station]\nrate_hz = 1000.0\n".into());
        let (rec, sink) = Recorder::start::<TestSample>(&path, manifest, Instant::now()).unwrap();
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
            model_version: None,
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
        // A session id above 2^53, which a JSON number would not keep.
        let hello = Message::Hello(Hello {
            protocol_version: teleop_wire::PROTOCOL_VERSION,
            session_id: SessionId(0xfedc_ba98_7654_3211),
            role: Role::Master,
        });
        sink.record(Entry::Message {
            t_us: 10,
            sent: true,
            channel: Channel::Stream,
            bytes: encode(&Envelope::new(43, 10, hello)),
        });
        sink.record(Entry::Log {
            t_us: 1_500_000,
            level: LogLevel::Error,
            name: "master/safety".into(),
            message: "E-STOP latched".into(),
            file: file!(),
            line: line!(),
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
        for t in ["/test/sample", TOPIC_SENT, TOPIC_CLOCK, TOPIC_LOG] {
            assert!(topics.contains(&t), "{t} in {topics:?}");
        }
        // No empty channels: nothing was received and no safety event happened.
        for t in [TOPIC_SAFETY, TOPIC_RECEIVED, TOPIC_MODE, TOPIC_CONTACT] {
            assert!(!topics.contains(&t), "{t} has no messages: {topics:?}");
        }
        let mut samples = 0u64;
        let (mut sent, mut hello, mut log) = (None, None, None);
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
                TOPIC_SENT if v["kind"] == "Hello" => hello = Some(v),
                TOPIC_SENT => sent = Some(v),
                TOPIC_LOG => {
                    assert_eq!(schema.name, "foxglove.Log");
                    log = Some((v, m.log_time));
                }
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
        let hello = hello.expect("the hello");
        assert_eq!(
            hello["envelope"]["body"]["Hello"]["session_id"],
            "fedcba9876543211"
        );
        let (log, log_time) = log.expect("the log line");
        assert_eq!(log["level"], 4);
        assert_eq!(log["message"], "E-STOP latched");
        assert_eq!(log["name"], "master/safety");
        assert!(log["file"].as_str().unwrap().ends_with("recorder.rs"));
        let ns = log["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
            + log["timestamp"]["nsec"].as_u64().unwrap();
        assert_eq!(ns, log_time, "the timestamp is the message's log time");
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
