//! # teleop-record — a station's recording
//!
//! One job: what a station records and how, written once for the stations (which record) and
//! the lab (which reads the recordings back). Every loop sample, every message sent and
//! received, mode changes, safety events and clock samples go to an MCAP file, written by a
//! thread of its own (docs/ARCHITECTURE.md):
//!
//! - **Format**: MCAP, JSON-encoded messages (`message_encoding = "json"`) with JSON schemas
//!   (`schema encoding = "jsonschema"`), zstd-compressed chunks, so the official `mcap`
//!   readers and Foxglove open it. The manifest ([`manifest`]) is a metadata record named
//!   [`MANIFEST_METADATA`]; its [`MANIFEST_TOML_KEY`] entry holds the whole manifest as TOML.
//! - **Topics** ([`topics`]): the station's sample topic ([`Sample::TOPIC`]: the
//!   [`master`]'s [`MasterSample`], the [`slave`]'s [`SlaveSample`]), and the shared
//!   [`TOPIC_SENT`], [`TOPIC_RECEIVED`], [`TOPIC_MODE`], [`TOPIC_SAFETY`], [`TOPIC_CLOCK`] and
//!   [`TOPIC_RECORDER`]. Every message carries `t_us`, µs on the station clock; its MCAP log
//!   time is that instant on the wall clock (ns since the Unix epoch), so Foxglove shows real
//!   dates.
//! - **Never slows the loop** ([`recorder`]): the loop hands [`Entry`]s ([`entry`]) to a
//!   bounded channel with [`RecordSink::record`], which never blocks: when the channel is full
//!   the entry is dropped and counted ([`RecordSink::dropped`]). Encoding to JSON (and
//!   decoding the envelopes' bytes) happens on the recorder thread.
//! - **Flush policy**: the recorder thread ends the current chunk and flushes the file at
//!   least every [`FLUSH_EVERY`] (500 ms), and whenever a chunk reaches [`CHUNK_SIZE`]. After
//!   a SIGKILL the file holds every chunk completed before the kill — at most 0.5 s plus the
//!   channel's backlog is lost — and no summary section. Read such a file with a linear
//!   reader that does not require the end magic, e.g. `mcap::sans_io::LinearReader` with
//!   `LinearReaderOptions::with_skip_end_magic(true)` (what `teleop-lab export` does) or
//!   `mcap::io::MessageReader::new_with_options(file,
//!   LinearReaderOptions::default().with_skip_end_magic(true))`, stopping at the first error:
//!   the half-written last chunk. `mcap recover` (the CLI) rewrites it as a complete file.
//! - **Orderly end**: when every [`RecordSink`] is dropped, the thread writes what is queued,
//!   the summary section and the footer ([`Recorder::finish`] waits for it).
//!
//! No async runtime, no sockets: the stations open a recording from their settings
//! (`teleop_station::recording::start`), the lab reads one with the `mcap`
//! crate and these types.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod entry;
pub mod manifest;
pub mod master;
pub mod recorder;
pub mod slave;
pub mod topics;

pub use entry::{f64_or_nan, Entry, LogLevel, Motion, SafetyKind, Sample};
pub use manifest::{git_commit, Manifest, MANIFEST_METADATA, MANIFEST_TOML_KEY};
pub use master::MasterSample;
pub use recorder::{
    RecordError, RecordSink, Recorder, RecorderStats, CHUNK_SIZE, FLUSH_EVERY, QUEUE_SLOTS,
};
pub use slave::SlaveSample;
pub use topics::{
    TopicSpec, FOXGLOVE_LOG_SCHEMA, MESSAGE_SCHEMA, TOPIC_CLOCK, TOPIC_CONTACT, TOPIC_LOG,
    TOPIC_MODE, TOPIC_RECEIVED, TOPIC_RECORDER, TOPIC_SAFETY, TOPIC_SENT,
};
