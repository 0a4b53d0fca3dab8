//! What every benchmark prints about the machine it ran on, and the CPU time it reads from
//! Linux's `schedstat` files: one copy, included by each bench with
//! `#[path = "…/tools/bench/host.rs"] mod host;` (benches are not a crate of their own).
#![allow(dead_code)]

use std::path::Path;

/// "N cores, CPU model, Linux release": the figures are only comparable on the same host.
pub fn machine() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_owned())
        .unwrap_or_else(|_| "?".to_owned());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "?".to_owned());
    format!("{cores} cores, {cpu}, Linux {kernel}")
}

/// The 1, 5 and 15 min load averages: other processes compete for the same cores.
pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".to_owned())
}

/// A thread's time on a CPU, ns, from a `schedstat` file (None if unreadable).
pub fn schedstat_ns(path: &Path) -> Option<u64> {
    std::fs::read_to_string(path)
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// CPU time of the calling thread, ns (0 where `/proc/thread-self` is missing).
pub fn thread_cpu_ns() -> u64 {
    schedstat_ns(Path::new("/proc/thread-self/schedstat")).unwrap_or(0)
}

/// CPU time of every thread of this process now, ns.
pub fn process_cpu_ns() -> u64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    tasks
        .filter_map(Result::ok)
        .map(|t| schedstat_ns(&t.path().join("schedstat")).unwrap_or(0))
        .sum()
}
