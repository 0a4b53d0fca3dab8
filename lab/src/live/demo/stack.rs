//! The live stack as one piece: slave-station, the netem relay and master-station started as
//! child processes on loopback with free ports, waited for until each is ready, and stopped
//! cleanly — used by `teleop-lab demo`, by `teleop-lab sweep --live` (one stack per trial)
//! and by any other command that needs the real processes (a soak run).
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! use teleop_lab::live::demo::binaries::Binaries;
//! use teleop_lab::live::demo::stack::{stop_flag, Stack, StackOptions};
//! let stop = stop_flag()?; // SIGINT and SIGTERM set it
//! let out = std::path::PathBuf::from("runs/x");
//! let certs = teleop_lab::live::demo::stack::certificates(None, &out)?;
//! let mut stack = Stack::new(Binaries::find_or_build()?, StackOptions::new(out, certs));
//! stack.start(&stop)?; // all three up, the master connected through the relay
//! // … watch `stack.poll_exit()`, read `stack.endpoints()` …
//! let ends = stack.stop()?; // master first, then the relay and the slave
//! # let _ = ends; Ok(()) }
//! ```
//!
//! The order: the slave on `--listen 127.0.0.1:0` until it prints `listening on ADDR`; the
//! relay on `--listen 127.0.0.1:0 --forward SLAVE` until it logs `netem relay started
//! listen=ADDR`; the master `--connect RELAY` until it logs `connected to the slave`. With
//! [`StackOptions::http`] each child also gets `--http 127.0.0.1:PORT --api-token-file
//! DIR/api-token` (PORT 0 for the slave and the relay; for the master a port found free
//! first) and must log `http api listening on ADDR` within the ready timeout. The slave and
//! the relay get `--http-allow-origin` with the master's origin, the master with theirs: the
//! dashboard the master serves calls their APIs, which refuse other pages. Without
//! [`StackOptions::http`] each child gets `--http off`, so that no child takes the default
//! ports 7080–7082.
//! A child whose `--help` lists no `--http` (a build from before the HTTP API) is started
//! without the flags, and [`Stack::http_notes`] says so.
//!
//! Seeds: one seed `S` stands for the same world as `teleop-lab run --seed S`. The lab derives
//! a seed per part ([`ChildSeeds`]); the master's operator gets the lab's operator seed and
//! the slave's force sensor the lab's sensor seed, so the simulated surgeon draws the same
//! strokes and the sensor the same noise. The stations take their seeds through a TOML
//! configuration, whose integers stop at 2⁶³ − 1: a derived seed above that is passed with
//! its top bit cleared (that part then differs from the lab's; [`ChildSeeds`] says which).
//! The relay gets `S` itself (its draws differ from the lab's model in any case; with no
//! jitter and no loss it draws nothing that matters).
//!
//! Dropping a [`Stack`] kills every child still running (SIGKILL; [`Stack::stop`] is the
//! clean way), so an error or a panic never leaves a process behind.

use super::binaries::Binaries;
use super::children::{ChildProcess, Ended, Spec};
use super::endpoints::{
    parse_listening, parse_netem_started, Endpoints, HttpEndpoints, MasterEndpoint, NetemEndpoint,
    SlaveEndpoint,
};
use super::summary::{ChildEnd, Recordings, Settings};
use crate::trial::network_path;
use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, Command};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_link::{keygen_with, KeygenOptions};
use teleop_netem::PathConfig;
use teleop_netem_relay::cli::{path_config_args, Impairment};

/// How long a child may take to become ready (and to log its HTTP address).
pub const READY_WITHIN: Duration = Duration::from_secs(30);
/// How long a child may take to exit after SIGINT before it is killed.
pub const STOP_WITHIN: Duration = Duration::from_secs(5);
/// The files of a certificate folder.
pub const CERT_FILES: [&str; 5] = [
    "ca.pem",
    "master.pem",
    "master.key",
    "slave.pem",
    "slave.key",
];
/// The line (tracing info, stderr) each child logs once its HTTP server is bound.
pub const HTTP_MARKER: &str = "http api listening on ";
/// The token file inside the output folder.
pub const TOKEN_FILE: &str = "api-token";

/// The per-part seeds of one trial seed, as the virtual-time lab derives them
/// (`teleop_netem::derive_seed(seed, k)`), within the stations' limit of 2⁶³ − 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChildSeeds {
    /// The master's simulated operator (`master-station --seed`): the lab's `derive_seed(S, 10)`.
    pub operator: u64,
    /// The slave's force-sensor noise (`slave-station --seed`): the lab's `derive_seed(S, 5)`.
    pub sensor: u64,
    /// The relay's draws (`netem --seed`): `S` itself.
    pub relay: u64,
    /// Whether `operator` is exactly the lab's (false: its top bit had to be cleared).
    pub operator_is_labs: bool,
    /// Whether `sensor` is exactly the lab's.
    pub sensor_is_labs: bool,
}

impl ChildSeeds {
    /// The largest seed the stations accept (a TOML integer).
    pub const MAX: u64 = i64::MAX as u64;

    /// The seeds of trial seed `seed`.
    pub fn of(seed: u64) -> ChildSeeds {
        let operator = teleop_netem::derive_seed(seed, 10);
        let sensor = teleop_netem::derive_seed(seed, 5);
        ChildSeeds {
            operator: operator & Self::MAX,
            sensor: sensor & Self::MAX,
            relay: seed & Self::MAX,
            operator_is_labs: operator <= Self::MAX,
            sensor_is_labs: sensor <= Self::MAX,
        }
    }

    /// What differs from the lab's seeds, if anything ("" when nothing).
    pub fn difference(&self) -> String {
        let parts: Vec<&str> = [
            (!self.operator_is_labs).then_some("the operator"),
            (!self.sensor_is_labs).then_some("the force sensor"),
        ]
        .into_iter()
        .flatten()
        .collect();
        if parts.is_empty() {
            String::new()
        } else {
            format!(
                "the lab's seed for {} is above 2^63 - 1, which the stations' TOML \
                 configuration cannot hold: its top bit was cleared, so that part differs from \
                 `teleop-lab run`'s",
                parts.join(" and ")
            )
        }
    }
}

/// What to start.
#[derive(Debug, Clone, PartialEq)]
pub struct StackOptions {
    /// Feedback mode of both stations (direct, spring, kv, hc, wave, auto).
    pub mode: String,
    /// The slave's environment: a preset or a FILE.toml.
    pub env: String,
    /// The master's operator: palpation or sine.
    pub operator: String,
    /// The relay's one-way delay in each direction, ms.
    pub delay_ms: f64,
    /// The relay's jitter σ in each direction, ms.
    pub jitter_ms: f64,
    /// The relay's loss probability in each direction.
    pub loss: f64,
    /// The relay's options over the above (`--down-delay-ms`, `--up-loss`, `--gemodel`, …);
    /// see [`StackOptions::path`].
    pub impairment: Impairment,
    /// The HTTP ports: the master's (and the dashboard's) at this port, the slave's at the
    /// next, the relay's at the one after (None: free ports).
    pub http_port_base: Option<u16>,
    /// The trial seed ([`ChildSeeds`]).
    pub seed: u64,
    /// Where the logs, the recordings, endpoints.json and the token go (must exist).
    pub out: PathBuf,
    /// The certificate folder (see [`certificates`]).
    pub certs: PathBuf,
    /// Ask both stations to record MCAP into `out` (when they support `--record`).
    pub record: bool,
    /// Serve the HTTP API on free ports with a fresh token (else `--http off`).
    pub http: bool,
    /// Give the master a stdin pipe ([`Stack::take_master_stdin`]) for console commands.
    pub console: bool,
    /// The relay's `--stats-every-s` (None: no counter lines).
    pub netem_stats_every_s: Option<f64>,
    /// How long each child may take to be ready.
    pub ready_within: Duration,
}

impl StackOptions {
    /// hc on foam at 300 ms, the palpating operator, seed 1, recording, with HTTP.
    pub fn new(out: PathBuf, certs: PathBuf) -> StackOptions {
        StackOptions {
            mode: "hc".into(),
            env: "foam".into(),
            operator: "palpation".into(),
            delay_ms: 300.0,
            jitter_ms: 0.0,
            loss: 0.0,
            impairment: Impairment::default(),
            http_port_base: None,
            seed: 1,
            out,
            certs,
            record: true,
            http: true,
            console: false,
            netem_stats_every_s: Some(5.0),
            ready_within: READY_WITHIN,
        }
    }

    /// What the relay does to each direction ([`network_path`]).
    pub fn path(&self) -> PathConfig {
        network_path(self.delay_ms, self.jitter_ms, self.loss, &self.impairment)
    }

    /// The HTTP port of the `k`-th child (0 master, 1 slave, 2 relay) with a port base.
    fn http_port(&self, k: u16) -> Option<u16> {
        self.http_port_base.map(|base| base.saturating_add(k))
    }

    /// The settings as the summary records them.
    pub fn settings(&self) -> Settings {
        Settings {
            mode: self.mode.clone(),
            delay_ms: self.delay_ms,
            jitter_ms: self.jitter_ms,
            loss: self.loss,
            netem_options: self.impairment.to_args(),
            seed: self.seed,
            env: self.env.clone(),
            operator: self.operator.clone(),
        }
    }
}

/// The HTTP addresses the children logged (None: not served, see [`Stack::http_notes`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HttpAddrs {
    /// master-station's API and dashboard.
    pub master: Option<SocketAddr>,
    /// slave-station's API.
    pub slave: Option<SocketAddr>,
    /// The relay's API.
    pub netem: Option<SocketAddr>,
}

/// A child that ended while the stack was meant to run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChildExit {
    /// `slave`, `netem` or `master`.
    pub name: &'static str,
    /// How it ended.
    pub ended: Ended,
    /// Its log.
    pub log: PathBuf,
    /// Its last stderr lines, indented.
    pub tail: String,
}

/// The three children (as far as started) and what they told us.
#[derive(Debug)]
pub struct Stack {
    opts: StackOptions,
    bins: Binaries,
    // Dropped in this order: the master first.
    master: Option<ChildProcess>,
    netem: Option<ChildProcess>,
    slave: Option<ChildProcess>,
    slave_addr: Option<SocketAddr>,
    netem_addr: Option<SocketAddr>,
    http: HttpAddrs,
    token: Option<String>,
    http_notes: Vec<String>,
    records: Recordings,
    ready_at: Option<Instant>,
    stopped: bool,
}

impl Stack {
    /// A stack not started yet.
    pub fn new(bins: Binaries, opts: StackOptions) -> Stack {
        Stack {
            opts,
            bins,
            master: None,
            netem: None,
            slave: None,
            slave_addr: None,
            netem_addr: None,
            http: HttpAddrs::default(),
            token: None,
            http_notes: Vec::new(),
            records: Recordings {
                slave: None,
                master: None,
            },
            ready_at: None,
            stopped: false,
        }
    }

    /// The options it was made with.
    pub fn options(&self) -> &StackOptions {
        &self.opts
    }

    /// Starts the three children in turn, each once the one before is ready (module docs).
    /// On an error (or `stop` set) the children started so far keep running until
    /// [`Stack::stop`] or the drop.
    pub fn start(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        let o = self.opts.clone();
        let seeds = ChildSeeds::of(o.seed);
        let certs = o.certs.display().to_string();
        // The master's HTTP port is chosen first, so that the slave and the relay can be told
        // the origin of the dashboard it serves (their APIs refuse other pages' origins).
        let master_port = if o.http {
            self.token = Some(write_token(&o.out.join(TOKEN_FILE))?);
            Some(match o.http_port(0) {
                Some(port) => port,
                None => free_loopback_port()?,
            })
        } else {
            None
        };
        let master_origin: Vec<String> = master_port
            .map(|p| format!("http://127.0.0.1:{p}"))
            .into_iter()
            .collect();
        let slave_http = self.http_args(
            &self.bins.slave.clone(),
            "slave-station",
            o.http_port(1),
            &master_origin,
        );

        let mut slave_args = strings(&[
            "--listen",
            "127.0.0.1:0",
            "--certs",
            &certs,
            "--mode",
            &o.mode,
            "--env",
            &o.env,
            "--seed",
            &seeds.sensor.to_string(),
        ]);
        if o.record && supports(&self.bins.slave, "--record") {
            let path = o.out.join("slave.mcap");
            slave_args.extend(["--record".to_owned(), path.display().to_string()]);
            self.records.slave = Some(path);
        }
        slave_args.extend(slave_http.iter().cloned());
        let slave = self.slave.insert(ChildProcess::spawn(
            Spec {
                name: "slave",
                program: self.bins.slave.clone(),
                args: slave_args,
                ready_marker: "listening on ",
                status_marker: ": status ",
                stdin_pipe: false,
                watch: &[HTTP_MARKER],
            },
            &o.out,
        )?);
        let line = slave.wait_ready(o.ready_within, stop)?;
        let slave_addr = parse_listening(&line)
            .with_context(|| format!("slave-station printed {line:?}, not `listening on ADDR`"))?;
        self.slave_addr = Some(slave_addr);
        if o.http && !slave_http.is_empty() {
            self.http.slave = Some(wait_http(slave, o.ready_within, stop)?);
        }

        let netem_http = self.http_args(
            &self.bins.netem.clone(),
            "netem",
            o.http_port(2),
            &master_origin,
        );
        let mut netem_args = strings(&[
            "--listen",
            "127.0.0.1:0",
            "--forward",
            &slave_addr.to_string(),
            "--seed",
            &seeds.relay.to_string(),
        ]);
        // Each direction's impairment as its own options: the relay checks them as any.
        netem_args.extend(path_config_args(&o.path()));
        if let Some(every) = o.netem_stats_every_s {
            netem_args.extend(["--stats-every-s".to_owned(), every.to_string()]);
        }
        netem_args.extend(netem_http.iter().cloned());
        let netem = self.netem.insert(ChildProcess::spawn(
            Spec {
                name: "netem",
                program: self.bins.netem.clone(),
                args: netem_args,
                ready_marker: "netem relay started",
                status_marker: "netem: ",
                stdin_pipe: false,
                watch: &[HTTP_MARKER],
            },
            &o.out,
        )?);
        let line = netem.wait_ready(o.ready_within, stop)?;
        let netem_addr = parse_netem_started(&line)
            .with_context(|| format!("netem logged {line:?}, without listen=ADDR"))?;
        self.netem_addr = Some(netem_addr);
        if o.http && !netem_http.is_empty() {
            self.http.netem = Some(wait_http(netem, o.ready_within, stop)?);
        }

        // The master's dashboard calls the slave's and the relay's APIs: it may send them the
        // token.
        let peers: Vec<String> = [self.http.slave, self.http.netem]
            .into_iter()
            .flatten()
            .map(|a| format!("http://{a}"))
            .collect();
        let master_http = self.http_args(
            &self.bins.master.clone(),
            "master-station",
            master_port,
            &peers,
        );
        let mut master_args = strings(&[
            "--connect",
            &netem_addr.to_string(),
            "--certs",
            &certs,
            "--mode",
            &o.mode,
            "--operator",
            &o.operator,
            "--seed",
            &seeds.operator.to_string(),
        ]);
        if o.record && supports(&self.bins.master, "--record") {
            let path = o.out.join("master.mcap");
            master_args.extend(["--record".to_owned(), path.display().to_string()]);
            self.records.master = Some(path);
        }
        master_args.extend(master_http.iter().cloned());
        let master = self.master.insert(ChildProcess::spawn(
            Spec {
                name: "master",
                program: self.bins.master.clone(),
                args: master_args,
                ready_marker: "connected to the slave",
                status_marker: ": status ",
                stdin_pipe: o.console,
                watch: &[HTTP_MARKER],
            },
            &o.out,
        )?);
        master.wait_ready(o.ready_within, stop)?;
        if o.http && !master_http.is_empty() {
            self.http.master = Some(wait_http(master, o.ready_within, stop)?);
        }
        self.ready_at = Some(Instant::now());
        Ok(())
    }

    /// The `--http …` arguments for `program`: the address (`port`, else a free one) and the
    /// token file, with an `--http-allow-origin` for each of `origins` (when the program has
    /// that flag), or `off`; nothing (with a note) when the program has no `--http`.
    fn http_args(
        &mut self,
        program: &Path,
        name: &str,
        port: Option<u16>,
        origins: &[String],
    ) -> Vec<String> {
        if !supports(program, "--http") {
            if self.opts.http {
                self.http_notes.push(format!(
                    "{name} has no --http option (built before the HTTP API?): no HTTP endpoint for it"
                ));
            }
            return Vec::new();
        }
        if !self.opts.http {
            return strings(&["--http", "off"]);
        }
        let token = self.opts.out.join(TOKEN_FILE).display().to_string();
        let addr = format!("127.0.0.1:{}", port.unwrap_or(0));
        let mut args = strings(&["--http", &addr, "--api-token-file", &token]);
        if !origins.is_empty() && supports(program, "--http-allow-origin") {
            for origin in origins {
                args.extend(["--http-allow-origin".to_owned(), origin.clone()]);
            }
        }
        args
    }

    /// When all three were up (None before).
    pub fn ready_at(&self) -> Option<Instant> {
        self.ready_at
    }

    /// The slave's QUIC address, once it is up.
    pub fn slave_addr(&self) -> Option<SocketAddr> {
        self.slave_addr
    }

    /// The relay's address (the master connects to it), once it is up.
    pub fn netem_addr(&self) -> Option<SocketAddr> {
        self.netem_addr
    }

    /// The HTTP addresses the children logged.
    pub fn http(&self) -> HttpAddrs {
        self.http
    }

    /// The API token (with [`StackOptions::http`]).
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// Why a child has no HTTP endpoint, one line per child (empty when all have one).
    pub fn http_notes(&self) -> &[String] {
        &self.http_notes
    }

    /// The seeds given to the children.
    pub fn seeds(&self) -> ChildSeeds {
        ChildSeeds::of(self.opts.seed)
    }

    /// The dashboard URL: the master's `/` with the slave's and the relay's API in the query
    /// string and the token in the fragment (None without the master's HTTP address).
    pub fn dashboard_url(&self) -> Option<String> {
        let master = self.http.master?;
        let mut url = format!("http://{master}/");
        let mut sep = '?';
        for (key, addr) in [("slave", self.http.slave), ("netem", self.http.netem)] {
            if let Some(a) = addr {
                url.push_str(&format!("{sep}{key}=http://{a}"));
                sep = '&';
            }
        }
        if let Some(t) = &self.token {
            url.push_str(&format!("#token={t}"));
        }
        Some(url)
    }

    /// The recordings asked for (the files may not exist yet, or at all).
    pub fn recordings(&self) -> &Recordings {
        &self.records
    }

    /// The master's stdin pipe, once (with [`StackOptions::console`]).
    pub fn take_master_stdin(&mut self) -> Option<ChildStdin> {
        self.master.as_mut().and_then(ChildProcess::take_stdin)
    }

    /// The master's last status line.
    pub fn master_status(&self) -> Option<String> {
        self.master.as_ref().and_then(ChildProcess::last_status)
    }

    /// Whether the slave was started (the first child).
    pub fn any_started(&self) -> bool {
        self.slave.is_some()
    }

    /// The first child found to have ended, if any.
    pub fn poll_exit(&mut self) -> anyhow::Result<Option<ChildExit>> {
        for c in [&mut self.slave, &mut self.netem, &mut self.master]
            .into_iter()
            .flatten()
        {
            if let Some(ended) = c.poll_exit()? {
                return Ok(Some(ChildExit {
                    name: c.name(),
                    ended,
                    log: c.log_path().to_path_buf(),
                    tail: c.tail(),
                }));
            }
        }
        Ok(None)
    }

    /// endpoints.json's contents (an error until all three are up).
    pub fn endpoints(&self) -> anyhow::Result<Endpoints> {
        let (Some(slave), Some(netem), Some(master)) = (&self.slave, &self.netem, &self.master)
        else {
            bail!("endpoints.json needs all three children");
        };
        let (Some(slave_addr), Some(netem_addr)) = (self.slave_addr, self.netem_addr) else {
            bail!("endpoints.json needs the slave's and the relay's addresses");
        };
        let url = |a: Option<SocketAddr>| a.map(|a| format!("http://{a}"));
        Ok(Endpoints {
            slave: SlaveEndpoint {
                addr: slave_addr,
                port: slave_addr.port(),
                pid: slave.pid(),
                log: slave.log_path().to_path_buf(),
                record: self.records.slave.clone(),
            },
            netem: NetemEndpoint {
                addr: netem_addr,
                port: netem_addr.port(),
                pid: netem.pid(),
                log: netem.log_path().to_path_buf(),
                forward: slave_addr,
            },
            master: MasterEndpoint {
                connect: netem_addr,
                pid: master.pid(),
                log: master.log_path().to_path_buf(),
                record: self.records.master.clone(),
            },
            certs: self.opts.certs.clone(),
            demo_pid: std::process::id(),
            http: HttpEndpoints {
                master_http: url(self.http.master),
                slave_http: url(self.http.slave),
                netem_http: url(self.http.netem),
                dashboard: self.dashboard_url(),
                token: self.token.clone(),
                token_file: self.token.as_ref().map(|_| self.opts.out.join(TOKEN_FILE)),
            },
        })
    }

    /// The relay's final counters (the JSON it prints on stdout when it stops), after
    /// [`Stack::stop`].
    pub fn netem_counters(&self) -> Option<serde_json::Value> {
        self.netem
            .as_ref()
            .and_then(|n| super::summary::netem_counters(&n.stdout_lines()))
    }

    /// Stops every child: SIGINT to the master and up to [`STOP_WITHIN`] for it to exit, then
    /// the same for the relay and the slave together; a child past its deadline is killed.
    /// Returns how each ended, by name. A second call returns the same ends.
    pub fn stop(&mut self) -> anyhow::Result<BTreeMap<String, ChildEnd>> {
        self.stopped = true;
        let mut results = Vec::with_capacity(3);
        if let Some(m) = &mut self.master {
            let r = m.interrupt().and_then(|()| m.finish(STOP_WITHIN));
            results.push((m.name(), m.pid(), m.log_path().to_path_buf(), r));
        }
        let mut asked = Vec::with_capacity(2);
        for c in [&mut self.netem, &mut self.slave].into_iter().flatten() {
            asked.push(c.interrupt());
        }
        for (c, asked) in [&mut self.netem, &mut self.slave]
            .into_iter()
            .flatten()
            .zip(asked)
        {
            // A failed SIGINT still ends in a kill at the deadline.
            let r = c.finish(STOP_WITHIN).and_then(|e| asked.map(|()| e));
            results.push((c.name(), c.pid(), c.log_path().to_path_buf(), r));
        }
        let mut ends = BTreeMap::new();
        let mut errors = Vec::new();
        for (name, pid, log, r) in results {
            match r {
                Ok(e) => {
                    ends.insert(
                        name.to_owned(),
                        ChildEnd {
                            pid,
                            status: e.status,
                            killed: e.killed,
                            log,
                        },
                    );
                }
                Err(e) => errors.push(format!("{name}: {e:#}")),
            }
        }
        if !errors.is_empty() {
            bail!("cannot stop the children: {}", errors.join("; "));
        }
        Ok(ends)
    }
}

impl Drop for Stack {
    /// Kills whatever still runs, the master first (each child's own drop kills it).
    fn drop(&mut self) {
        drop(self.master.take());
        drop(self.netem.take());
        drop(self.slave.take());
    }
}

fn strings(items: &[&str]) -> Vec<String> {
    items.iter().map(|s| (*s).to_owned()).collect()
}

/// Reads `child`'s `http api listening on ADDR` (it was given `--http`); an error naming it
/// when the line does not come within `within`.
fn wait_http(
    child: &mut ChildProcess,
    within: Duration,
    stop: &AtomicBool,
) -> anyhow::Result<SocketAddr> {
    let Some(line) = child.wait_line(HTTP_MARKER, within, stop)? else {
        bail!(
            "{} was given --http but logged no `{HTTP_MARKER}ADDR` within {:.0} s; its log \
             {}:\n{}",
            child.name(),
            within.as_secs_f64(),
            child.log_path().display(),
            child.tail()
        );
    };
    parse_http_line(&line)
        .with_context(|| format!("{} logged {line:?}, without an ip:port", child.name()))
}

/// A loopback port free now (bound and released): the master's HTTP port, which the slave
/// and the relay must know before the master starts. Another program could take it in the
/// moment between; the master's start-up then fails naming the address.
fn free_loopback_port() -> anyhow::Result<u16> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0")
        .context("cannot find a free loopback port for the master's HTTP API")?;
    Ok(listener.local_addr()?.port())
}

/// Whether `program --help` lists `flag`.
pub fn supports(program: &Path, flag: &str) -> bool {
    Command::new(program).arg("--help").output().is_ok_and(|o| {
        String::from_utf8_lossy(&o.stdout)
            .split(|c: char| c.is_whitespace() || c == ',' || c == '=' || c == '[')
            .any(|w| w == flag)
    })
}

/// The address of `… http api listening on 127.0.0.1:PORT` (a tracing line, possibly with
/// fields after the address).
pub fn parse_http_line(line: &str) -> Option<SocketAddr> {
    let (_, rest) = line.split_once(HTTP_MARKER)?;
    rest.split_whitespace()
        .next()?
        .trim_matches('"')
        .parse()
        .ok()
}

/// 32 hex characters from the operating system's randomness (`/dev/urandom`).
pub fn fresh_token() -> anyhow::Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("cannot read /dev/urandom for the API token")?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Writes a fresh token to `path` (mode 0600, replacing an old one) and returns it.
pub fn write_token(path: &Path) -> anyhow::Result<String> {
    use std::io::Write;
    let token = fresh_token()?;
    let _ = std::fs::remove_file(path);
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut f = options
        .open(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    writeln!(f, "{token}").with_context(|| format!("cannot write {}", path.display()))?;
    Ok(token)
}

/// The certificate folder: `given` (made absolute) if any, else `out/certs` — kept when
/// complete, else made with keygen.
pub fn certificates(given: Option<&Path>, out: &Path) -> anyhow::Result<PathBuf> {
    if let Some(dir) = given {
        return Ok(std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf()));
    }
    let dir = out.join("certs");
    if CERT_FILES.iter().all(|f| dir.join(f).is_file()) {
        return Ok(dir);
    }
    let options = KeygenOptions {
        overwrite: true,
        ..KeygenOptions::default()
    };
    keygen_with(&dir, &options)
        .map_err(|e| anyhow::anyhow!("keygen into {}: {e}", dir.display()))?;
    eprintln!(
        "made a private CA and the station certificates in {}",
        dir.display()
    );
    Ok(dir)
}

/// The stop flag of a command that runs stacks: SIGINT and SIGTERM set it (the command then
/// stops its children itself); a second signal, with the flag already set, exits at once
/// with status 130 (on Linux the children then get SIGTERM from the kernel).
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The order matters: the conditional exit sees the flag as the first signal left it.
        signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }
    Ok(stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_the_labs_derivations_within_the_stations_limit() {
        // Seed 2: both derived seeds fit.
        let s = ChildSeeds::of(2);
        assert_eq!(s.operator, teleop_netem::derive_seed(2, 10));
        assert_eq!(s.sensor, teleop_netem::derive_seed(2, 5));
        assert_eq!(s.relay, 2);
        assert!(s.operator_is_labs && s.sensor_is_labs);
        assert_eq!(s.difference(), "");
        // Seed 1: the sensor's does not.
        let s = ChildSeeds::of(1);
        assert_eq!(s.operator, teleop_netem::derive_seed(1, 10));
        assert!(s.operator_is_labs && !s.sensor_is_labs);
        assert_eq!(s.sensor, teleop_netem::derive_seed(1, 5) - (1 << 63));
        assert!(
            s.difference().contains("the force sensor"),
            "{}",
            s.difference()
        );
        assert!(s.sensor <= ChildSeeds::MAX);
    }

    #[test]
    fn http_lines_give_addresses() {
        assert_eq!(
            parse_http_line(
                "2026-12-12T08:00:00.1Z  INFO teleop_api::server: http api listening on 127.0.0.1:41234"
            ),
            Some("127.0.0.1:41234".parse().unwrap())
        );
        assert_eq!(
            parse_http_line("INFO x: http api listening on 127.0.0.1:5 role=master"),
            Some("127.0.0.1:5".parse().unwrap())
        );
        assert_eq!(parse_http_line("http api listening on nowhere"), None);
        assert_eq!(parse_http_line("listening on 127.0.0.1:5"), None);
    }

    #[test]
    fn tokens_are_32_hex_chars_in_a_private_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(TOKEN_FILE);
        let a = write_token(&path).unwrap();
        assert_eq!(a.len(), 32);
        assert!(a.bytes().all(|b| b.is_ascii_hexdigit()), "{a}");
        assert_eq!(std::fs::read_to_string(&path).unwrap().trim(), a);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        let b = write_token(&path).unwrap();
        assert_ne!(a, b, "a fresh token each time");
    }

    #[test]
    fn the_dashboard_url_carries_both_apis_and_the_token_in_the_fragment() {
        let bins = Binaries {
            slave: "s".into(),
            master: "m".into(),
            netem: "n".into(),
        };
        let mut s = Stack::new(bins, StackOptions::new("o".into(), "c".into()));
        assert_eq!(s.dashboard_url(), None);
        s.http = HttpAddrs {
            master: Some("127.0.0.1:1".parse().unwrap()),
            slave: Some("127.0.0.1:2".parse().unwrap()),
            netem: Some("127.0.0.1:3".parse().unwrap()),
        };
        s.token = Some("ab".into());
        assert_eq!(
            s.dashboard_url().unwrap(),
            "http://127.0.0.1:1/?slave=http://127.0.0.1:2&netem=http://127.0.0.1:3#token=ab"
        );
        s.http.slave = None;
        assert_eq!(
            s.dashboard_url().unwrap(),
            "http://127.0.0.1:1/?netem=http://127.0.0.1:3#token=ab"
        );
    }

    #[test]
    fn help_flags_are_found_as_words() {
        let dir = tempfile::tempdir().unwrap();
        let prog = dir.path().join("prog");
        std::fs::write(
            &prog,
            "#!/bin/sh\necho '  --record <FILE>  record'\necho '  --http-x <A>'\n",
        )
        .unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&prog, std::fs::Permissions::from_mode(0o755)).unwrap();
            assert!(supports(&prog, "--record"));
            assert!(!supports(&prog, "--http"));
        }
    }
}
