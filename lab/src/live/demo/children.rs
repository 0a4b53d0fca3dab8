//! One child process of the demo, on [`teleop_supervisor`]: its output captured to
//! `DIR/<name>.log`, watched for a readiness line, a status line and the markers the demo
//! asks for, and stopped cleanly (SIGINT, a deadline, then SIGKILL).
//!
//! What the demo keeps in memory: every stdout line up to [`MAX_STDOUT_LINES`] (the stations
//! print little there; the relay prints its final counters), the last [`TAIL_LINES`] stderr
//! lines (for error messages), the last status line on stderr, and the first line, on either
//! stream, that contains the readiness marker or one of the watched markers.
//!
//! Each child runs in a process group of its own, so a Ctrl-C on the terminal reaches the
//! demo alone and the demo stops the children in order (the relay, signalled twice, would
//! exit without its counters). On Linux the child also gets SIGTERM should the demo die
//! without stopping it; a child must therefore be spawned from the thread that outlives it,
//! the demo's main thread.

use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::ChildStdin;
use std::sync::atomic::AtomicBool;
use std::time::Duration;
use teleop_supervisor::{Keep, Process, Stream, WaitEnd, WatchKind};

/// The child's stdout lines kept at most (the rest are in the log file only).
pub const MAX_STDOUT_LINES: usize = 10_000;
/// The child's last stderr lines kept, for error messages.
pub const TAIL_LINES: usize = 20;

const READY: &str = "ready";
const STATUS: &str = "status";

/// What to spawn.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Short name: the log is `<name>.log`.
    pub name: &'static str,
    /// The program.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
    /// The child is ready once a line (stdout or stderr) contains this — a line that also
    /// contains one of the [`Spec::watch`] markers never counts (`listening on ` is in
    /// `http api listening on ` too).
    pub ready_marker: &'static str,
    /// A stderr line containing this is a status line (the last one is kept).
    pub status_marker: &'static str,
    /// Give the child a stdin pipe ([`ChildProcess::take_stdin`]); otherwise /dev/null.
    pub stdin_pipe: bool,
    /// More markers to watch for: the first line (either stream) containing each is kept
    /// ([`ChildProcess::wait_line`]), e.g. `http api listening on `.
    pub watch: &'static [&'static str],
}

/// How a child ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ended {
    /// Its exit status as text (`exit status: 0`, `signal: 9 (SIGKILL)`).
    pub status: String,
    /// Whether it exited with status 0.
    pub success: bool,
    /// Whether the demo had to kill it.
    pub killed: bool,
}

impl From<teleop_supervisor::Ended> for Ended {
    fn from(e: teleop_supervisor::Ended) -> Ended {
        Ended {
            status: e.status.to_string(),
            success: e.status.success(),
            killed: e.killed,
        }
    }
}

/// A running (or ended) child.
#[derive(Debug)]
pub struct ChildProcess {
    spec: Spec,
    process: Process,
    log_path: PathBuf,
}

impl ChildProcess {
    /// Starts `spec` with its output going to `dir/<name>.log`.
    pub fn spawn(spec: Spec, dir: &Path) -> anyhow::Result<ChildProcess> {
        let log_path = dir.join(format!("{}.log", spec.name));
        let (ready, watch) = (spec.ready_marker, spec.watch);
        let status = spec.status_marker;
        let mut s = teleop_supervisor::Spec::new(spec.name, &spec.program)
            .args(spec.args.iter().cloned())
            .env("RUST_LOG", child_log_filter())
            .stdin_pipe(spec.stdin_pipe)
            .log_file(&log_path)
            .keep(Keep::First(MAX_STDOUT_LINES), Keep::Last(TAIL_LINES))
            .watch(READY, WatchKind::First, None, move |l| {
                l.contains(ready) && !watch.iter().any(|w| l.contains(w))
            })
            .watch(STATUS, WatchKind::Last, Some(Stream::Stderr), move |l| {
                l.contains(status)
            })
            .isolated();
        for marker in spec.watch {
            s = s.watch(*marker, WatchKind::First, None, move |l| l.contains(marker));
        }
        let process = Process::spawn(s)?;
        Ok(ChildProcess {
            spec,
            process,
            log_path,
        })
    }

    /// The short name.
    pub fn name(&self) -> &'static str {
        self.spec.name
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.process.pid()
    }

    /// The log file.
    pub fn log_path(&self) -> &Path {
        &self.log_path
    }

    /// The stdin pipe, once (when spawned with `stdin_pipe`).
    pub fn take_stdin(&mut self) -> Option<ChildStdin> {
        self.process.take_stdin()
    }

    /// Waits until the readiness line appears and returns it; fails if the child exits
    /// first or `within` passes (naming the child, the log and its last lines), or as soon
    /// as `cancel` is set (a signal to the demo).
    pub fn wait_ready(&mut self, within: Duration, cancel: &AtomicBool) -> anyhow::Result<String> {
        match self.process.wait_watched(READY, within, cancel) {
            Ok(line) => Ok(line),
            Err(WaitEnd::Cancelled) => {
                bail!("interrupted while waiting for {} to be ready", self.name())
            }
            Err(WaitEnd::Ended(ended)) => bail!(
                "{} exited ({}) before it was ready (no line with {:?}); its log {}:\n{}",
                self.name(),
                ended.status,
                self.spec.ready_marker,
                self.log_path.display(),
                self.tail()
            ),
            Err(WaitEnd::TimedOut) => bail!(
                "{} was not ready within {:.0} s (no line with {:?}); its log {}:\n{}",
                self.name(),
                within.as_secs_f64(),
                self.spec.ready_marker,
                self.log_path.display(),
                self.tail()
            ),
            Err(e) => Err(e).with_context(|| format!("waiting for {} to be ready", self.name())),
        }
    }

    /// Waits up to `within` for the first line containing `marker` (one of [`Spec::watch`]);
    /// `Ok(None)` when the time passes or the child ends without printing one; an error when
    /// `marker` is not watched or `cancel` is set.
    pub fn wait_line(
        &mut self,
        marker: &str,
        within: Duration,
        cancel: &AtomicBool,
    ) -> anyhow::Result<Option<String>> {
        if !self.spec.watch.contains(&marker) {
            bail!("{} is not watched for {marker:?}", self.name());
        }
        match self.process.wait_watched(marker, within, cancel) {
            Ok(line) => Ok(Some(line)),
            Err(WaitEnd::TimedOut | WaitEnd::Ended(_)) => Ok(None),
            Err(WaitEnd::Cancelled) => bail!(
                "interrupted while waiting for {} to print {marker:?}",
                self.name()
            ),
            Err(e) => Err(e).with_context(|| format!("waiting for {}", self.name())),
        }
    }

    /// The last status line on stderr, if any.
    pub fn last_status(&self) -> Option<String> {
        self.process.watched(STATUS)
    }

    /// Every stdout line so far (up to the first 10 000).
    pub fn stdout_lines(&self) -> Vec<String> {
        self.process.lines(Stream::Stdout)
    }

    /// The last stderr lines, indented, for error messages.
    pub fn tail(&self) -> String {
        let tail = self.process.lines(Stream::Stderr);
        if tail.is_empty() {
            return "  (nothing on stderr)".to_owned();
        }
        tail.iter()
            .map(|l| format!("  {l}"))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// How the child ended, if it has (reaps it).
    pub fn poll_exit(&mut self) -> anyhow::Result<Option<Ended>> {
        let ended = self
            .process
            .poll_exit()
            .with_context(|| format!("cannot wait for {}", self.name()))?;
        Ok(ended.map(Ended::from))
    }

    /// Asks the child to stop (SIGINT), as Ctrl-C would. No-op once it has ended.
    pub fn interrupt(&mut self) -> anyhow::Result<()> {
        self.process
            .interrupt()
            .with_context(|| format!("cannot wait for {}", self.name()))
    }

    /// Waits up to `within` for the child to end after [`interrupt`](Self::interrupt), then
    /// kills it; returns how it ended. The log readers are joined (bounded) afterwards.
    pub fn finish(&mut self, within: Duration) -> anyhow::Result<Ended> {
        let ended = self
            .process
            .finish(within)
            .with_context(|| format!("cannot reap {}", self.name()))?;
        Ok(ended.into())
    }
}

/// The children's `RUST_LOG`: `TELEOP_DEMO_LOG` if set, else `info`. Never the demo's own
/// `RUST_LOG`: the readiness and status lines the demo reads are info lines, and a `warn`
/// meant for something else would hide them.
pub fn child_log_filter() -> String {
    std::env::var("TELEOP_DEMO_LOG").unwrap_or_else(|_| "info".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str, ready: &'static str) -> Spec {
        Spec {
            name: "sh",
            program: "/bin/sh".into(),
            args: vec!["-c".into(), script.into()],
            ready_marker: ready,
            status_marker: " status ",
            stdin_pipe: false,
            watch: &["http on "],
        }
    }

    #[test]
    fn readiness_skips_watched_lines_and_the_status_line_is_the_last() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = ChildProcess::spawn(
            sh(
                "echo 'z http on listening on 127.0.0.1:7' >&2; echo 'x status a=1' >&2; echo 'x status a=2' >&2; sleep 0.2; echo 'listening on 127.0.0.1:9'; exec sleep 30",
                "listening on",
            ),
            dir.path(),
        )
        .unwrap();
        let line = c
            .wait_ready(Duration::from_secs(10), &AtomicBool::new(false))
            .unwrap();
        assert_eq!(line, "listening on 127.0.0.1:9");
        let http = c
            .wait_line("http on ", Duration::from_secs(10), &AtomicBool::new(false))
            .unwrap();
        assert_eq!(http.as_deref(), Some("z http on listening on 127.0.0.1:7"));
        c.interrupt().unwrap();
        let ended = c.finish(Duration::from_secs(10)).unwrap();
        assert!(!ended.success && !ended.killed, "{ended:?}");
        assert_eq!(c.last_status().as_deref(), Some("x status a=2"));
        let log = std::fs::read_to_string(dir.path().join("sh.log")).unwrap();
        assert!(
            log.contains("listening on") && log.contains("x status a=1"),
            "{log}"
        );
    }

    #[test]
    fn a_line_never_printed_is_none_and_an_unwatched_marker_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = ChildProcess::spawn(
            sh(
                "trap '' INT; echo ready; while :; do sleep 0.05; done",
                "ready",
            ),
            dir.path(),
        )
        .unwrap();
        c.wait_ready(Duration::from_secs(10), &AtomicBool::new(false))
            .unwrap();
        let none = c
            .wait_line(
                "http on ",
                Duration::from_millis(200),
                &AtomicBool::new(false),
            )
            .unwrap();
        assert_eq!(none, None);
        assert!(c
            .wait_line("not watched", Duration::ZERO, &AtomicBool::new(false))
            .is_err());
        c.interrupt().unwrap();
        let ended = c.finish(Duration::from_millis(300)).unwrap();
        assert!(ended.killed, "{ended:?}");
    }

    #[test]
    fn a_child_that_exits_before_it_is_ready_is_an_error_with_its_log() {
        let dir = tempfile::tempdir().unwrap();
        let mut c =
            ChildProcess::spawn(sh("echo 'bad things' >&2; exit 3", "ready"), dir.path()).unwrap();
        let err = c
            .wait_ready(Duration::from_secs(10), &AtomicBool::new(false))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("sh exited") && err.contains("bad things"),
            "{err}"
        );
    }
}
