//! The child's output as the reader threads see it: each line appended to the log, kept as
//! the [`Spec`] asks, and checked against the watches.

use crate::spec::{Keep, Spec, Stream, WatchKind};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;

/// The lines kept of one stream.
#[derive(Debug)]
pub(crate) struct Kept {
    keep: Keep,
    pub(crate) lines: VecDeque<String>,
    /// Lines seen, kept or not.
    pub(crate) count: u64,
    /// The stream is at end of file.
    pub(crate) closed: bool,
}

impl Kept {
    fn new(keep: Keep) -> Kept {
        Kept {
            keep,
            lines: VecDeque::new(),
            count: 0,
            closed: false,
        }
    }

    fn push(&mut self, line: &str) {
        self.count += 1;
        match self.keep {
            Keep::All => self.lines.push_back(line.to_owned()),
            Keep::First(n) => {
                if self.lines.len() < n {
                    self.lines.push_back(line.to_owned());
                }
            }
            Keep::Last(n) => {
                if n == 0 {
                    return;
                }
                if self.lines.len() == n {
                    self.lines.pop_front();
                }
                self.lines.push_back(line.to_owned());
            }
        }
    }
}

/// What the reader threads saw.
#[derive(Debug)]
pub(crate) struct Seen {
    pub(crate) stdout: Kept,
    pub(crate) stderr: Kept,
    /// Per [`Spec::watches`] entry, the line it keeps.
    pub(crate) watched: Vec<Option<String>>,
}

impl Seen {
    pub(crate) fn stream(&self, stream: Stream) -> &Kept {
        match stream {
            Stream::Stdout => &self.stdout,
            Stream::Stderr => &self.stderr,
        }
    }

    fn stream_mut(&mut self, stream: Stream) -> &mut Kept {
        match stream {
            Stream::Stdout => &mut self.stdout,
            Stream::Stderr => &mut self.stderr,
        }
    }

    pub(crate) fn all_closed(&self) -> bool {
        self.stdout.closed && self.stderr.closed
    }
}

/// [`Seen`] behind a lock, with a condition variable signalled at every line and end of file.
#[derive(Debug)]
pub(crate) struct Shared {
    seen: Mutex<Seen>,
    pub(crate) changed: Condvar,
}

impl Shared {
    pub(crate) fn new(spec: &Spec) -> Shared {
        Shared {
            seen: Mutex::new(Seen {
                stdout: Kept::new(spec.keep_stdout),
                stderr: Kept::new(spec.keep_stderr),
                watched: vec![None; spec.watches.len()],
            }),
            changed: Condvar::new(),
        }
    }

    pub(crate) fn lock(&self) -> MutexGuard<'_, Seen> {
        self.seen.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Waits for a change until `deadline` (or a spurious wake-up): re-check after it.
    pub(crate) fn wait_until<'a>(
        &self,
        guard: MutexGuard<'a, Seen>,
        deadline: Instant,
    ) -> MutexGuard<'a, Seen> {
        let left = deadline.saturating_duration_since(Instant::now());
        self.changed
            .wait_timeout(guard, left)
            .unwrap_or_else(|p| p.into_inner())
            .0
    }
}

/// Copies `pipe` line by line into the log (if any), keeps and watches as `spec` says.
pub(crate) fn read_lines(
    pipe: Box<dyn Read + Send>,
    stream: Stream,
    spec: &Spec,
    log: Option<&Mutex<File>>,
    shared: &Shared,
) {
    let mut reader = BufReader::new(pipe);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        match reader.read_until(b'\n', &mut buf) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        if let Some(log) = log {
            let mut f = log.lock().unwrap_or_else(|p| p.into_inner());
            // A full disk must not stop the child: the line is then only lost from the log.
            let _ = f.write_all(&buf);
            if !buf.ends_with(b"\n") {
                let _ = f.write_all(b"\n");
            }
        }
        let line = String::from_utf8_lossy(&buf);
        let line = line.strip_suffix('\n').unwrap_or(&line);
        let line = line.strip_suffix('\r').unwrap_or(line);
        let mut seen = shared.lock();
        for (k, w) in spec.watches.iter().enumerate() {
            if w.stream.is_some_and(|s| s != stream) {
                continue;
            }
            let wanted = w.kind == WatchKind::Last || seen.watched[k].is_none();
            if wanted && (w.accepts)(line) {
                seen.watched[k] = Some(line.to_owned());
            }
        }
        seen.stream_mut(stream).push(line);
        drop(seen);
        shared.changed.notify_all();
    }
    shared.lock().stream_mut(stream).closed = true;
    shared.changed.notify_all();
}
