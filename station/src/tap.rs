//! The loop's side of the recording (`--record`), for either role: a [`Tap`] on the
//! recorder's bounded queue that never blocks the loop, with the entries both roles write
//! (messages, safety events, mode changes, the e-stop once per change).

use teleop_record::{Entry, RecordSink, SafetyKind};
use teleop_wire::{Channel, EStopReason, Mode};

/// The loop's side of the recording: the sink, and the e-stop last recorded, to record
/// its changes once. Does nothing without `--record`.
pub struct Tap<S> {
    sink: Option<RecordSink<S>>,
    estop: Option<u16>,
}

impl<S> Tap<S> {
    /// The tap of `sink` (none without `--record`).
    pub fn new(sink: Option<RecordSink<S>>) -> Self {
        Tap { sink, estop: None }
    }

    /// Whether the station records.
    pub fn on(&self) -> bool {
        self.sink.is_some()
    }

    /// Queues `entry` (dropped and counted when the queue is full).
    pub fn put(&self, entry: Entry<S>) {
        if let Some(sink) = &self.sink {
            sink.record(entry);
        }
    }

    /// An envelope sent or received (the recorder decodes the bytes).
    pub fn message(&self, now: u64, sent: bool, channel: Channel, bytes: &[u8]) {
        if self.on() {
            self.put(Entry::Message {
                t_us: now,
                sent,
                channel,
                bytes: bytes.to_vec(),
            });
        }
    }

    /// A safety event.
    pub fn safety(&self, now: u64, kind: SafetyKind, state: &str, detail: String) {
        self.put(Entry::Safety {
            t_us: now,
            kind,
            state: state.into(),
            detail,
        });
    }

    /// A mode change: the mode in force, and the one asked for while it differs.
    pub fn mode(&self, now: u64, mode: Mode, requested: Option<Mode>) {
        self.put(Entry::Mode {
            t_us: now,
            mode: mode.to_string(),
            requested: requested.map(|m| m.to_string()),
        });
    }

    /// The e-stop latch (its reason code), recorded when it changes.
    pub fn estop(&mut self, now: u64, estop: Option<u16>) {
        if estop == self.estop {
            return;
        }
        self.estop = estop;
        match estop {
            Some(code) => self.safety(
                now,
                SafetyKind::Estop,
                "latched",
                EStopReason::from(code).to_string(),
            ),
            None => self.safety(now, SafetyKind::Estop, "cleared", String::new()),
        }
    }
}
