//! The recorder: a bounded channel from the loop ([`RecordSink`], never blocks) to a thread of
//! its own ([`Recorder`]) that encodes JSON and writes the MCAP file, flushing at least every
//! [`FLUSH_EVERY`].

use crate::entry::{Entry, SafetyKind, Sample};
use crate::manifest::{Manifest, MANIFEST_METADATA};
use crate::topics::SHARED_TOPICS;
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
        let mut channels = Vec::with_capacity(1 + SHARED_TOPICS.len());
        for spec in std::iter::once(S::TOPIC).chain(SHARED_TOPICS) {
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
    fn put<T: Serialize>(&mut self, index: usize, t_us: u64, value: &T) -> Result<(), RecordError> {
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
    use crate::manifest::MANIFEST_TOML_KEY;
    use crate::topics::{TopicSpec, TOPIC_CLOCK, TOPIC_SAFETY, TOPIC_SENT};
    use teleop_wire::{encode, Message, PositionCommand};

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
