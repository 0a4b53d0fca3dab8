//! One child process of the demo: spawned with its output captured to a log file, watched for
//! a readiness line, and stopped cleanly (SIGINT, a deadline, then SIGKILL).
//!
//! Both of the child's streams are pipes read by two threads, which append each line to
//! `DIR/<name>.log` (flushed per line, so `tail -f` follows it) and keep what the demo needs:
//! every stdout line (the stations print little there; the relay prints its final counters),
//! the last status line on stderr, and the first line, on either stream, that contains the
//! readiness marker given at spawn. Nothing else is kept in memory, however long the run.
//!
//! Each child runs in a process group of its own, so a Ctrl-C on the terminal reaches the
//! demo alone and the demo stops the children in order (the relay, signalled twice, would
//! exit without its counters). On Linux the child also gets SIGTERM should the demo die
//! without stopping it (`PR_SET_PDEATHSIG`); a child must therefore be spawned from the
//! thread that outlives it, the demo's main thread.

use anyhow::{bail, Context};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The child's stdout lines kept at most (the rest are in the log file only).
const MAX_STDOUT_LINES: usize = 10_000;

/// Which stream a line came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    Stdout,
    Stderr,
}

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

/// What the reader threads saw.
#[derive(Debug, Default)]
struct Seen {
    stdout: Vec<String>,
    ready_line: Option<String>,
    /// Per [`Spec::watch`] marker, the first line containing it.
    watched: Vec<Option<String>>,
    last_status: Option<String>,
    /// The last few stderr lines, for error messages.
    tail: std::collections::VecDeque<String>,
    /// Streams at end of file (0, 1 or 2).
    closed: u8,
}

#[derive(Debug, Default)]
struct Shared {
    seen: Mutex<Seen>,
    changed: Condvar,
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, Seen> {
        self.seen.lock().unwrap_or_else(|p| p.into_inner())
    }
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

/// A running (or ended) child.
#[derive(Debug)]
pub struct ChildProcess {
    spec: Spec,
    child: Child,
    stdin: Option<ChildStdin>,
    log_path: PathBuf,
    shared: Arc<Shared>,
    readers: Vec<JoinHandle<()>>,
    ended: Option<Ended>,
}

impl ChildProcess {
    /// Starts `spec` with its output going to `dir/<name>.log`.
    pub fn spawn(spec: Spec, dir: &Path) -> anyhow::Result<ChildProcess> {
        let log_path = dir.join(format!("{}.log", spec.name));
        let log = File::create(&log_path)
            .with_context(|| format!("cannot create {}", log_path.display()))?;
        let log = Arc::new(Mutex::new(log));
        let mut cmd = Command::new(&spec.program);
        cmd.args(&spec.args)
            .stdin(if spec.stdin_pipe {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .env("RUST_LOG", child_log_filter());
        isolate(&mut cmd);
        let mut child = cmd
            .spawn()
            .with_context(|| format!("cannot start {}", spec.program.display()))?;
        let shared = Arc::new(Shared::default());
        shared.lock().watched = vec![None; spec.watch.len()];
        let mut readers = Vec::with_capacity(2);
        let out = child.stdout.take().context("stdout is piped")?;
        let err = child.stderr.take().context("stderr is piped")?;
        for (stream, pipe) in [
            (Stream::Stdout, Box::new(out) as Box<dyn Read + Send>),
            (Stream::Stderr, Box::new(err)),
        ] {
            let (shared, log, spec) = (Arc::clone(&shared), Arc::clone(&log), spec.clone());
            readers.push(
                std::thread::Builder::new()
                    .name(format!("demo-{}-{stream:?}", spec.name))
                    .spawn(move || read_lines(pipe, stream, &spec, &log, &shared))
                    .context("cannot start a log reader thread")?,
            );
        }
        Ok(ChildProcess {
            stdin: child.stdin.take(),
            spec,
            child,
            log_path,
            shared,
            readers,
            ended: None,
        })
    }

    /// The short name.
    pub fn name(&self) -> &'static str {
        self.spec.name
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The log file.
    pub fn log_path(&self) -> &Path {
        &self.log_path
    }

    /// The stdin pipe, once (when spawned with `stdin_pipe`).
    pub fn take_stdin(&mut self) -> Option<ChildStdin> {
        self.stdin.take()
    }

    /// Waits until the readiness line appears and returns it; fails if the child exits
    /// first or `within` passes (naming the child, the log and its last lines), or as soon
    /// as `cancel` is set (a signal to the demo).
    pub fn wait_ready(&mut self, within: Duration, cancel: &AtomicBool) -> anyhow::Result<String> {
        let deadline = Instant::now() + within;
        loop {
            if cancel.load(Ordering::Relaxed) {
                bail!("interrupted while waiting for {} to be ready", self.name());
            }
            {
                let seen = self.shared.lock();
                if let Some(line) = &seen.ready_line {
                    return Ok(line.clone());
                }
            }
            if let Some(ended) = self.poll_exit()? {
                // Let the readers drain what the child wrote last.
                self.join_readers(Duration::from_secs(1));
                if let Some(line) = self.shared.lock().ready_line.clone() {
                    return Ok(line);
                }
                bail!(
                    "{} exited ({}) before it was ready (no line with {:?}); its log {}:\n{}",
                    self.name(),
                    ended.status,
                    self.spec.ready_marker,
                    self.log_path.display(),
                    self.tail()
                );
            }
            let now = Instant::now();
            if now >= deadline {
                bail!(
                    "{} was not ready within {:.0} s (no line with {:?}); its log {}:\n{}",
                    self.name(),
                    within.as_secs_f64(),
                    self.spec.ready_marker,
                    self.log_path.display(),
                    self.tail()
                );
            }
            let seen = self.shared.lock();
            if seen.ready_line.is_none() {
                let step = (deadline - now).min(Duration::from_millis(50));
                drop(self.shared.changed.wait_timeout(seen, step));
            }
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
        let Some(k) = self.spec.watch.iter().position(|m| *m == marker) else {
            bail!("{} is not watched for {marker:?}", self.name());
        };
        let deadline = Instant::now() + within;
        loop {
            if cancel.load(Ordering::Relaxed) {
                bail!(
                    "interrupted while waiting for {} to print {marker:?}",
                    self.name()
                );
            }
            {
                let seen = self.shared.lock();
                if let Some(line) = &seen.watched[k] {
                    return Ok(Some(line.clone()));
                }
                if seen.closed == 2 {
                    return Ok(None);
                }
            }
            let now = Instant::now();
            if now >= deadline || self.poll_exit()?.is_some() {
                self.join_readers(Duration::from_millis(500));
                return Ok(self.shared.lock().watched[k].clone());
            }
            let seen = self.shared.lock();
            if seen.watched[k].is_none() {
                let step = (deadline - now).min(Duration::from_millis(50));
                drop(self.shared.changed.wait_timeout(seen, step));
            }
        }
    }

    /// The last status line on stderr, if any.
    pub fn last_status(&self) -> Option<String> {
        self.shared.lock().last_status.clone()
    }

    /// Every stdout line so far (up to the first 10 000).
    pub fn stdout_lines(&self) -> Vec<String> {
        self.shared.lock().stdout.clone()
    }

    /// The last stderr lines, indented, for error messages.
    pub fn tail(&self) -> String {
        let seen = self.shared.lock();
        if seen.tail.is_empty() {
            return "  (nothing on stderr)".to_owned();
        }
        seen.tail
            .iter()
            .map(|l| format!("  {l}"))
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// How the child ended, if it has (reaps it).
    pub fn poll_exit(&mut self) -> anyhow::Result<Option<Ended>> {
        if self.ended.is_none() {
            if let Some(status) = self
                .child
                .try_wait()
                .with_context(|| format!("cannot wait for {}", self.name()))?
            {
                self.ended = Some(ended(status, false));
            }
        }
        Ok(self.ended.clone())
    }

    /// Asks the child to stop (SIGINT), as Ctrl-C would. No-op once it has ended.
    pub fn interrupt(&mut self) -> anyhow::Result<()> {
        if self.poll_exit()?.is_none() {
            send_interrupt(&self.child);
        }
        Ok(())
    }

    /// Waits up to `within` for the child to end after [`interrupt`](Self::interrupt), then
    /// kills it; returns how it ended. The log readers are joined (bounded) afterwards.
    pub fn finish(&mut self, within: Duration) -> anyhow::Result<Ended> {
        let deadline = Instant::now() + within;
        let ended = loop {
            if let Some(e) = self.poll_exit()? {
                break e;
            }
            if Instant::now() >= deadline {
                // SIGKILL; the child may have ended just now, which is fine.
                let _ = self.child.kill();
                let status = self
                    .child
                    .wait()
                    .with_context(|| format!("cannot reap {}", self.name()))?;
                let e = ended(status, true);
                self.ended = Some(e.clone());
                break e;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // Closing our end of its stdin (if any) changes nothing now; drop it anyway.
        self.stdin = None;
        self.join_readers(Duration::from_secs(2));
        Ok(ended)
    }

    /// Waits (bounded) until both reader threads have seen the end of their pipe.
    fn join_readers(&mut self, within: Duration) {
        let deadline = Instant::now() + within;
        let mut seen = self.shared.lock();
        while seen.closed < 2 {
            let now = Instant::now();
            if now >= deadline {
                // A grandchild holding the pipe open; the threads end with it.
                return;
            }
            seen = self
                .shared
                .changed
                .wait_timeout(seen, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        drop(seen);
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}

impl Drop for ChildProcess {
    /// A child still running when the demo unwinds is killed, never left behind.
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The children's `RUST_LOG`: `TELEOP_DEMO_LOG` if set, else `info`. Never the demo's own
/// `RUST_LOG`: the readiness and status lines the demo reads are info lines, and a `warn`
/// meant for something else would hide them.
pub fn child_log_filter() -> String {
    std::env::var("TELEOP_DEMO_LOG").unwrap_or_else(|_| "info".to_owned())
}

fn ended(status: ExitStatus, killed: bool) -> Ended {
    Ended {
        status: status.to_string(),
        success: status.success(),
        killed,
    }
}

/// Copies `pipe` line by line into the log and notes what the demo watches for.
fn read_lines(
    pipe: Box<dyn Read + Send>,
    stream: Stream,
    spec: &Spec,
    log: &Mutex<File>,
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
        {
            let mut f = log.lock().unwrap_or_else(|p| p.into_inner());
            // A full disk must not stop the child: the line is then only lost from the log.
            let _ = f.write_all(&buf);
            if !buf.ends_with(b"\n") {
                let _ = f.write_all(b"\n");
            }
        }
        let line = String::from_utf8_lossy(&buf).trim_end().to_owned();
        let mut seen = shared.lock();
        if seen.ready_line.is_none()
            && line.contains(spec.ready_marker)
            && !spec.watch.iter().any(|w| line.contains(w))
        {
            seen.ready_line = Some(line.clone());
        }
        for (k, marker) in spec.watch.iter().enumerate() {
            if seen.watched[k].is_none() && line.contains(marker) {
                seen.watched[k] = Some(line.clone());
            }
        }
        match stream {
            Stream::Stdout => {
                if seen.stdout.len() < MAX_STDOUT_LINES {
                    seen.stdout.push(line);
                }
            }
            Stream::Stderr => {
                if line.contains(spec.status_marker) {
                    seen.last_status = Some(line.clone());
                }
                if seen.tail.len() == 20 {
                    seen.tail.pop_front();
                }
                seen.tail.push_back(line);
            }
        }
        drop(seen);
        shared.changed.notify_all();
    }
    shared.lock().closed += 1;
    shared.changed.notify_all();
}

/// Its own process group; on Linux, SIGTERM when the demo dies.
#[cfg(unix)]
fn isolate(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    cmd.process_group(0);
    #[cfg(target_os = "linux")]
    {
        // SAFETY: between fork and exec only async-signal-safe calls are made (getpid of
        // the parent was taken before the fork; prctl and getppid are system calls).
        let parent = std::process::id() as libc::pid_t;
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The demo died between fork and prctl: do not outlive it.
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("the demo has exited"));
                }
                Ok(())
            });
        }
    }
}

#[cfg(not(unix))]
fn isolate(_cmd: &mut Command) {}

#[cfg(unix)]
fn send_interrupt(child: &Child) {
    if let Ok(pid) = libc::pid_t::try_from(child.id()) {
        // SAFETY: kill(2) on the pid of a child we have not reaped yet (so not reused).
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }
}

#[cfg(not(unix))]
fn send_interrupt(child: &Child) {
    // No SIGINT: the deadline in `finish` ends in a kill.
    let _ = child;
}

/// Whether process `pid` exists (and is not a zombie awaiting its parent).
#[cfg(target_os = "linux")]
pub fn pid_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the command name in parentheses: `Z` is a zombie.
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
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
    fn output_goes_to_the_log_and_readiness_is_seen() {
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
        let pid = c.pid();
        c.interrupt().unwrap();
        let ended = c.finish(Duration::from_secs(10)).unwrap();
        assert!(!ended.success && !ended.killed, "{ended:?}");
        assert_eq!(c.last_status().as_deref(), Some("x status a=2"));
        let log = std::fs::read_to_string(dir.path().join("sh.log")).unwrap();
        assert!(
            log.contains("listening on") && log.contains("x status a=1"),
            "{log}"
        );
        #[cfg(target_os = "linux")]
        assert!(!pid_alive(pid));
        let _ = pid;
    }

    #[test]
    fn a_child_that_ignores_sigint_is_killed_after_the_deadline() {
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
        // Never printed: the wait ends at its deadline with nothing.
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
