//! The 1 kHz loop's period error and CPU share, beside the OS timer's own floor in the same
//! run.
//!
//! Each row runs a loop thread at 1 kHz and records every wake-up (ns, `Instant`): the
//! period error is |wake_k − wake_(k−1) − 1 ms| as [`PeriodStats`](teleop_station::PeriodStats)
//! defines it, the lateness is wake − deadline, and the CPU share is the thread's time on a
//! CPU (`/proc/thread-self/schedstat`) over the wall time of its ticks. Rows:
//!
//! 1. **sleep only** (baseline): `thread::sleep` to the same absolute deadlines, no spin —
//!    what the kernel's timer alone gives on this machine;
//! 2. **Ticker, no work**: `teleop_station::Ticker` (sleep, then spin the last
//!    `SPIN_MARGIN`), as the stations' loops use it;
//! 3. **Ticker + work**: the same with `--work-us` (default 50) of busy work per tick, a
//!    stand-in for the master core's step (its status line reports ≤ 200 µs at worst);
//! 4. **SCHED_FIFO** (where permitted: root or CAP_SYS_NICE), through the stations' own
//!    [`RealtimePolicy`] at `--rt-priority` (default 80, `[realtime]`'s): the sleep-only
//!    baseline again (its lateness is the wake-up latency under the policy, which
//!    [`REALTIME_SPIN_MARGIN`] must cover), rows 2 and 3 with the 150 µs margin, and row 3
//!    with `REALTIME_SPIN_MARGIN` — what `[realtime] enabled = true` runs.
//!
//! Rows are interleaved in rounds (rotating order) so the machine's load falls on all alike.
//! Targets (issue 4): period error p99 ≤ 100 µs, p99.9 ≤ 300 µs, ≤ 15 % of a core. Issue 13:
//! under SCHED_FIFO the real-time loop meets them whenever the baseline thread under the same
//! policy does, at ≤ 15 % of a core; without it, its p99 is within 1.2 × the sleep-only
//! baseline's. The last lines print both verdicts and the ratios.
//!
//! With `--pid PID` it instead measures the CPU share of a running station's loop thread
//! (`--thread NAME`, default `haptic-loop`, the master's) over `--seconds S` (default 10).
//!
//! ```text
//! cargo bench -p teleop-station --bench loop_period                 # 5 rounds × 2000 ticks
//! cargo bench -p teleop-station --bench loop_period -- --quick      # 2 rounds × 500 ticks
//! cargo bench -p teleop-station --bench loop_period -- --pid "$(pgrep -n master-station)"
//! ```
//!
//! Nothing is asserted (docs/ARCHITECTURE.md#testing): it prints figures.

#[path = "../../tools/bench/host.rs"]
mod host;
use host::{loadavg, machine, schedstat_ns, thread_cpu_ns};
use std::path::PathBuf;
use std::thread;
use std::time::{Duration, Instant};

use teleop_station::{RealtimePolicy, StationClock, Ticker, REALTIME_SPIN_MARGIN, SPIN_MARGIN};

const PERIOD: Duration = Duration::from_millis(1);
const TARGET_P99_US: f64 = 100.0;
const TARGET_P999_US: f64 = 300.0;
const TARGET_CPU_SHARE: f64 = 0.15;

/// How a row's loop waits and what it does per tick, and its SCHED_FIFO priority if any.
#[derive(Debug, Clone, Copy)]
enum Row {
    SleepOnly {
        fifo: Option<u8>,
    },
    Ticker {
        work: Duration,
        fifo: Option<u8>,
        margin: Duration,
    },
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| -> Option<&str> {
        let i = args.iter().position(|a| a == flag)?;
        Some(args.get(i + 1).map(String::as_str).unwrap_or(""))
    };
    let number = |flag: &str, default: u64| -> u64 {
        value(flag).map_or(default, |v| {
            v.parse().unwrap_or_else(|_| {
                eprintln!("{flag} {v:?}: expected a whole number");
                std::process::exit(2)
            })
        })
    };
    if let Some(pid) = value("--pid") {
        let thread = value("--thread").unwrap_or("haptic-loop");
        let seconds = number("--seconds", 10).max(1);
        measure_thread_of(pid, thread, Duration::from_secs(seconds));
        return;
    }
    let quick = args.iter().any(|a| a == "--quick");
    let rounds = number("--rounds", if quick { 2 } else { 5 }).max(1);
    let ticks = number("--ticks", if quick { 500 } else { 2_000 }).max(2);
    let work = Duration::from_micros(number("--work-us", 50));

    let rt_priority = number("--rt-priority", 80).clamp(1, 99) as u8;
    let ticker = |work, fifo, margin| Row::Ticker { work, fifo, margin };
    let mut rows = vec![
        ("sleep only (OS timer floor)", Row::SleepOnly { fifo: None }),
        ("Ticker, no work", ticker(Duration::ZERO, None, SPIN_MARGIN)),
        ("Ticker + work", ticker(work, None, SPIN_MARGIN)),
    ];
    // The same under SCHED_FIFO, where permitted (root or CAP_SYS_NICE), through the
    // stations' own policy.
    let fifo_ok = thread::spawn(move || set_fifo(rt_priority).is_ok())
        .join()
        .unwrap_or(false);
    let fifo = Some(rt_priority);
    if fifo_ok {
        rows.push(("sleep only, SCHED_FIFO", Row::SleepOnly { fifo }));
        rows.push((
            "Ticker, no work, SCHED_FIFO",
            ticker(Duration::ZERO, fifo, SPIN_MARGIN),
        ));
        rows.push(("Ticker + work, SCHED_FIFO", ticker(work, fifo, SPIN_MARGIN)));
        rows.push((
            "[realtime] loop + work",
            ticker(work, fifo, REALTIME_SPIN_MARGIN),
        ));
    } else {
        println!("(no SCHED_FIFO permission: the real-time rows are left out)");
    }
    println!(
        "loop period: {rounds} rounds × {ticks} ticks per row at 1 kHz, spin margin {} µs \
         ({} µs in the [realtime] row), work {} µs ({}; load {})",
        SPIN_MARGIN.as_micros(),
        REALTIME_SPIN_MARGIN.as_micros(),
        work.as_micros(),
        machine(),
        loadavg()
    );
    let mut results: Vec<Run> = rows.iter().map(|_| Run::default()).collect();
    for round in 0..rounds as usize {
        for k in 0..rows.len() {
            let r = (k + round) % rows.len();
            let row = rows[r].1;
            let run = thread::Builder::new()
                .name("bench-loop".into())
                .spawn(move || run_loop(row, ticks))
                .expect("spawn the loop thread")
                .join()
                .expect("the loop thread");
            results[r].absorb(run);
        }
    }
    println!("load after: {}", loadavg());
    println!(
        "\n{:<30} {:>6} {:>8} {:>8} {:>9} {:>8} {:>10} {:>9} {:>6}",
        "loop", "ticks", "p50 µs", "p99 µs", "p99.9 µs", "max µs", "late p99", "CPU", "skips"
    );
    for ((name, _), r) in rows.iter().zip(&results) {
        println!(
            "{name:<30} {:>6} {:>8.1} {:>8.1} {:>9.1} {:>8.1} {:>10.1} {:>8.1}% {:>6}",
            r.error_ns.len(),
            quantile_us(&r.error_ns, 0.50),
            quantile_us(&r.error_ns, 0.99),
            quantile_us(&r.error_ns, 0.999),
            quantile_us(&r.error_ns, 1.0),
            quantile_us(&r.late_ns, 0.99),
            100.0 * r.cpu_share(),
            r.skipped,
        );
    }
    let verdict = |ok: bool| if ok { "met" } else { "MISSED" };
    println!();
    for (i, (label, _)) in rows.iter().enumerate().skip(1) {
        let r = &results[i];
        let (p99, p999, cpu) = (
            quantile_us(&r.error_ns, 0.99),
            quantile_us(&r.error_ns, 0.999),
            r.cpu_share(),
        );
        println!(
            "{label}: p99 {p99:.0} µs (≤ {TARGET_P99_US}: {}), p99.9 {p999:.0} µs (≤ \
             {TARGET_P999_US}: {}), CPU {:.1} % (≤ {:.0} %: {})",
            verdict(p99 <= TARGET_P99_US),
            verdict(p999 <= TARGET_P999_US),
            100.0 * cpu,
            100.0 * TARGET_CPU_SHARE,
            verdict(cpu <= TARGET_CPU_SHARE)
        );
    }
    let floor = &results[0];
    let (floor_p99, floor_p999) = (
        quantile_us(&floor.error_ns, 0.99),
        quantile_us(&floor.error_ns, 0.999),
    );
    println!(
        "baseline (sleep only): p99 {floor_p99:.0} µs, p99.9 {floor_p999:.0} µs, CPU {:.1} %",
        100.0 * floor.cpu_share()
    );
    // Issue 13, without SCHED_FIFO: the station's loop (Ticker + work) within 1.2 × the
    // baseline's p99.
    let plain = quantile_us(&results[2].error_ns, 0.99);
    println!(
        "without SCHED_FIFO: Ticker + work p99 / baseline p99 = {plain:.0} / {floor_p99:.0} = \
         {:.2} (≤ 1.2: {})",
        plain / floor_p99,
        verdict(plain <= 1.2 * floor_p99)
    );
    if let (Some(base), Some(rt)) = (
        rows.iter().position(|r| r.0 == "sleep only, SCHED_FIFO"),
        rows.iter().position(|r| r.0 == "[realtime] loop + work"),
    ) {
        let (base, rt) = (&results[base], &results[rt]);
        let (b99, b999) = (
            quantile_us(&base.error_ns, 0.99),
            quantile_us(&base.error_ns, 0.999),
        );
        let (r99, r999, cpu) = (
            quantile_us(&rt.error_ns, 0.99),
            quantile_us(&rt.error_ns, 0.999),
            rt.cpu_share(),
        );
        println!(
            "wake-up latency under SCHED_FIFO (sleep only, late): p99 {:.0} µs, p99.9 {:.0} µs, \
             max {:.0} µs; the [realtime] spin margin is {} µs",
            quantile_us(&base.late_ns, 0.99),
            quantile_us(&base.late_ns, 0.999),
            quantile_us(&base.late_ns, 1.0),
            REALTIME_SPIN_MARGIN.as_micros()
        );
        let baseline_meets = b99 <= TARGET_P99_US && b999 <= TARGET_P999_US;
        let rt_meets = r99 <= TARGET_P99_US && r999 <= TARGET_P999_US;
        println!(
            "with SCHED_FIFO: [realtime] loop p99 {r99:.0} / p99.9 {r999:.0} µs (ratio to the \
             baseline under SCHED_FIFO, p99 {b99:.0} / p99.9 {b999:.0} µs: {:.2} / {:.2}); \
             the baseline {} the targets, the loop {} them ({}); CPU {:.1} % (≤ {:.0} %: {})",
            r99 / b99,
            r999 / b999,
            if baseline_meets { "meets" } else { "misses" },
            if rt_meets { "meets" } else { "misses" },
            verdict(rt_meets || !baseline_meets),
            100.0 * cpu,
            100.0 * TARGET_CPU_SHARE,
            verdict(cpu <= TARGET_CPU_SHARE)
        );
    }
}

/// Period errors, lateness and CPU time of one or more runs of a row.
#[derive(Debug, Default)]
struct Run {
    error_ns: Vec<u64>,
    late_ns: Vec<u64>,
    skipped: u64,
    cpu_ns: u64,
    wall_ns: u64,
}

impl Run {
    fn absorb(&mut self, other: Run) {
        self.error_ns.extend(other.error_ns);
        self.late_ns.extend(other.late_ns);
        self.skipped += other.skipped;
        self.cpu_ns += other.cpu_ns;
        self.wall_ns += other.wall_ns;
    }

    fn cpu_share(&self) -> f64 {
        self.cpu_ns as f64 / self.wall_ns.max(1) as f64
    }
}

/// Runs `ticks` ticks of `row` on the calling thread.
fn run_loop(row: Row, ticks: u64) -> Run {
    let (fifo, margin) = match row {
        Row::SleepOnly { fifo } => (fifo, SPIN_MARGIN),
        Row::Ticker { fifo, margin, .. } => (fifo, margin),
    };
    if let Some(priority) = fifo {
        set_fifo(priority).expect("SCHED_FIFO was permitted a moment ago");
    }
    let mut run = Run::default();
    let clock = StationClock::start();
    let mut ticker = Ticker::at_rate(clock, 1.0 / PERIOD.as_secs_f64()).with_spin_margin(margin);
    let start = Instant::now() + PERIOD;
    let cpu_before = thread_cpu_ns();
    let wall = Instant::now();
    let mut last: Option<Instant> = None;
    for k in 0..ticks {
        let (woke, late_ns) = match row {
            Row::SleepOnly { .. } => {
                let deadline = start + PERIOD * k as u32;
                let now = Instant::now();
                if deadline > now {
                    thread::sleep(deadline - now);
                }
                let woke = Instant::now();
                (woke, ns(woke.saturating_duration_since(deadline)))
            }
            Row::Ticker { work, .. } => {
                let tick = ticker.wait();
                let woke = Instant::now();
                run.skipped += tick.skipped;
                let due = clock.instant_at(tick.due_us);
                if !work.is_zero() {
                    while woke.elapsed() < work {
                        std::hint::spin_loop();
                    }
                }
                (woke, ns(woke.saturating_duration_since(due)))
            }
        };
        if let Some(prev) = last {
            run.error_ns.push(ns(woke - prev).abs_diff(ns(PERIOD)));
        }
        run.late_ns.push(late_ns);
        last = Some(woke);
    }
    run.cpu_ns = thread_cpu_ns().saturating_sub(cpu_before);
    run.wall_ns = ns(wall.elapsed());
    run
}

/// Puts the calling thread under SCHED_FIFO at `priority`, as `[realtime]` does (the
/// stations' [`RealtimePolicy`], without the CPU pin or the memory lock).
fn set_fifo(priority: u8) -> Result<(), teleop_deadline::RealtimeError> {
    RealtimePolicy {
        priority,
        cpu: None,
        lock_memory: false,
    }
    .apply_to_current_thread()
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// The `q` quantile (nearest rank) of `v`, µs; NaN when empty.
fn quantile_us(v: &[u64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_unstable();
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1] as f64 / 1_000.0
}

/// Prints the CPU share of thread `name` of process `pid` over `over`.
fn measure_thread_of(pid: &str, name: &str, over: Duration) {
    let tasks = PathBuf::from(format!("/proc/{pid}/task"));
    let Ok(entries) = std::fs::read_dir(&tasks) else {
        eprintln!(
            "--pid {pid:?}: no {} (is the process running?)",
            tasks.display()
        );
        std::process::exit(2)
    };
    let task = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|t| std::fs::read_to_string(t.join("comm")).is_ok_and(|c| c.trim() == name));
    let Some(task) = task else {
        eprintln!("--thread {name:?}: process {pid} has no thread of that name");
        std::process::exit(2)
    };
    let stat = task.join("schedstat");
    let (Some(before), wall) = (schedstat_ns(&stat), Instant::now()) else {
        eprintln!("cannot read {}", stat.display());
        std::process::exit(2)
    };
    thread::sleep(over);
    let Some(after) = schedstat_ns(&stat) else {
        eprintln!("{} vanished during the measurement", stat.display());
        std::process::exit(2)
    };
    let share = (after - before) as f64 / ns(wall.elapsed()) as f64;
    println!(
        "thread {name} of process {pid}: {:.1} % of a core over {:.1} s (≤ {:.0} %: {})",
        100.0 * share,
        over.as_secs_f64(),
        100.0 * TARGET_CPU_SHARE,
        if share <= TARGET_CPU_SHARE {
            "met"
        } else {
            "MISSED"
        }
    );
}
