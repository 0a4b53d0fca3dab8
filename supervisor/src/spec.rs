//! What to start: the [`Spec`] of a child, what of its output to keep ([`Keep`]) and which of
//! its lines to watch for ([`Watch`]).

use std::fmt;
use std::path::PathBuf;
use std::sync::Arc;

/// One of the child's output streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Standard output.
    Stdout,
    /// Standard error.
    Stderr,
}

/// How many lines of a stream are kept in memory (the log file, if any, holds all of them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    /// Every line.
    All,
    /// The first `n` lines.
    First(usize),
    /// The last `n` lines.
    Last(usize),
}

/// Which of the lines a [`Watch`] accepts it keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchKind {
    /// The first (later ones are ignored).
    First,
    /// The last so far.
    Last,
}

/// A line to watch for, on either stream (or only stderr): the first or last line its
/// predicate accepts is kept, whatever [`Keep`] drops.
#[derive(Clone)]
pub struct Watch {
    /// The name [`Process::watched`](crate::Process::watched) and
    /// [`Process::wait_watched`](crate::Process::wait_watched) know it by.
    pub key: String,
    /// First or last.
    pub kind: WatchKind,
    /// Only lines of this stream, or of both (`None`).
    pub stream: Option<Stream>,
    /// Whether a line counts.
    pub accepts: Arc<dyn Fn(&str) -> bool + Send + Sync>,
}

impl fmt::Debug for Watch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Watch")
            .field("key", &self.key)
            .field("kind", &self.kind)
            .field("stream", &self.stream)
            .finish_non_exhaustive()
    }
}

/// What to start, built with [`Spec::new`] and the methods that follow it.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Short name, for messages (and the log's default file name).
    pub name: String,
    /// The program.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<String>,
    /// Its working directory (`None`: the caller's).
    pub cwd: Option<PathBuf>,
    /// Environment variables set for it (on top of the caller's).
    pub env: Vec<(String, String)>,
    /// A stdin pipe ([`Process::take_stdin`](crate::Process::take_stdin),
    /// [`Process::send_line`](crate::Process::send_line)); otherwise /dev/null.
    pub stdin_pipe: bool,
    /// Every line of both streams is appended to this file, if any.
    pub log_file: Option<PathBuf>,
    /// Stdout lines kept.
    pub keep_stdout: Keep,
    /// Stderr lines kept.
    pub keep_stderr: Keep,
    /// Lines watched for.
    pub watches: Vec<Watch>,
    /// A process group of its own (a Ctrl-C on the terminal then reaches the caller alone)
    /// and, on Linux, SIGTERM should the caller die without stopping it
    /// (`PR_SET_PDEATHSIG`: such a child must be spawned from the thread that outlives it).
    pub isolate: bool,
}

impl Spec {
    /// `program` named `name`, no arguments, stdin /dev/null, every line kept, no log file,
    /// nothing watched, not isolated.
    pub fn new(name: impl Into<String>, program: impl Into<PathBuf>) -> Spec {
        Spec {
            name: name.into(),
            program: program.into(),
            args: Vec::new(),
            cwd: None,
            env: Vec::new(),
            stdin_pipe: false,
            log_file: None,
            keep_stdout: Keep::All,
            keep_stderr: Keep::All,
            watches: Vec::new(),
            isolate: false,
        }
    }

    /// With these arguments (after any given before).
    pub fn args<I, S>(mut self, args: I) -> Spec
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.args.extend(args.into_iter().map(Into::into));
        self
    }

    /// Run in `dir`.
    pub fn cwd(mut self, dir: impl Into<PathBuf>) -> Spec {
        self.cwd = Some(dir.into());
        self
    }

    /// With the environment variable `key=value`.
    pub fn env(mut self, key: impl Into<String>, value: impl Into<String>) -> Spec {
        self.env.push((key.into(), value.into()));
        self
    }

    /// With a stdin pipe (`true`) or /dev/null.
    pub fn stdin_pipe(mut self, pipe: bool) -> Spec {
        self.stdin_pipe = pipe;
        self
    }

    /// Both streams appended, line by line, to `path` (created, or truncated).
    pub fn log_file(mut self, path: impl Into<PathBuf>) -> Spec {
        self.log_file = Some(path.into());
        self
    }

    /// Keep `stdout` and `stderr` lines of each stream in memory.
    pub fn keep(mut self, stdout: Keep, stderr: Keep) -> Spec {
        self.keep_stdout = stdout;
        self.keep_stderr = stderr;
        self
    }

    /// Watch for the first or last line (of `stream`, or of both) that `accepts`, as `key`.
    pub fn watch(
        mut self,
        key: impl Into<String>,
        kind: WatchKind,
        stream: Option<Stream>,
        accepts: impl Fn(&str) -> bool + Send + Sync + 'static,
    ) -> Spec {
        self.watches.push(Watch {
            key: key.into(),
            kind,
            stream,
            accepts: Arc::new(accepts),
        });
        self
    }

    /// A process group of its own and, on Linux, death with the caller ([`Spec::isolate`]).
    pub fn isolated(mut self) -> Spec {
        self.isolate = true;
        self
    }
}
