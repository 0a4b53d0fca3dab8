//! # teleop-tests — end-to-end tests over the real binaries
//!
//! One job: tests in `tests/` that run the real programs (the two stations, the `netem`
//! relay, their HTTP APIs, the dashboard in headless Chromium, the lab's demo) as a user would,
//! and check what they print and write; `tests/architecture.rs` checks the workspace's rules
//! (pure crates, no module cycles). This library only holds helpers for finding and running those binaries:
//!
//! - [`binary`] builds a workspace binary (once per test process, a no-op when it is up to
//!   date) with the profile of the running test and returns its path — `CARGO_BIN_EXE_*`
//!   exists only for a package's own binaries, and cargo does not build a dependency's;
//! - [`Process`] runs one on `teleop_supervisor` (the lab's live runs use the same), collects
//!   its stdout and stderr line by line, waits for a line or an exit with a deadline, and
//!   kills the child when dropped, so a failing test leaves no process behind;
//! - [`start_slave`] and [`start_master`] start the stations the way most tests do (certificates
//!   in `certs`, no HTTP API unless asked), [`start_netem`] the relay in front of a slave, [`listening_addr`] and [`http_addr`] read the
//!   addresses they bound from their start-up lines;
//! - [`restart_slave_and_time_reconnect`] brings a slave back on its port and times the
//!   master's return;
//! - [`assert_slave_refused`] checks a slave's verdict on a master's certificate;
//! - [`log_field`] and [`log_time_s`] read a `key=value` field and the timestamp of a log line;
//! - [`udp_device_config`] and [`bridge_addr`] point a station at a test's own device over the
//!   UDP bridge (docs/BRIDGE.md) and read where the station's end is;
//! - [`interrupt`] sends a child SIGINT, the orderly stop.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus};
use std::sync::{Mutex, OnceLock};
use std::time::Duration;
use teleop_record::recorder::error_chain;
use teleop_supervisor::{Spec, Stream};

/// `target/<profile>/`, from the running test executable (`target/<profile>/deps/NAME-HASH`).
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its path");
    let deps = exe.parent().expect("the test lives in a directory");
    let dir = if deps.file_name().is_some_and(|n| n == "deps") {
        deps.parent().expect("deps has a parent")
    } else {
        deps
    };
    dir.to_path_buf()
}

/// The path of the workspace binary `name` (of package `package`), built first with the
/// profile of the running test. Panics with cargo's output if the build fails.
pub fn binary(package: &str, name: &str) -> PathBuf {
    static BUILT: OnceLock<Mutex<Vec<String>>> = OnceLock::new();
    let built = BUILT.get_or_init(|| Mutex::new(Vec::new()));
    let mut built = built.lock().unwrap_or_else(|p| p.into_inner());
    let dir = profile_dir();
    if !built.iter().any(|p| p == package) {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--quiet", "-p", package, "--bin", name]);
        match dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") | None => {}
            Some("release") => {
                cmd.arg("--release");
            }
            Some(profile) => {
                cmd.args(["--profile", profile]);
            }
        }
        if let Some(target) = dir.parent() {
            cmd.arg("--target-dir").arg(target);
        }
        let out = cmd.output().expect("cargo runs");
        assert!(
            out.status.success(),
            "cannot build {name}:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        built.push(package.to_owned());
    }
    let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(path.exists(), "{} was not built", path.display());
    path
}

/// A running program whose output is being collected (every line, by
/// [`teleop_supervisor::Process`]). Killed when dropped. Its methods panic, with the child's
/// stderr, where a test cannot go on.
#[derive(Debug)]
pub struct Process {
    inner: teleop_supervisor::Process,
}

impl Process {
    /// Starts `exe` with `args` in `cwd`, stdin from /dev/null, stdout and stderr collected.
    pub fn start(exe: &Path, args: &[&str], cwd: &Path) -> Process {
        Process::spawn(exe, args, cwd, false)
    }

    /// Like [`Process::start`], with `env` added to the child's environment.
    pub fn start_with_env(exe: &Path, args: &[&str], cwd: &Path, env: &[(&str, &str)]) -> Process {
        Process::spawn_with(exe, args, cwd, false, env)
    }

    /// Like [`Process::start`], with stdin a pipe that [`Process::send_line`] writes to.
    pub fn start_with_stdin(exe: &Path, args: &[&str], cwd: &Path) -> Process {
        Process::spawn(exe, args, cwd, true)
    }

    fn spawn(exe: &Path, args: &[&str], cwd: &Path, stdin: bool) -> Process {
        Process::spawn_with(exe, args, cwd, stdin, &[])
    }

    fn spawn_with(
        exe: &Path,
        args: &[&str],
        cwd: &Path,
        stdin: bool,
        env: &[(&str, &str)],
    ) -> Process {
        let name = exe
            .file_name()
            .map_or("?".into(), |n| n.to_string_lossy().into_owned());
        let spec = Spec::new(name, exe)
            .args(args.iter().copied())
            .cwd(cwd)
            .stdin_pipe(stdin)
            .env("RUST_LOG", "info");
        let spec = env.iter().fold(spec, |spec, (k, v)| spec.env(*k, *v));
        let inner = teleop_supervisor::Process::spawn(spec)
            .unwrap_or_else(|e| panic!("cannot start {}: {}", exe.display(), error_chain(&e)));
        Process { inner }
    }

    /// Writes `line` and a newline to the child's stdin (started with
    /// [`Process::start_with_stdin`]).
    pub fn send_line(&mut self, line: &str) {
        self.inner.send_line(line).expect("the child reads stdin");
    }

    /// The first stdout line matching `pred`, waiting up to `within`.
    pub fn stdout_line(&self, within: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        self.inner.wait_for(Stream::Stdout, within, pred)
    }

    /// The first stderr line matching `pred`, waiting up to `within`.
    pub fn stderr_line(&self, within: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        self.inner.wait_for(Stream::Stderr, within, pred)
    }

    /// Everything on stderr so far.
    pub fn stderr(&self) -> Vec<String> {
        self.inner.lines(Stream::Stderr)
    }

    /// Everything on stdout so far.
    pub fn stdout(&self) -> Vec<String> {
        self.inner.lines(Stream::Stdout)
    }

    /// Waits up to `within` for the exit; kills the child and panics (with its stderr) if it
    /// does not exit in time.
    pub fn wait(&mut self, within: Duration) -> ExitStatus {
        match self.inner.wait(within).expect("waitable") {
            Some(ended) => ended.status,
            None => {
                let _ = self.inner.kill();
                panic!(
                    "{} did not exit within {within:?}; stderr:\n{}",
                    self.inner.name(),
                    self.stderr().join("\n")
                );
            }
        }
    }

    /// The child's process id.
    pub fn id(&self) -> u32 {
        self.inner.pid()
    }

    /// Kills the child now (SIGKILL: no orderly shutdown) and reaps it.
    pub fn kill(&mut self) {
        let _ = self.inner.kill();
    }
}

/// Sends SIGINT to `p` (an orderly stop, as Ctrl-C); panics if `kill` fails.
pub fn interrupt(p: &Process) {
    let ok = Command::new("kill")
        .args(["-INT", &p.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(ok.success(), "kill -INT {}", p.id());
}

/// The `slave-station` binary, built first (see [`binary`]).
pub fn slave_exe() -> PathBuf {
    binary("slave-station", "slave-station")
}

/// The `master-station` binary, built first (see [`binary`]).
pub fn master_exe() -> PathBuf {
    binary("master-station", "master-station")
}

/// `base` followed by `--certs certs` and `--http off` (each unless `extra` names that option
/// itself), then `extra`. No HTTP API by default: tests run in parallel and the default ports
/// would collide.
fn station_args<'a>(base: [&'a str; 2], extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = base.to_vec();
    if !extra.contains(&"--certs") {
        args.extend_from_slice(&["--certs", "certs"]);
    }
    if !extra.contains(&"--http") {
        args.extend_from_slice(&["--http", "off"]);
    }
    args.extend_from_slice(extra);
    args
}

/// Starts `slave-station --listen LISTEN --certs certs --http off EXTRA` in `dir` (`--certs`
/// and `--http` left to `extra` when it names them) and waits up to `within` for its
/// `listening on ADDR` line; returns it with that address. Panics with its stderr if the line
/// does not come.
pub fn start_slave(
    dir: &Path,
    listen: &str,
    extra: &[&str],
    within: Duration,
) -> (Process, SocketAddr) {
    let slave = Process::start(
        &slave_exe(),
        &station_args(["--listen", listen], extra),
        dir,
    );
    let addr = listening_addr(&slave, within);
    (slave, addr)
}

/// The `netem` relay binary, built first (see [`binary`]).
pub fn netem_exe() -> PathBuf {
    binary("teleop-netem-relay", "netem")
}

/// Starts `netem --listen 127.0.0.1:0 --forward FORWARD EXTRA` in `dir` and waits up to
/// `within` for its `netem relay started` line; returns it with the address it listens on
/// (where a master connects). Panics with its stderr if the line does not come.
pub fn start_netem(
    dir: &Path,
    forward: SocketAddr,
    extra: &[&str],
    within: Duration,
) -> (Process, SocketAddr) {
    let forward = forward.to_string();
    let mut args = vec!["--listen", "127.0.0.1:0", "--forward", &forward];
    args.extend_from_slice(extra);
    let netem = Process::start(&netem_exe(), &args, dir);
    let started = netem
        .stderr_line(within, |l| l.contains("netem relay started"))
        .unwrap_or_else(|| panic!("no `netem relay started`:\n{}", netem.stderr().join("\n")));
    let listen = log_field(&started, "listen")
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no listen= address: {started}"));
    (netem, listen)
}

/// Starts `master-station --connect CONNECT --certs certs --http off EXTRA` in `dir`
/// (`--certs` and `--http` left to `extra` when it names them).
pub fn start_master(dir: &Path, connect: &str, extra: &[&str]) -> Process {
    Process::start(
        &master_exe(),
        &station_args(["--connect", connect], extra),
        dir,
    )
}

/// Like [`start_master`], with stdin a pipe that [`Process::send_line`] writes to (the
/// console).
pub fn start_master_with_stdin(dir: &Path, connect: &str, extra: &[&str]) -> Process {
    Process::start_with_stdin(
        &master_exe(),
        &station_args(["--connect", connect], extra),
        dir,
    )
}

/// Starts a new slave on `addr` (the old one gone) and waits up to `within` for `master`'s
/// session number `session`; returns the new slave and the ms from its `slave listening` line
/// to the master's `connected to the slave … session=N` line (both processes' timestamps).
/// Panics with the master's stderr if the session does not come.
pub fn restart_slave_and_time_reconnect(
    dir: &Path,
    addr: &str,
    master: &Process,
    session: &str,
    within: Duration,
) -> (Process, f64) {
    let (slave, _) = start_slave(dir, addr, &[], within);
    let back = slave
        .stderr_line(within, |l| l.contains("slave listening"))
        .expect("the new slave logs its socket");
    let reconnected = master
        .stderr_line(within, |l| {
            l.contains("connected to the slave") && log_field(l, "session") == Some(session)
        })
        .unwrap_or_else(|| panic!("no session {session}:\n{}", master.stderr().join("\n")));
    let ms = (log_time_s(&reconnected) - log_time_s(&back)) * 1000.0;
    (slave, ms)
}

/// The address of a slave's `listening on ADDR` stdout line, waiting up to `within`; panics
/// with its stderr if the line does not come.
pub fn listening_addr(slave: &Process, within: Duration) -> SocketAddr {
    let line = slave
        .stdout_line(within, |l| l.starts_with("listening on "))
        .unwrap_or_else(|| panic!("no `listening on`:\n{}", slave.stderr().join("\n")));
    line["listening on ".len()..]
        .parse()
        .unwrap_or_else(|e| panic!("{line}: {e}"))
}

/// The address of a program's `http api listening on ADDR` log line (its first word after
/// the phrase), waiting up to `within`; panics with its stderr if the line does not come.
pub fn http_addr(p: &Process, within: Duration) -> SocketAddr {
    const PHRASE: &str = "http api listening on ";
    let line = p
        .stderr_line(within, |l| l.contains(PHRASE))
        .unwrap_or_else(|| panic!("no `{PHRASE}`:\n{}", p.stderr().join("\n")));
    let at = line.find(PHRASE).expect("matched") + PHRASE.len();
    line[at..]
        .split_whitespace()
        .next()
        .unwrap_or_else(|| panic!("no address: {line}"))
        .parse()
        .unwrap_or_else(|e| panic!("{line}: {e}"))
}

/// Asserts that `slave` refused a master's certificate, saying why, and accepted no master:
/// waits up to `within` for a stderr line with `refused a master: ` that also contains
/// `reason`, and panics with its stderr if none comes.
pub fn assert_slave_refused(slave: &Process, reason: &str, within: Duration) {
    let refusal = slave.stderr_line(within, |l| {
        l.contains("refused a master: ") && l.contains(reason)
    });
    assert!(refusal.is_some(), "{}", slave.stderr().join("\n"));
    assert!(!slave
        .stderr()
        .iter()
        .any(|l| l.contains("accepted a master")));
}

/// The value of `key=` in a log line, if present.
pub fn log_field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

/// Seconds since midnight (UTC) of a log line's `2026-12-12T08:48:11.401577Z` timestamp,
/// plus 86 400 per day of the month, so that two lines of one test compare. Panics if the
/// line does not start with one.
pub fn log_time_s(line: &str) -> f64 {
    let t = line
        .get(..27)
        .unwrap_or_else(|| panic!("no timestamp: {line}"));
    let num = |r: std::ops::Range<usize>| -> f64 {
        t[r].parse()
            .unwrap_or_else(|e| panic!("bad timestamp {t}: {e}"))
    };
    num(8..10) * 86_400.0 + num(11..13) * 3_600.0 + num(14..16) * 60.0 + num(17..26)
}

/// Writes the file `name` in `dir`: `[devices] kind = "udp"` with the station's end of the
/// bridge on a free port, `peer` the test's device, the silence timeout `timeout_ms`, then
/// `extra` (more TOML, e.g. a `[station]` section). Returns `name`, for `--config`.
pub fn udp_device_config(
    dir: &Path,
    name: &str,
    peer: SocketAddr,
    timeout_ms: f64,
    extra: &str,
) -> String {
    let text = format!(
        "[devices]\nkind = \"udp\"\n\n[devices.udp]\nbind = \"127.0.0.1:0\"\npeer = \"{peer}\"\n\
         timeout_ms = {timeout_ms:?}\n\n{extra}"
    );
    std::fs::write(dir.join(name), text).expect("the test's directory is writable");
    name.to_owned()
}

/// The address of a station's end of the bridge, from its `device bridge open` line,
/// waiting up to `within`; panics with its stderr if the line does not come.
pub fn bridge_addr(p: &Process, within: Duration) -> SocketAddr {
    let line = p
        .stderr_line(within, |l| l.contains("device bridge open"))
        .unwrap_or_else(|| panic!("no bridge line:\n{}", p.stderr().join("\n")));
    log_field(&line, "bind")
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("no bind= address: {line}"))
}

/// Prometheus's `promtool` (Debian's `prometheus` package, which `.ci/run` installs), or
/// `None` (after saying why) when it is missing outside CI; with `CI` set a missing promtool
/// fails the test.
pub fn promtool() -> Option<PathBuf> {
    let found = on_path("promtool");
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "promtool missing: .ci/run must install it (apt-get install -y prometheus)"
        );
        eprintln!("skipped: promtool is not installed (apt-get install -y prometheus)");
    }
    found
}

/// The first file `name` in a folder of `$PATH`.
pub fn on_path(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    })
}
