//! The running child: [`Process`].

use crate::os;
use crate::output::{read_lines, Shared};
use crate::spec::{Spec, Stream};
use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Why a child could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// The log file could not be created.
    #[error("cannot create {}", path.display())]
    Log {
        /// The log file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The program could not be started.
    #[error("cannot start {}", program.display())]
    Program {
        /// The program.
        program: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A reader thread could not be started.
    #[error("cannot start a log reader thread")]
    Reader(#[source] std::io::Error),
}

/// How a wait for a watched line ended without one.
#[derive(Debug, thiserror::Error)]
pub enum WaitEnd {
    /// The deadline passed.
    #[error("no such line within the time allowed")]
    TimedOut,
    /// The child ended (and its output was read to the end) without printing one.
    #[error("the child ended ({}) without printing such a line", .0.status)]
    Ended(Ended),
    /// The cancel flag was set.
    #[error("interrupted")]
    Cancelled,
    /// No watch of that name.
    #[error("no watch named {0:?}")]
    NotWatched(String),
    /// Waiting for the child failed.
    #[error("cannot wait for the child")]
    Wait(#[source] std::io::Error),
}

/// How a child ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ended {
    /// Its exit status.
    pub status: ExitStatus,
    /// Whether it was killed by [`Process::finish`]'s deadline or [`Process::kill`].
    pub killed: bool,
}

/// A running (or ended) child. Killed and reaped when dropped, if still running.
#[derive(Debug)]
pub struct Process {
    spec: Spec,
    child: Child,
    stdin: Option<ChildStdin>,
    shared: Arc<Shared>,
    readers: Vec<JoinHandle<()>>,
    ended: Option<Ended>,
}

impl Process {
    /// Starts `spec`.
    pub fn spawn(spec: Spec) -> Result<Process, SpawnError> {
        let log = match &spec.log_file {
            Some(path) => Some(Arc::new(Mutex::new(File::create(path).map_err(
                |source| SpawnError::Log {
                    path: path.clone(),
                    source,
                },
            )?))),
            None => None,
        };
        let mut cmd = Command::new(&spec.program);
        cmd.args(&spec.args)
            .stdin(if spec.stdin_pipe {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if let Some(dir) = &spec.cwd {
            cmd.current_dir(dir);
        }
        for (k, v) in &spec.env {
            cmd.env(k, v);
        }
        if spec.isolate {
            os::isolate(&mut cmd);
        }
        let mut child = cmd.spawn().map_err(|source| SpawnError::Program {
            program: spec.program.clone(),
            source,
        })?;
        let shared = Arc::new(Shared::new(&spec));
        let mut readers = Vec::with_capacity(2);
        let pipes: [(Stream, Option<Box<dyn Read + Send>>); 2] = [
            (
                Stream::Stdout,
                child
                    .stdout
                    .take()
                    .map(|p| Box::new(p) as Box<dyn Read + Send>),
            ),
            (
                Stream::Stderr,
                child
                    .stderr
                    .take()
                    .map(|p| Box::new(p) as Box<dyn Read + Send>),
            ),
        ];
        for (stream, pipe) in pipes {
            let Some(pipe) = pipe else { continue };
            let (shared, log, spec) = (Arc::clone(&shared), log.clone(), spec.clone());
            let reader = std::thread::Builder::new()
                .name(format!("{}-{stream:?}", spec.name))
                .spawn(move || read_lines(pipe, stream, &spec, log.as_deref(), &shared));
            match reader {
                Ok(r) => readers.push(r),
                Err(e) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(SpawnError::Reader(e));
                }
            }
        }
        Ok(Process {
            stdin: child.stdin.take(),
            spec,
            child,
            shared,
            readers,
            ended: None,
        })
    }

    /// The short name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// What it was started with.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The log file, if any.
    pub fn log_path(&self) -> Option<&Path> {
        self.spec.log_file.as_deref()
    }

    /// The stdin pipe, once (when spawned with a stdin pipe).
    pub fn take_stdin(&mut self) -> Option<ChildStdin> {
        self.stdin.take()
    }

    /// Writes `line` and a newline to the stdin pipe, and flushes it.
    pub fn send_line(&mut self, line: &str) -> std::io::Result<()> {
        let stdin = self.stdin.as_mut().ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotConnected, "no stdin pipe")
        })?;
        writeln!(stdin, "{line}")?;
        stdin.flush()
    }

    /// The lines of `stream` kept so far.
    pub fn lines(&self, stream: Stream) -> Vec<String> {
        self.shared
            .lock()
            .stream(stream)
            .lines
            .iter()
            .cloned()
            .collect()
    }

    /// The line watch `key` keeps, if it has seen one.
    pub fn watched(&self, key: &str) -> Option<String> {
        let k = self.watch_index(key)?;
        self.shared.lock().watched[k].clone()
    }

    fn watch_index(&self, key: &str) -> Option<usize> {
        self.spec.watches.iter().position(|w| w.key == key)
    }

    /// The first kept line of `stream` that `pred` accepts, waiting up to `within` for it;
    /// `None` at the deadline or once the stream has ended without one.
    pub fn wait_for(
        &self,
        stream: Stream,
        within: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> Option<String> {
        let deadline = Instant::now() + within;
        let mut seen = self.shared.lock();
        loop {
            let kept = seen.stream(stream);
            if let Some(l) = kept.lines.iter().find(|l| pred(l)) {
                return Some(l.clone());
            }
            if kept.closed || Instant::now() >= deadline {
                return None;
            }
            seen = self.shared.wait_until(seen, deadline);
        }
    }

    /// Waits up to `within` for watch `key` to see a line and returns it; fails when the time
    /// passes, when the child ends without one (its last output read first), or as soon as
    /// `cancel` is set.
    pub fn wait_watched(
        &mut self,
        key: &str,
        within: Duration,
        cancel: &AtomicBool,
    ) -> Result<String, WaitEnd> {
        let k = self
            .watch_index(key)
            .ok_or_else(|| WaitEnd::NotWatched(key.to_owned()))?;
        let deadline = Instant::now() + within;
        loop {
            if cancel.load(Ordering::Relaxed) {
                return Err(WaitEnd::Cancelled);
            }
            {
                let seen = self.shared.lock();
                if let Some(line) = &seen.watched[k] {
                    return Ok(line.clone());
                }
            }
            let ended = self.poll_exit().map_err(WaitEnd::Wait)?;
            let now = Instant::now();
            if ended.is_some() || now >= deadline {
                // Let the readers drain what the child wrote last.
                self.join_readers(Duration::from_secs(1));
                if let Some(line) = self.shared.lock().watched[k].clone() {
                    return Ok(line);
                }
                return Err(ended.map_or(WaitEnd::TimedOut, WaitEnd::Ended));
            }
            let seen = self.shared.lock();
            if seen.watched[k].is_none() {
                let step = deadline.min(now + Duration::from_millis(50));
                drop(self.shared.wait_until(seen, step));
            }
        }
    }

    /// How the child ended, if it has (reaps it).
    pub fn poll_exit(&mut self) -> std::io::Result<Option<Ended>> {
        if self.ended.is_none() {
            if let Some(status) = self.child.try_wait()? {
                self.ended = Some(Ended {
                    status,
                    killed: false,
                });
            }
        }
        Ok(self.ended)
    }

    /// Asks the child to stop (SIGINT), as Ctrl-C would. No-op once it has ended.
    pub fn interrupt(&mut self) -> std::io::Result<()> {
        if self.poll_exit()?.is_none() {
            os::send_interrupt(&self.child);
        }
        Ok(())
    }

    /// Waits up to `within` for the child to end; `None` if it has not (it keeps running).
    /// Once it has ended, the reader threads are given up to 2 s to read its last output.
    pub fn wait(&mut self, within: Duration) -> std::io::Result<Option<Ended>> {
        let deadline = Instant::now() + within;
        loop {
            if let Some(e) = self.poll_exit()? {
                self.join_readers(Duration::from_secs(2));
                return Ok(Some(e));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits up to `within` for the child to end (after [`interrupt`](Self::interrupt),
    /// say), then kills it; returns how it ended. The reader threads are joined (bounded).
    pub fn finish(&mut self, within: Duration) -> std::io::Result<Ended> {
        let ended = match self.wait(within)? {
            Some(e) => e,
            None => self.kill()?,
        };
        // Closing our end of its stdin (if any) changes nothing now; drop it anyway.
        self.stdin = None;
        self.join_readers(Duration::from_secs(2));
        Ok(ended)
    }

    /// Kills the child now (SIGKILL: no orderly shutdown) and reaps it; how it ended (not
    /// `killed` if it had ended already).
    pub fn kill(&mut self) -> std::io::Result<Ended> {
        if let Some(e) = self.poll_exit()? {
            return Ok(e);
        }
        // The child may have ended just now, which is fine.
        let _ = self.child.kill();
        let status = self.child.wait()?;
        let e = Ended {
            status,
            killed: true,
        };
        self.ended = Some(e);
        Ok(e)
    }

    /// Waits (bounded) until both reader threads have seen the end of their pipe.
    fn join_readers(&mut self, within: Duration) {
        let deadline = Instant::now() + within;
        let mut seen = self.shared.lock();
        while !seen.all_closed() {
            if Instant::now() >= deadline {
                // A grandchild holding the pipe open; the threads end with it.
                return;
            }
            seen = self.shared.wait_until(seen, deadline);
        }
        drop(seen);
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}

impl Drop for Process {
    /// A child still running when its owner unwinds is killed, never left behind.
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
