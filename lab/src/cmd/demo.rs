//! `teleop-lab demo`: the live stack on this machine — slave-station, the netem relay and
//! master-station over loopback QUIC — until --duration-s or Ctrl-C, then a summary.
//!
//! The steps: check the arguments (bad ones exit 2, naming the value); find (or build) the
//! three programs; make certificates; start the slave on port 0 and wait for its
//! `listening on ADDR`; start the relay on port 0 in front of it and wait for `netem relay
//! started listen=ADDR`; start the master at the relay and wait for `connected to the
//! slave`; write endpoints.json; print progress every few seconds; stop every child in order;
//! write summary.json. Any failure after the first child started still stops them all and
//! still writes the summary. The parts live in [`crate::demo`].

use crate::demo::binaries::Binaries;
use crate::demo::children::{ChildProcess, Spec};
use crate::demo::endpoints::{
    parse_listening, parse_netem_started, write_json, Endpoints, MasterEndpoint, NetemEndpoint,
    SlaveEndpoint,
};
use crate::demo::status::field;
use crate::demo::summary::{self, ChildEnd, DemoSummary, Figures, Recordings, Settings};
use crate::demo::DemoArgs;
use crate::InputError;
use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_protocol::link::{keygen_with, KeygenOptions};

/// How long a child may take to become ready.
const READY_WITHIN: Duration = Duration::from_secs(30);
/// How long a child may take to exit after SIGINT before it is killed.
const STOP_WITHIN: Duration = Duration::from_secs(5);
/// How often the progress line is printed.
const PROGRESS_EVERY: Duration = Duration::from_secs(5);
/// How often the main loop looks at the signal flag and the children.
const POLL: Duration = Duration::from_millis(50);
/// The files of a certificate folder.
const CERT_FILES: [&str; 5] = [
    "ca.pem",
    "master.pem",
    "master.key",
    "slave.pem",
    "slave.key",
];

/// The whole command.
pub fn main(args: &DemoArgs) -> anyhow::Result<()> {
    check_args(args)?;
    let bins = Binaries::find_or_build()?;
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => default_out_dir(Path::new("runs")),
    };
    if out.exists() && !out.is_dir() {
        return Err(InputError::whole("--out", out.display().to_string(), "a folder").into());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = std::path::absolute(&out).unwrap_or(out);
    let certs = certificates(args, &out)?;

    // From here on SIGINT and SIGTERM only set the flag: the demo stops the children itself.
    // A second one, with the flag already set, exits at once with status 130 (the children,
    // on Linux, then get SIGTERM from the kernel; no summary). The order matters.
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(signal, 130, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }

    let mut run = Run::new(args, out, certs, bins);
    let result = run.start(&stop).and_then(|()| run.watch(args, &stop));
    let stopped_by = match &result {
        Ok(why) => why.clone(),
        Err(_) if stop.load(Ordering::Relaxed) => "signal".to_owned(),
        Err(e) => format!("error: {e:#}"),
    };
    let summary = run.finish(stopped_by);
    match (result, summary) {
        (Ok(why), Ok(())) if why.ends_with(" exited") => {
            let log = run
                .out
                .join(format!("{}.log", why.trim_end_matches(" exited")));
            bail!("{why} before the end of the run; see {}", log.display())
        }
        (Ok(_), Ok(())) => Ok(()),
        // Ctrl-C while starting up is a normal end: the summary says what there was.
        (Err(_), Ok(())) if stop.load(Ordering::Relaxed) => Ok(()),
        (Err(e), _) => Err(e),
        (Ok(_), Err(e)) => Err(e),
    }
}

/// Range checks that clap's types cannot express; each names the value.
fn check_args(args: &DemoArgs) -> Result<(), InputError> {
    use crate::cmd::check_arg;
    let max = teleop_netem::MAX_DELAY_MS;
    check_arg(
        "--delay-ms",
        args.delay_ms,
        (0.0..=max).contains(&args.delay_ms),
        &format!("a one-way delay in [0, {max}] ms"),
    )?;
    check_arg(
        "--jitter-ms",
        args.jitter_ms,
        (0.0..=max).contains(&args.jitter_ms),
        &format!("a jitter σ in [0, {max}] ms"),
    )?;
    check_arg(
        "--loss",
        args.loss,
        (0.0..=1.0).contains(&args.loss),
        "a probability in [0, 1]",
    )?;
    if let Some(d) = args.duration_s {
        check_arg("--duration-s", d, d > 0.0, "seconds > 0")?;
    }
    if let Err(e) =
        slave_station::shell::config_file::EnvironmentSection::from_flag(&args.env).load()
    {
        return Err(InputError::whole(
            "--env",
            format!("{:?}", args.env),
            format!("a preset (foam, tissue, foam-to-tissue) or an environment FILE.toml ({e:#})"),
        ));
    }
    if let Some(dir) = &args.certs {
        let missing: Vec<&str> = CERT_FILES
            .into_iter()
            .filter(|f| !dir.join(f).is_file())
            .collect();
        if !missing.is_empty() {
            return Err(InputError::whole(
                "--certs",
                dir.display().to_string(),
                format!(
                    "a folder with {} (missing: {}; make one with `teleop-lab keygen --out DIR`)",
                    CERT_FILES.join(", "),
                    missing.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// `base/demo-YYYYmmdd-HHMMSS` (UTC), with `-2`, `-3`, … if taken.
fn default_out_dir(base: &Path) -> PathBuf {
    let now = time::OffsetDateTime::now_utc();
    let stem = format!(
        "demo-{:04}{:02}{:02}-{:02}{:02}{:02}",
        now.year(),
        u8::from(now.month()),
        now.day(),
        now.hour(),
        now.minute(),
        now.second()
    );
    let mut dir = base.join(&stem);
    let mut k = 2;
    while dir.exists() {
        dir = base.join(format!("{stem}-{k}"));
        k += 1;
    }
    dir
}

/// --certs, or DIR/certs: kept if complete, else made with keygen.
fn certificates(args: &DemoArgs, out: &Path) -> anyhow::Result<PathBuf> {
    if let Some(dir) = &args.certs {
        return Ok(std::path::absolute(dir).unwrap_or_else(|_| dir.clone()));
    }
    let dir = out.join("certs");
    if CERT_FILES.iter().all(|f| dir.join(f).is_file()) {
        eprintln!("demo: using the certificates in {}", dir.display());
        return Ok(dir);
    }
    let options = KeygenOptions {
        overwrite: true,
        ..KeygenOptions::default()
    };
    keygen_with(&dir, &options)
        .map_err(|e| anyhow::anyhow!("keygen into {}: {e}", dir.display()))?;
    eprintln!(
        "demo: made a private CA and the station certificates in {}",
        dir.display()
    );
    Ok(dir)
}

/// Whether `program --help` lists `--record` (the stations record MCAP when they can).
fn supports_record(program: &Path) -> bool {
    Command::new(program)
        .arg("--help")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("--record"))
}

/// The demo's state: the children started so far and what they told us.
struct Run {
    out: PathBuf,
    certs: PathBuf,
    bins: Binaries,
    settings: Settings,
    slave: Option<ChildProcess>,
    netem: Option<ChildProcess>,
    master: Option<ChildProcess>,
    records: Recordings,
    ready_at: Option<Instant>,
}

impl Run {
    fn new(args: &DemoArgs, out: PathBuf, certs: PathBuf, bins: Binaries) -> Run {
        Run {
            out,
            certs,
            bins,
            settings: Settings {
                mode: args.mode_name(),
                delay_ms: args.delay_ms,
                jitter_ms: args.jitter_ms,
                loss: args.loss,
                seed: args.seed,
                env: args.env.clone(),
                operator: args.operator_name(),
            },
            slave: None,
            netem: None,
            master: None,
            records: Recordings {
                slave: None,
                master: None,
            },
            ready_at: None,
        }
    }

    /// Starts the three children in turn, each once the one before is ready, then writes
    /// endpoints.json and says where to look.
    fn start(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        let s = &self.settings;
        let certs = self.certs.display().to_string();
        let seed = s.seed.to_string();

        let mut slave_args = vec![
            "--listen".to_owned(),
            "127.0.0.1:0".to_owned(),
            "--certs".to_owned(),
            certs.clone(),
            "--mode".to_owned(),
            s.mode.clone(),
            "--env".to_owned(),
            s.env.clone(),
            "--seed".to_owned(),
            seed.clone(),
        ];
        if supports_record(&self.bins.slave) {
            let path = self.out.join("slave.mcap");
            slave_args.extend(["--record".to_owned(), path.display().to_string()]);
            self.records.slave = Some(path);
        }
        let slave = self.slave.insert(ChildProcess::spawn(
            Spec {
                name: "slave",
                program: self.bins.slave.clone(),
                args: slave_args,
                ready_marker: "listening on ",
                status_marker: ": status ",
                stdin_pipe: false,
            },
            &self.out,
        )?);
        let line = wait_ready(slave, stop)?;
        let slave_addr = parse_listening(&line)
            .with_context(|| format!("slave-station printed {line:?}, not `listening on ADDR`"))?;

        let netem_args = vec![
            "--listen".to_owned(),
            "127.0.0.1:0".to_owned(),
            "--forward".to_owned(),
            slave_addr.to_string(),
            "--delay-ms".to_owned(),
            s.delay_ms.to_string(),
            "--jitter-ms".to_owned(),
            s.jitter_ms.to_string(),
            "--loss".to_owned(),
            s.loss.to_string(),
            "--seed".to_owned(),
            seed.clone(),
            "--stats-every-s".to_owned(),
            "5".to_owned(),
        ];
        let netem = self.netem.insert(ChildProcess::spawn(
            Spec {
                name: "netem",
                program: self.bins.netem.clone(),
                args: netem_args,
                ready_marker: "netem relay started",
                status_marker: "netem: ",
                stdin_pipe: false,
            },
            &self.out,
        )?);
        let line = wait_ready(netem, stop)?;
        let netem_addr = parse_netem_started(&line)
            .with_context(|| format!("netem logged {line:?}, without listen=ADDR"))?;

        let mut master_args = vec![
            "--connect".to_owned(),
            netem_addr.to_string(),
            "--certs".to_owned(),
            certs,
            "--mode".to_owned(),
            s.mode.clone(),
            "--operator".to_owned(),
            s.operator.clone(),
            "--seed".to_owned(),
            seed,
        ];
        if supports_record(&self.bins.master) {
            let path = self.out.join("master.mcap");
            master_args.extend(["--record".to_owned(), path.display().to_string()]);
            self.records.master = Some(path);
        }
        let forward_stdin = stdin_is_interactive();
        let master = self.master.insert(ChildProcess::spawn(
            Spec {
                name: "master",
                program: self.bins.master.clone(),
                args: master_args,
                ready_marker: "connected to the slave",
                status_marker: ": status ",
                stdin_pipe: forward_stdin,
            },
            &self.out,
        )?);
        if let Some(pipe) = master.take_stdin() {
            forward_stdin_to(pipe);
        }
        wait_ready(master, stop)?;
        self.ready_at = Some(Instant::now());
        self.write_endpoints(slave_addr, netem_addr)?;
        self.say_where_to_look(slave_addr, netem_addr, forward_stdin);
        Ok(())
    }

    fn write_endpoints(
        &self,
        slave_addr: SocketAddr,
        netem_addr: SocketAddr,
    ) -> anyhow::Result<()> {
        let (Some(slave), Some(netem), Some(master)) = (&self.slave, &self.netem, &self.master)
        else {
            bail!("endpoints.json needs all three children");
        };
        Endpoints {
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
            certs: self.certs.clone(),
            demo_pid: std::process::id(),
        }
        .write(&self.out.join("endpoints.json"))
    }

    fn say_where_to_look(&self, slave_addr: SocketAddr, netem_addr: SocketAddr, console: bool) {
        let s = &self.settings;
        eprintln!(
            "demo: up — slave on {slave_addr}, netem on {netem_addr} ({} ms each way, jitter {} ms, loss {}), master connected; mode {}, env {}, seed {}",
            s.delay_ms, s.jitter_ms, s.loss, s.mode, s.env, s.seed
        );
        eprintln!("demo: files in {}:", self.out.display());
        eprintln!("  endpoints.json   addresses, ports, PIDs, log and recording paths");
        for name in ["slave", "netem", "master"] {
            let log = format!("{name}.log");
            eprintln!("  {log:<16} its stdout and stderr (tail -f to follow)");
        }
        for (who, p) in [
            ("slave", &self.records.slave),
            ("master", &self.records.master),
        ] {
            if let Some(p) = p {
                eprintln!("  {:<16} the {who}'s recording", file_name(p));
            }
        }
        eprintln!("  summary.json     written at the end");
        if console {
            eprintln!("demo: lines typed here go to the master: `mode NAME`, `estop`, `reset`");
        }
    }

    /// Runs until the duration, a signal or a child's exit; prints progress. Returns what
    /// ended it.
    fn watch(&mut self, args: &DemoArgs, stop: &AtomicBool) -> anyhow::Result<String> {
        let started = self.ready_at.unwrap_or_else(Instant::now);
        let until = args
            .duration_s
            .map(|d| started + Duration::from_secs_f64(d));
        match args.duration_s {
            Some(d) => eprintln!("demo: running {d} s (Ctrl-C stops earlier)"),
            None => eprintln!("demo: running until Ctrl-C"),
        }
        let mut next_progress = started + PROGRESS_EVERY;
        loop {
            if stop.load(Ordering::Relaxed) {
                eprintln!("demo: stopping (signal)");
                return Ok("signal".into());
            }
            let now = Instant::now();
            if until.is_some_and(|u| now >= u) {
                return Ok("duration".into());
            }
            for c in [&mut self.slave, &mut self.netem, &mut self.master]
                .into_iter()
                .flatten()
            {
                if let Some(ended) = c.poll_exit()? {
                    eprintln!(
                        "demo: {} exited ({}); stopping; its log {}:\n{}",
                        c.name(),
                        ended.status,
                        c.log_path().display(),
                        c.tail()
                    );
                    return Ok(format!("{} exited", c.name()));
                }
            }
            if now >= next_progress {
                eprintln!("{}", self.progress(now - started));
                next_progress += PROGRESS_EVERY;
            }
            std::thread::sleep(POLL);
        }
    }

    /// `demo: 15 s  master session=1 link_up=true mode=hc force_n=… x_mm=… …`.
    fn progress(&self, elapsed: Duration) -> String {
        let status = self.master.as_ref().and_then(ChildProcess::last_status);
        let fields = status.as_deref().map_or_else(
            || "no status line yet".to_owned(),
            |line| {
                [
                    "session", "link_up", "mode", "force_n", "x_mm", "k", "b", "n", "rtt_us",
                ]
                .iter()
                .filter_map(|k| field(line, k).map(|v| format!("{k}={v}")))
                .collect::<Vec<_>>()
                .join(" ")
            },
        );
        format!("demo: {:>5.0} s  master {fields}", elapsed.as_secs_f64())
    }

    /// Stops every child (master first, then the relay and the slave) and writes the
    /// summary (when at least the slave started).
    fn finish(&mut self, stopped_by: String) -> anyhow::Result<()> {
        let run_s = self.ready_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
        // (name, pid, log, how it ended)
        let mut results = Vec::with_capacity(3);
        if let Some(m) = &mut self.master {
            let r = m.interrupt().and_then(|()| m.finish(STOP_WITHIN));
            results.push((m.name(), m.pid(), m.log_path().to_path_buf(), r));
        }
        // The relay and the slave stop together: SIGINT to both, then wait for each.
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
        let mut stop_errors = Vec::new();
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
                Err(e) => stop_errors.push(format!("{name}: {e:#}")),
            }
        }
        for (name, e) in &ends {
            if e.killed {
                eprintln!(
                    "demo: {name} did not stop within {} s: killed",
                    STOP_WITHIN.as_secs()
                );
            }
        }
        if !stop_errors.is_empty() {
            bail!("cannot stop the children: {}", stop_errors.join("; "));
        }
        if self.slave.is_none() {
            return Ok(());
        }
        let figures = self.figures(run_s);
        let summary = DemoSummary {
            settings: self.settings.clone(),
            figures,
            run_s,
            stopped_by,
            children: ends,
            recordings: Recordings {
                slave: self.records.slave.clone().filter(|p| p.is_file()),
                master: self.records.master.clone().filter(|p| p.is_file()),
            },
            netem: self
                .netem
                .as_ref()
                .and_then(|n| summary::netem_counters(&n.stdout_lines())),
        };
        let path = self.out.join("summary.json");
        write_json(&path, &serde_json::to_value(&summary)?)?;
        eprint!("{}", summary.report());
        eprintln!("demo: summary in {}", path.display());
        Ok(())
    }

    /// The figures: from the recordings when both exist and can be read, else from the
    /// status lines in the logs (saying why in `note`).
    fn figures(&self, run_s: f64) -> Figures {
        let logs = || {
            summary::from_status_lines(&self.out.join("master.log"), &self.out.join("slave.log"))
        };
        let (Some(slave), Some(master)) = (&self.records.slave, &self.records.master) else {
            return logs();
        };
        if !(slave.is_file() && master.is_file()) {
            let mut f = logs();
            f.note = Some("the stations were asked to record, but a recording is missing".into());
            return f;
        }
        match summary::from_recordings(slave, master, run_s) {
            Ok(f) => f,
            Err(e) => {
                let mut f = logs();
                f.note = Some(format!("the recordings could not be analysed: {e:#}"));
                f
            }
        }
    }
}

/// Waits for `child`'s readiness line, giving up on a signal.
fn wait_ready(child: &mut ChildProcess, stop: &AtomicBool) -> anyhow::Result<String> {
    child.wait_ready(READY_WITHIN, stop)
}

fn file_name(p: &Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Whether the demo's stdin is a terminal or a pipe (then it is forwarded to the master).
fn stdin_is_interactive() -> bool {
    use std::io::IsTerminal;
    if std::io::stdin().is_terminal() {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        std::fs::metadata("/dev/stdin").is_ok_and(|m| m.file_type().is_fifo())
    }
    #[cfg(not(unix))]
    false
}

/// Copies the demo's stdin, line by line, to the master's console (a detached thread: it
/// ends with stdin, with the master, or with the demo).
fn forward_stdin_to(mut pipe: std::process::ChildStdin) {
    let spawned = std::thread::Builder::new()
        .name("demo-console".into())
        .spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(line) = line else { break };
                if writeln!(pipe, "{line}")
                    .and_then(|()| pipe.flush())
                    .is_err()
                {
                    break;
                }
            }
        });
    if let Err(e) = spawned {
        eprintln!("demo: cannot forward stdin to the master: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    #[command(allow_negative_numbers = true)]
    struct Wrap {
        #[command(flatten)]
        demo: DemoArgs,
    }

    fn parse(extra: &[&str]) -> DemoArgs {
        let mut argv = vec!["demo"];
        argv.extend_from_slice(extra);
        Wrap::try_parse_from(argv).unwrap().demo
    }

    #[test]
    fn defaults_are_the_stations_hc_at_300_ms() {
        let a = parse(&[]);
        assert_eq!(a.mode_name(), "hc");
        assert_eq!(a.operator_name(), "palpation");
        assert_eq!(a.delay_ms, 300.0);
        assert_eq!(a.duration_s, None);
        assert!(check_args(&a).is_ok());
    }

    #[test]
    fn bad_values_are_named() {
        for (args, name) in [
            (vec!["--delay-ms", "-1"], "--delay-ms"),
            (vec!["--jitter-ms", "NaN"], "--jitter-ms"),
            (vec!["--loss", "1.5"], "--loss"),
            (vec!["--duration-s", "0"], "--duration-s"),
            (vec!["--env", "granite"], "--env"),
            (vec!["--certs", "/nonexistent/certs"], "--certs"),
        ] {
            let err = check_args(&parse(&args)).unwrap_err();
            assert_eq!(err.source, name);
            assert!(err.to_string().contains(args[1]), "{err}");
        }
    }

    #[test]
    fn the_default_folder_is_timestamped_and_fresh() {
        let base = tempfile::tempdir().unwrap();
        let a = default_out_dir(base.path());
        let name = a.file_name().unwrap().to_str().unwrap().to_owned();
        assert!(
            name.starts_with("demo-") && name.len() == "demo-20261212-070000".len(),
            "{name}"
        );
        std::fs::create_dir_all(&a).unwrap();
        let b = default_out_dir(base.path());
        assert_ne!(a, b);
    }
}
