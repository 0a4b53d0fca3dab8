//! `teleop-lab soak`: a long live session (issue 6, point 7) — the real stack
//! ([`crate::live::demo::stack`]) at a bad network (default 300 ms and 5 % loss) for --duration-s —
//! watching the children's resident memory, then reporting it with the loop overruns and the
//! datagrams lost, in SOAK_DIR/soak.json. Exits non-zero if any child's resident memory grew
//! by more than --max-growth-mib from the end of the warm-up to the end (a leak), or if a
//! child died.
//!
//! Resident memory is VmRSS from /proc/PID/status, sampled every --sample-every-s. Overruns
//! are summed over the stations' status lines (each line reports its own interval); the
//! datagrams lost are the relay's final counters (dropped by the loss model, dropped from a
//! full queue) and the stations' link counters at the session's end (invalid, stale).

use crate::cli::soak::SoakArgs;
use crate::io::check_arg;
use crate::live::demo::binaries::Binaries;
use crate::live::demo::stack::{certificates, stop_flag, Stack, StackOptions};
use crate::InputError;
use anyhow::{bail, Context};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// One child's resident memory over the soak, KiB.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct MemoryFigures {
    /// The process id.
    pub pid: u32,
    /// The first sample.
    pub start_kib: u64,
    /// The first sample after the warm-up (the growth baseline).
    pub after_warmup_kib: u64,
    /// The last sample.
    pub end_kib: u64,
    /// The largest sample.
    pub peak_kib: u64,
    /// end − after_warmup, MiB (negative: it shrank).
    pub growth_mib: f64,
    /// Samples taken.
    pub samples_n: u64,
}

/// What soak.json holds.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    /// Minutes the session ran.
    pub minutes: f64,
    /// Relay delay, ms.
    pub delay_ms: f64,
    /// Relay loss probability.
    pub loss: f64,
    /// The mode.
    pub mode: String,
    /// Resident memory per child (slave, netem, master).
    pub memory: BTreeMap<String, MemoryFigures>,
    /// The growth threshold, MiB.
    pub max_growth_mib: f64,
    /// Loop overruns per station, summed over its status lines.
    pub overruns: BTreeMap<String, u64>,
    /// Status lines read per station.
    pub status_lines: BTreeMap<String, u64>,
    /// Each station's link counters at the session's end (`key=value` fields).
    pub link_counters: BTreeMap<String, BTreeMap<String, u64>>,
    /// The relay's final counters (its JSON), if it printed them.
    pub netem: Option<serde_json::Value>,
    /// Datagrams the relay dropped, down + up: loss model and full queue.
    pub datagrams_lost: Option<u64>,
    /// Why the soak failed, if it did.
    pub failures: Vec<String>,
}

/// The whole command.
pub fn main(args: &SoakArgs) -> anyhow::Result<()> {
    check(args)?;
    let bins = Binaries::find_or_build()?;
    let out = match &args.out {
        Some(d) => d.clone(),
        None => {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            PathBuf::from("runs").join(format!("soak-{t}"))
        }
    };
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = std::path::absolute(&out).unwrap_or(out);
    let certs = certificates(args.certs.as_deref(), &out)?;
    let stop = stop_flag()?;
    let mut opts = StackOptions::new(out.clone(), certs);
    opts.mode = args.mode.clone();
    opts.delay_ms = args.delay_ms;
    opts.loss = args.loss;
    opts.seed = args.seed;
    // Nothing that grows on purpose: no recordings, no HTTP history.
    opts.record = false;
    opts.http = false;
    let mut stack = Stack::new(bins, opts);
    stack.start(&stop)?;
    let ep = stack.endpoints()?;
    let pids = [
        ("slave", ep.slave.pid),
        ("netem", ep.netem.pid),
        ("master", ep.master.pid),
    ];
    let logs = [
        ("slave", ep.slave.log.clone()),
        ("master", ep.master.log.clone()),
    ];
    eprintln!(
        "soak: {} min at {} ms delay, {} loss, mode {}; output in {}",
        args.duration_s().1 / 60.0,
        args.delay_ms,
        args.loss,
        args.mode,
        out.display()
    );
    let mut memory: BTreeMap<String, MemoryFigures> = BTreeMap::new();
    let mut failures = Vec::new();
    let started = Instant::now();
    let run_for = Duration::from_secs_f64(args.duration_s().1);
    let every = Duration::from_secs_f64(args.sample_every_s);
    let mut next_sample = started;
    while started.elapsed() < run_for && !stop.load(Ordering::Relaxed) {
        if let Some(exit) = stack.poll_exit()? {
            failures.push(format!(
                "{} ended during the soak ({:?}); its log: {}",
                exit.name,
                exit.ended,
                exit.log.display()
            ));
            break;
        }
        if Instant::now() >= next_sample {
            let warm = started.elapsed().as_secs_f64() >= args.warmup_s;
            for (name, pid) in pids {
                let kib = rss_kib(pid)?;
                let m = memory.entry(name.to_owned()).or_default();
                if m.samples_n == 0 {
                    m.pid = pid;
                    m.start_kib = kib;
                }
                if warm && m.after_warmup_kib == 0 {
                    m.after_warmup_kib = kib;
                }
                m.end_kib = kib;
                m.peak_kib = m.peak_kib.max(kib);
                m.samples_n += 1;
            }
            next_sample += every;
            if memory.values().all(|m| m.samples_n % 12 == 1) {
                eprintln!(
                    "soak: {:.0} s: RSS {}",
                    started.elapsed().as_secs_f64(),
                    memory
                        .iter()
                        .map(|(n, m)| format!("{n} {} KiB", m.end_kib))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let minutes = started.elapsed().as_secs_f64() / 60.0;
    stack.stop()?;
    for (name, m) in &mut memory {
        if m.after_warmup_kib == 0 {
            m.after_warmup_kib = m.start_kib;
            failures.push(format!(
                "{name}: the soak ended before the {} s warm-up: growth judged from the start",
                args.warmup_s
            ));
        }
        m.growth_mib = (m.end_kib as f64 - m.after_warmup_kib as f64) / 1024.0;
        if m.growth_mib > args.max_growth_mib {
            failures.push(format!(
                "{name}: resident memory grew by {:.1} MiB ({} → {} KiB), over the {} MiB limit",
                m.growth_mib, m.after_warmup_kib, m.end_kib, args.max_growth_mib
            ));
        }
    }
    let mut overruns = BTreeMap::new();
    let mut status_lines = BTreeMap::new();
    let mut link_counters = BTreeMap::new();
    for (name, log) in &logs {
        let text = std::fs::read_to_string(log)
            .with_context(|| format!("cannot read {}", log.display()))?;
        let (lines, over, link) = read_log(&text);
        status_lines.insert((*name).to_owned(), lines);
        overruns.insert((*name).to_owned(), over);
        link_counters.insert((*name).to_owned(), link);
    }
    let netem = stack.netem_counters();
    let datagrams_lost = netem.as_ref().and_then(|v| {
        let dir = |d: &str, k: &str| v.get(d)?.get(k)?.as_u64();
        Some(
            dir("down", "dropped_loss")?
                + dir("up", "dropped_loss")?
                + dir("down", "dropped_queue")?
                + dir("up", "dropped_queue")?,
        )
    });
    let report = SoakReport {
        minutes,
        delay_ms: args.delay_ms,
        loss: args.loss,
        mode: args.mode.clone(),
        memory,
        max_growth_mib: args.max_growth_mib,
        overruns,
        status_lines,
        link_counters,
        netem,
        datagrams_lost,
        failures,
    };
    let path = out.join("soak.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    for (name, m) in &report.memory {
        println!(
            "soak: {name}: RSS start {} KiB, after warm-up {} KiB, end {} KiB, peak {} KiB \
             (growth {:+.2} MiB)",
            m.start_kib, m.after_warmup_kib, m.end_kib, m.peak_kib, m.growth_mib
        );
    }
    println!(
        "soak: {minutes:.1} min; overruns {:?}; datagrams lost at the relay {}; link counters \
         {:?}; {}",
        report.overruns,
        report
            .datagrams_lost
            .map_or("unknown".to_owned(), |n| n.to_string()),
        report.link_counters,
        path.display()
    );
    if !report.failures.is_empty() {
        bail!("soak failed: {}", report.failures.join("; "));
    }
    Ok(())
}

fn check(a: &SoakArgs) -> Result<(), InputError> {
    let positive =
        |name: &str, v: f64| check_arg(name, v, v > 0.0, "a positive number").map(|_| ());
    let (option, duration_s) = a.duration_s();
    positive(option, duration_s)?;
    positive("--sample-every-s", a.sample_every_s)?;
    positive("--max-growth-mib", a.max_growth_mib)?;
    check_arg("--warmup-s", a.warmup_s, a.warmup_s >= 0.0, "seconds >= 0")?;
    check_arg("--delay-ms", a.delay_ms, a.delay_ms >= 0.0, "ms >= 0")?;
    check_arg(
        "--loss",
        a.loss,
        (0.0..=1.0).contains(&a.loss),
        "a probability in [0, 1]",
    )?;
    Ok(())
}

/// VmRSS of `pid`, KiB.
pub fn rss_kib(pid: u32) -> anyhow::Result<u64> {
    let path = Path::new("/proc").join(pid.to_string()).join("status");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    parse_vm_rss(&text).with_context(|| format!("no VmRSS line in {}", path.display()))
}

/// The `VmRSS:   1234 kB` line of a /proc/PID/status text, KiB.
pub fn parse_vm_rss(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// From a station's log: status lines read, overruns summed over them, and the numeric
/// fields of its last `link counters at the session's end` line.
pub fn read_log(text: &str) -> (u64, u64, BTreeMap<String, u64>) {
    let (mut lines, mut overruns) = (0u64, 0u64);
    let mut link = BTreeMap::new();
    for l in text.lines() {
        let fields = || {
            l.split_whitespace()
                .filter_map(|w| w.split_once('='))
                .filter_map(|(k, v)| Some((k.to_owned(), v.parse::<u64>().ok()?)))
        };
        if l.contains(" status ") {
            if let Some((_, n)) = fields().find(|(k, _)| k == "overruns") {
                lines += 1;
                overruns += n;
            }
        } else if l.contains("link counters at the session's end") {
            link = fields().collect();
        }
    }
    (lines, overruns, link)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_vm_rss_and_the_station_log() {
        let status = "Name:\tslave-station\nVmPeak:\t  9000 kB\nVmRSS:\t   31064 kB\nThreads: 9\n";
        assert_eq!(parse_vm_rss(status), Some(31_064));
        assert_eq!(parse_vm_rss("Name: x\n"), None);
        let log = "\
t INFO x: status session=1 link_up=true received=10 overruns=2\n\
t INFO x: status session=1 link_up=true received=20 overruns=0\n\
t INFO x: status session=1 link_up=true received=30 overruns=5\n\
t INFO y: link counters at the session's end session=1 datagrams_received=7 datagrams_invalid=0\n";
        let (lines, overruns, link) = read_log(log);
        assert_eq!((lines, overruns), (3, 7));
        assert_eq!(link["datagrams_received"], 7);
        assert_eq!(link["session"], 1);
    }

    #[test]
    fn reads_its_own_resident_memory() {
        let kib = rss_kib(std::process::id()).unwrap();
        assert!(kib > 100, "{kib} KiB");
    }

    #[test]
    fn bad_arguments_are_named() {
        let mut a = SoakArgs {
            duration_s: None,
            minutes: Some(10.0),
            delay_ms: 300.0,
            loss: 0.05,
            mode: "hc".into(),
            seed: 1,
            sample_every_s: 5.0,
            warmup_s: 30.0,
            max_growth_mib: 8.0,
            out: None,
            certs: None,
        };
        assert!(check(&a).is_ok());
        a.loss = 1.5;
        assert!(check(&a).unwrap_err().to_string().contains("--loss"));
        a.loss = 0.05;
        assert_eq!(a.duration_s(), ("--minutes", 600.0));
        a.minutes = Some(0.0);
        assert!(check(&a).unwrap_err().to_string().contains("--minutes"));
        a.duration_s = Some(0.0);
        assert!(check(&a).unwrap_err().to_string().contains("--duration-s"));
        a.duration_s = Some(90.0);
        assert_eq!(a.duration_s(), ("--duration-s", 90.0));
    }
}
