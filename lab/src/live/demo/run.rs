//! `teleop-lab demo`: the live stack on this machine — slave-station, the netem relay and
//! master-station over loopback QUIC — until --duration-s or Ctrl-C, then a summary.
//!
//! The steps: check the arguments (bad ones exit 2, naming the value); find (or build) the
//! three programs; make certificates; start the stack ([`crate::live::demo::stack`]: the slave, the
//! relay in front of it and the master at the relay, each on free ports, each serving its
//! HTTP API on a free port with a fresh token in DIR/api-token); write endpoints.json (with
//! the HTTP URLs, the dashboard URL and the token) and print the dashboard URL; print
//! progress every few seconds; stop every child in order; write summary.json. Any failure
//! after the first child started still stops them all and still writes the summary. The
//! parts live in [`crate::live::demo`].

use crate::cli::demo::DemoArgs;
use crate::live::demo::binaries::Binaries;
use crate::live::demo::endpoints::write_json;
use crate::live::demo::stack::{
    certificates, stop_flag, Stack, StackOptions, CERT_FILES, READY_WITHIN, STOP_WITHIN, TOKEN_FILE,
};
use crate::live::demo::status::field;
use crate::live::demo::summary::{self, DemoSummary, Figures, Recordings, Settings};
use crate::InputError;
use anyhow::{bail, Context};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
/// How often the progress line is printed.
const PROGRESS_EVERY: Duration = Duration::from_secs(5);
/// How often the main loop looks at the signal flag and the children.
const POLL: Duration = Duration::from_millis(50);

/// The whole command.
pub fn main(args: &DemoArgs) -> anyhow::Result<()> {
    check_args(args)?;
    let bins = if args.no_build {
        Binaries::find_installed()?
    } else {
        Binaries::find_or_build()?
    };
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => default_out_dir(Path::new("runs")),
    };
    if out.exists() && !out.is_dir() {
        return Err(InputError::whole("--out", out.display().to_string(), "a folder").into());
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = std::path::absolute(&out).unwrap_or(out);
    let certs = certificates(args.certs.as_deref(), &out)?;

    // From here on SIGINT and SIGTERM only set the flag: the demo stops the children itself.
    // A second one, with the flag already set, exits at once with status 130 (the children,
    // on Linux, then get SIGTERM from the kernel; no summary).
    let stop = stop_flag()?;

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
    use crate::io::check_arg;
    // Each impairment option was checked by the relay's own parser; the merged path as the
    // relay checks it.
    let path =
        crate::trial::network_path(args.delay_ms, args.jitter_ms(), args.loss(), &args.netem.0);
    crate::run::check_path(&path)?;
    if let Some(d) = args.duration_s {
        check_arg("--duration-s", d, d > 0.0, "seconds > 0")?;
    }
    if let Err(e) =
        teleop_station::slave::config_file::EnvironmentSection::from_flag(&args.env).load()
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

/// The demo's state: the stack (as far as started) and the settings.
struct Run {
    out: PathBuf,
    settings: Settings,
    stack: Stack,
}

impl Run {
    fn new(args: &DemoArgs, out: PathBuf, certs: PathBuf, bins: Binaries) -> Run {
        let opts = StackOptions {
            mode: args.mode_name(),
            env: args.env.clone(),
            operator: args.operator_name(),
            delay_ms: args.delay_ms,
            jitter_ms: args.jitter_ms(),
            loss: args.loss(),
            impairment: args.netem.0.clone(),
            http_port_base: args.ports,
            seed: args.seed,
            out: out.clone(),
            certs,
            record: true,
            http: true,
            console: stdin_is_interactive(),
            netem_stats_every_s: Some(5.0),
            ready_within: READY_WITHIN,
        };
        Run {
            out,
            settings: opts.settings(),
            stack: Stack::new(bins, opts),
        }
    }

    /// Starts the stack, then writes endpoints.json and says where to look.
    fn start(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        self.stack.start(stop)?;
        if let Some(pipe) = self.stack.take_master_stdin() {
            forward_stdin_to(pipe);
        }
        self.stack
            .endpoints()?
            .write(&self.out.join("endpoints.json"))?;
        super::scrape::write(&self.out, self.stack.http())?;
        self.say_where_to_look();
        Ok(())
    }

    fn say_where_to_look(&self) {
        let s = &self.settings;
        let (slave, netem) = (
            self.stack
                .slave_addr()
                .map(|a| a.to_string())
                .unwrap_or_default(),
            self.stack
                .netem_addr()
                .map(|a| a.to_string())
                .unwrap_or_default(),
        );
        eprintln!(
            "demo: up — slave on {slave}, netem on {netem} ({} ms each way, jitter {} ms, loss {}{}), master connected; mode {}, env {}, seed {}",
            s.delay_ms, s.jitter_ms, s.loss,
            if s.netem_options.is_empty() { String::new() } else { format!(", {}", s.netem_options.join(" ")) },
            s.mode, s.env, s.seed
        );
        let http = self.stack.http();
        for (who, a) in [
            ("master", http.master),
            ("slave", http.slave),
            ("netem", http.netem),
        ] {
            if let Some(a) = a {
                eprintln!("demo: {who} API on http://{a}");
            }
        }
        for note in self.stack.http_notes() {
            eprintln!("demo: {note}");
        }
        let seeds = self.stack.seeds().difference();
        if !seeds.is_empty() {
            eprintln!("demo: note: {seeds}");
        }
        match self.stack.dashboard_url() {
            Some(url) => {
                eprintln!();
                eprintln!("demo: open {url} in a browser");
                eprintln!();
            }
            None => eprintln!("demo: no dashboard (the master serves no HTTP API)"),
        }
        eprintln!("demo: files in {}:", self.out.display());
        eprintln!("  endpoints.json   addresses, ports, PIDs, HTTP URLs, token, logs, recordings");
        eprintln!("  prometheus.yml   a Prometheus scrape configuration for these ports");
        if self.stack.token().is_some() {
            eprintln!("  {TOKEN_FILE:<16} the API token (mode 0600), given to all three");
        }
        for name in ["slave", "netem", "master"] {
            let log = format!("{name}.log");
            eprintln!("  {log:<16} its stdout and stderr (tail -f to follow)");
        }
        let r = self.stack.recordings();
        for (who, p) in [("slave", &r.slave), ("master", &r.master)] {
            if let Some(p) = p {
                eprintln!("  {:<16} the {who}'s recording", file_name(p));
            }
        }
        eprintln!("  summary.json     written at the end");
        if self.stack.options().console {
            eprintln!("demo: lines typed here go to the master: `mode NAME`, `estop`, `reset`");
        }
    }

    /// Runs until the duration, a signal or a child's exit; prints progress. Returns what
    /// ended it.
    fn watch(&mut self, args: &DemoArgs, stop: &AtomicBool) -> anyhow::Result<String> {
        let started = self.stack.ready_at().unwrap_or_else(Instant::now);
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
            if let Some(exit) = self.stack.poll_exit()? {
                eprintln!(
                    "demo: {} exited ({}); stopping; its log {}:\n{}",
                    exit.name,
                    exit.ended.status,
                    exit.log.display(),
                    exit.tail
                );
                return Ok(format!("{} exited", exit.name));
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
        let status = self.stack.master_status();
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
        let run_s = self
            .stack
            .ready_at()
            .map_or(0.0, |t| t.elapsed().as_secs_f64());
        let ends = self.stack.stop()?;
        for (name, e) in &ends {
            if e.killed {
                eprintln!(
                    "demo: {name} did not stop within {} s: killed",
                    STOP_WITHIN.as_secs()
                );
            }
        }
        if !self.stack.any_started() {
            return Ok(());
        }
        let figures = self.figures(run_s);
        let r = self.stack.recordings();
        let summary = DemoSummary {
            settings: self.settings.clone(),
            figures,
            run_s,
            stopped_by,
            children: ends,
            recordings: Recordings {
                slave: r.slave.clone().filter(|p| p.is_file()),
                master: r.master.clone().filter(|p| p.is_file()),
            },
            netem: self.stack.netem_counters(),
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
        let r = self.stack.recordings();
        let (Some(slave), Some(master)) = (&r.slave, &r.master) else {
            return logs();
        };
        if !(slave.is_file() && master.is_file()) {
            let mut f = logs();
            f.note = Some("the stations were asked to record, but a recording is missing".into());
            return f;
        }
        match summary::from_recordings(slave, master, run_s, self.settings.delay_ms) {
            Ok(f) => f,
            Err(e) => {
                let mut f = logs();
                f.note = Some(format!("the recordings could not be analysed: {e:#}"));
                f
            }
        }
    }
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
        let path = crate::trial::network_path(a.delay_ms, a.jitter_ms(), a.loss(), &a.netem.0);
        assert_eq!(
            path,
            teleop_netem::PathConfig::symmetric(teleop_netem::LinkConfig::with_delay_ms(300.0))
        );
        let a = parse(&[
            "--up-delay-ms",
            "20",
            "--loss",
            "2%",
            "--down-gemodel",
            "1%,30%",
        ]);
        let path = crate::trial::network_path(a.delay_ms, a.jitter_ms(), a.loss(), &a.netem.0);
        assert_eq!((path.down.delay_ms, path.up.delay_ms), (300.0, 20.0));
        assert_eq!(path.up.loss, teleop_netem::Loss::random(0.02));
        assert!(matches!(
            path.down.loss,
            teleop_netem::Loss::GilbertElliott(_)
        ));
    }

    #[test]
    fn bad_values_are_named() {
        // The impairment options are refused while parsing, by the relay's own parsers.
        for (args, name) in [
            (vec!["--delay-ms", "-1"], "--delay-ms"),
            (vec!["--jitter-ms", "NaN"], "--jitter-ms"),
            (vec!["--loss", "1.5"], "--loss"),
            (vec!["--up-loss", "101%"], "--up-loss"),
            (vec!["--down-rate-kbit", "0"], "--down-rate-kbit"),
        ] {
            let mut argv = vec!["demo"];
            argv.extend_from_slice(&args);
            let err = Wrap::try_parse_from(argv)
                .err()
                .expect("refused")
                .to_string();
            assert!(err.contains(name) && err.contains(args[1]), "{err}");
        }
        for (args, name) in [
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
