//! Real-time loop threads (issue 13, point 2), with the real programs:
//!
//! - asked for `--rt-priority` without the permission (no CAP_SYS_NICE, RLIMIT_RTPRIO 0), a
//!   station refuses to start before it connects anywhere, and says how to grant it;
//! - with the permission (root, as CI runs), the loop thread — and only it — runs under
//!   SCHED_FIFO at the priority asked for, pinned to the CPU asked for.
//!
//! What the option buys is measured by `cargo bench -p teleop-station --bench loop_period`
//! (docs/BENCHMARKS.md), not here.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{master_exe, slave_exe, Process};

const WAIT: Duration = Duration::from_secs(40);
/// Linux's CAP_SYS_NICE (linux/capability.h).
const CAP_SYS_NICE: libc::c_ulong = 23;

/// Runs `exe args` in `dir` without the right to real-time scheduling (RLIMIT_RTPRIO 0 and
/// CAP_SYS_NICE dropped from the bounding set, so that not even root gets it back at exec),
/// and returns its exit status, stderr and stdout. Killed after [`WAIT`].
fn run_unprivileged(
    exe: &Path,
    args: &[&str],
    dir: &Path,
) -> (std::process::ExitStatus, String, String) {
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: the closure calls only async-signal-safe system calls (setrlimit, prctl).
    unsafe {
        cmd.pre_exec(|| {
            let none = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            if libc::setrlimit(libc::RLIMIT_RTPRIO, &none) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // Needs CAP_SETPCAP, which only root has; an ordinary user has no CAP_SYS_NICE
            // to drop.
            if libc::geteuid() == 0
                && libc::prctl(libc::PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().expect("start the station");
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > WAIT {
            let _ = child.kill();
            panic!("{} kept running without the permission", exe.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let (mut err, mut out) = (String::new(), String::new());
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut out).unwrap();
    (status, err, out)
}

#[test]
fn without_the_permission_a_station_refuses_to_start_and_says_how_to_grant_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    let (status, err, out) = run_unprivileged(
        &slave_exe(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--http",
            "off",
            "--rt-priority",
            "80",
        ],
        d,
    );
    assert!(!status.success(), "it started:\n{err}");
    assert!(
        err.contains("[realtime]")
            && err.contains("SCHED_FIFO priority 80 refused")
            && err.contains("CAP_SYS_NICE")
            && err.contains("ulimit -r")
            && err.contains("CPUSchedulingPolicy"),
        "{err}"
    );
    assert!(
        !out.contains("listening on"),
        "refused before it listened:\n{out}"
    );
    let (status, err, _) = run_unprivileged(
        &master_exe(),
        &[
            "--connect",
            "127.0.0.1:9",
            "--http",
            "off",
            "--rt-priority",
            "80",
        ],
        d,
    );
    assert!(!status.success(), "it started:\n{err}");
    assert!(
        err.contains("the haptic loop") && err.contains("CAP_SYS_NICE"),
        "{err}"
    );
    assert!(
        !err.contains("connecting to the slave"),
        "refused before it connected:\n{err}"
    );
}

/// The policy and real-time priority of every thread of `pid`, by name
/// (`/proc/PID/task/TID/stat` fields 40 and 41), and the CPUs the thread may run on.
fn threads(pid: u32) -> Vec<(String, i32, u32, String)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let task = task.unwrap().path();
        let (Ok(comm), Ok(stat), Ok(status)) = (
            std::fs::read_to_string(task.join("comm")),
            std::fs::read_to_string(task.join("stat")),
            std::fs::read_to_string(task.join("status")),
        ) else {
            continue; // the thread ended meanwhile
        };
        // After the `(comm)` field, fields start at 3: rt_priority is field 40, policy 41.
        let rest = &stat[stat.rfind(')').unwrap() + 2..];
        let fields: Vec<&str> = rest.split_whitespace().collect();
        let rt_priority: u32 = fields[40 - 3].parse().unwrap();
        let policy: i32 = fields[41 - 3].parse().unwrap();
        let cpus = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap_or("?")
            .trim()
            .to_string();
        out.push((comm.trim().to_string(), policy, rt_priority, cpus));
    }
    out
}

#[test]
fn with_the_permission_only_the_loop_thread_runs_under_sched_fifo_on_its_cpu() {
    if unsafe { libc::geteuid() } != 0 {
        // CI runs as root (.ci/run installs packages); elsewhere this needs the permission.
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run as root for this test (it checks SCHED_FIFO granted)"
        );
        eprintln!("skipped: not root, SCHED_FIFO may not be granted here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    // No slave: the master retries its connection meanwhile, its loop ticking.
    let master = Process::start(
        &master_exe(),
        &[
            "--connect",
            "127.0.0.1:9",
            "--http",
            "off",
            "--rt-priority",
            "7",
            "--rt-cpu",
            "0",
        ],
        d,
    );
    let line = master
        .stderr_line(WAIT, |l| l.contains("runs under SCHED_FIFO"))
        .unwrap_or_else(|| panic!("no SCHED_FIFO line:\n{}", master.stderr().join("\n")));
    assert!(
        line.contains("priority=7") && line.contains("spin_margin_us=50"),
        "{line}"
    );
    let all = threads(master.id());
    let haptic: Vec<_> = all.iter().filter(|t| t.0 == "haptic-loop").collect();
    assert_eq!(haptic.len(), 1, "{all:?}");
    assert_eq!(
        (haptic[0].1, haptic[0].2, haptic[0].3.as_str()),
        (libc::SCHED_FIFO, 7, "0"),
        "{all:?}"
    );
    for t in all.iter().filter(|t| t.0 != "haptic-loop") {
        assert_eq!(
            t.1,
            libc::SCHED_OTHER,
            "only the loop thread is real-time: {all:?}"
        );
    }
}
