//! The loop's side of the recording (`--record`), for either role: a [`Tap`] on the
//! recorder's bounded queue that never blocks the loop, with the entries both roles write
//! (messages, safety events, mode changes, the e-stop once per change, contact, sessions).
//! Safety events, mode changes, contact and session events also go to Foxglove's Log
//! channel (`/log`), named `<role>/<part>`, with the file and line of the station code that
//! reported them.

use std::panic::Location;
use teleop_record::{Entry, LogLevel, RecordSink, SafetyKind, Sample};
use teleop_wire::{Channel, EStopReason, Mode};

/// The loop's side of the recording: the sink, and the e-stop last recorded, to record
/// its changes once. Does nothing without `--record`.
pub struct Tap<S> {
    sink: Option<RecordSink<S>>,
    estop: Option<u16>,
}

impl<S: Sample> Tap<S> {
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

    /// A line for Foxglove's Log panel from `part` (`safety`, `mode`, `link`, `contact`),
    /// with the caller's file and line.
    #[track_caller]
    pub fn log(&self, now: u64, level: LogLevel, part: &str, message: String) {
        if !self.on() {
            return;
        }
        let at = Location::caller();
        self.put(Entry::Log {
            t_us: now,
            level,
            name: format!("{}/{part}", S::ROLE),
            message,
            file: at.file(),
            line: at.line(),
        });
    }

    /// A safety event, also as a log line: an e-stop that latched is an error, a latch that
    /// cleared or a link heard again is news, the rest (watchdog, limits, a fading link)
    /// warnings.
    #[track_caller]
    pub fn safety(&self, now: u64, kind: SafetyKind, state: &str, detail: String) {
        let level = match (kind, state) {
            (SafetyKind::Estop, "latched") => LogLevel::Error,
            (SafetyKind::Estop, _) | (SafetyKind::Link, "fresh") => LogLevel::Info,
            (SafetyKind::Watchdog, "tracking" | "waiting") => LogLevel::Info,
            _ => LogLevel::Warning,
        };
        let kind_name = match kind {
            SafetyKind::Watchdog => "watchdog",
            SafetyKind::Estop => "e-stop",
            SafetyKind::Limit => "limit",
            SafetyKind::Link => "link",
        };
        let line = if detail.is_empty() {
            format!("{kind_name} {state}")
        } else {
            format!("{kind_name} {state}: {detail}")
        };
        self.log(now, level, "safety", line);
        self.put(Entry::Safety {
            t_us: now,
            kind,
            state: state.into(),
            detail,
        });
    }

    /// A mode change: the mode in force, and the one asked for while it differs (also as a
    /// log line).
    #[track_caller]
    pub fn mode(&self, now: u64, mode: Mode, requested: Option<Mode>) {
        let line = match requested {
            Some(r) => format!("mode {mode} (switching to {r})"),
            None => format!("mode {mode}"),
        };
        self.log(now, LogLevel::Info, "mode", line);
        self.put(Entry::Mode {
            t_us: now,
            mode: mode.to_string(),
            requested: requested.map(|m| m.to_string()),
        });
    }

    /// The contact detector changed state: `in_contact` from now on, `first` for the
    /// station's first contact (also as a log line).
    #[track_caller]
    pub fn contact(&self, now: u64, in_contact: bool, first: bool, x_mm: f64, force_n: f64) {
        let what = match (in_contact, first) {
            (true, true) => "first contact",
            (true, false) => "contact",
            (false, _) => "contact released",
        };
        let line = format!("{what} at {x_mm:.2} mm, {force_n:.3} N");
        self.log(now, LogLevel::Info, "contact", line);
        self.put(Entry::Contact {
            t_us: now,
            in_contact,
            first,
            x_mm,
            force_n,
        });
    }

    /// The e-stop latch (its reason code), recorded when it changes.
    #[track_caller]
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
