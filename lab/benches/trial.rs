//! A 60-s virtual-time trial's time, beside the old integration in the same run.
//!
//! The slave's physics runs at the force sensor's 10 kHz: 600 000 sub-steps per 60-s trial,
//! each a contact-law evaluation, a sensor sample and a robot step. The contact laws now take
//! their transcendental functions from a cache (`teleop_sim::environment::transcendental`); the
//! baseline is the same trial with every one of them exact (`TrialConfig::reference_physics`,
//! the integration before issue 13), run interleaved with it so the machine's load falls on
//! both alike. Rows:
//!
//! 1. **trial** (`hc`, 300 ms, `foam`, seed 1, 60 s — `teleop-lab run`'s default): wall and
//!    thread-CPU time of `trial::run`, median over the rounds, cached vs reference, and the
//!    summaries of both side by side (they must agree within the trial's noise);
//! 2. **sub-steps**: the slave's world alone (`SlaveWorld`, robot + material + sensor) over
//!    60 s of a palpation-like target, ns per 10 kHz sub-step, for `foam` and `tissue`;
//! 3. **allocations**: heap allocations (a counting global allocator) per master tick over a
//!    whole trial, and over the slave world's 12 000 ticks (0 expected).
//!
//! ```text
//! cargo bench -p teleop-lab --bench trial               # 9 rounds
//! cargo bench -p teleop-lab --bench trial -- --quick    # 3 rounds
//! cargo bench -p teleop-lab --bench trial -- --rounds 21
//! ```
//!
//! Nothing is asserted (docs/ARCHITECTURE.md#testing): it prints figures. Target (issue 13):
//! a 60-s trial ≤ 30 ms median on one core.

#[path = "../../tools/bench/counting_alloc.rs"]
mod counting_alloc;
#[path = "../../tools/bench/host.rs"]
mod host;

use counting_alloc::allocations;
use std::time::Instant;

use host::{loadavg, machine, thread_cpu_ns};
use teleop_lab::summary::TrialSummary;
use teleop_lab::trial::{self, EnvChoice, TrialConfig};
use teleop_sim::environment::Environment;
use teleop_sim::operator::OperatorKind;
use teleop_sim::robot::{RobotConfig, SlaveRobot};
use teleop_sim::sensor::{ForceSensor, SensorConfig};
use teleop_sim::world::SlaveWorld;
use teleop_wire::Mode;

const TARGET_MS: f64 = 30.0;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn config(reference: bool) -> TrialConfig {
    let env = EnvChoice::load("foam").expect("preset");
    let mut cfg = TrialConfig::new(Mode::Hc, 300.0, env, OperatorKind::Palpation, 1);
    cfg.reference_physics = reference;
    cfg
}

/// One trial: (wall ms, thread CPU ms, summary).
fn time_trial(cfg: &TrialConfig) -> (f64, f64, TrialSummary) {
    let cpu0 = thread_cpu_ns();
    let t0 = Instant::now();
    let out = trial::run(cfg).expect("trial runs");
    let wall = t0.elapsed().as_secs_f64() * 1e3;
    let cpu = (thread_cpu_ns() - cpu0) as f64 * 1e-6;
    (wall, cpu, trial::summarize(cfg, &out, wall))
}

/// The slave's world alone over 60 s: 12 000 ticks of 5 ms under a palpation-like target
/// (in to 6 mm, ±1.5 mm strokes at 1 Hz); returns (ns per sub-step, allocations after the
/// first tick, the last reading).
fn time_world(env: &str, reference: bool) -> (f64, u64, f64) {
    let mut env = Environment::preset(env).expect("preset");
    env.set_reference_physics(reference);
    let robot = SlaveRobot::new(RobotConfig::default()).expect("robot");
    let sensor = ForceSensor::new(SensorConfig::default(), 5).expect("sensor");
    let mut w = SlaveWorld::new(env, robot, sensor, 0);
    let ticks = 12_000u64;
    let mut last = w.sample(5_000).force_n;
    let a0 = allocations();
    let t0 = Instant::now();
    for k in 2..=ticks {
        let t_s = k as f64 * 5e-3;
        let target = (t_s * 1.5).min(6.0) + 1.5 * (2.0 * std::f64::consts::PI * t_s).sin();
        w.actuate(target, 0.0);
        last = w.sample(k * 5_000).force_n;
    }
    let ns = t0.elapsed().as_nanos() as f64 / ((ticks - 1) * 50) as f64;
    (ns, allocations() - a0, last)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let rounds = args
        .iter()
        .position(|a| a == "--rounds")
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse::<usize>().unwrap_or_else(|_| {
                eprintln!("--rounds {v:?}: expected a whole number");
                std::process::exit(2)
            })
        })
        .unwrap_or(if quick { 3 } else { 9 })
        .max(1);

    println!("# trial bench: {}", machine());
    println!("load average at start: {}", loadavg());
    println!("trial: hc, 300 ms one-way, foam, palpation, seed 1, 60 s; {rounds} rounds, rotating order\n");

    let cached = config(false);
    let reference = config(true);
    // Warm-up: one of each (page faults, caches).
    let (_, _, s_cached) = time_trial(&cached);
    let (_, _, s_ref) = time_trial(&reference);
    let (mut wall_c, mut cpu_c, mut wall_r, mut cpu_r) = (vec![], vec![], vec![], vec![]);
    for round in 0..rounds {
        let order = if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for is_ref in order {
            let cfg = if is_ref { &reference } else { &cached };
            let (w, c, _) = time_trial(cfg);
            if is_ref {
                wall_r.push(w);
                cpu_r.push(c);
            } else {
                wall_c.push(w);
                cpu_c.push(c);
            }
        }
    }
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let (mc, mr) = (median(&mut wall_c), median(&mut wall_r));
    let (cc, cr) = (median(&mut cpu_c), median(&mut cpu_r));
    println!("| 60-s trial | wall median (min) ms | thread CPU median ms |");
    println!("|---|---|---|");
    println!(
        "| reference (every transcendental exact; the baseline) | {mr:.1} ({:.1}) | {cr:.1} |",
        min(&wall_r)
    );
    println!(
        "| cached contact-law functions (the default) | {mc:.1} ({:.1}) | {cc:.1} |",
        min(&wall_c)
    );
    println!(
        "\nratio cached / reference: wall {:.3}, CPU {:.3}; target ≤ {TARGET_MS} ms: {} ({:+.1} ms)",
        mc / mr,
        cc / cr,
        if mc <= TARGET_MS { "met" } else { "MISSED" },
        mc - TARGET_MS
    );

    println!("\n| summary field | reference | cached |");
    println!("|---|---|---|");
    let rows = [
        (
            "prediction_rmse_palpation_n",
            s_ref.prediction_rmse_palpation_n,
            s_cached.prediction_rmse_palpation_n,
        ),
        (
            "estimation_rmse_n",
            s_ref.estimation_rmse_n,
            s_cached.estimation_rmse_n,
        ),
        ("max_force_n", s_ref.max_force_n, s_cached.max_force_n),
        (
            "rms_speed_mm_s",
            s_ref.rms_speed_mm_s,
            s_cached.rms_speed_mm_s,
        ),
        (
            "energy_absorbed_mj",
            s_ref.energy_absorbed_mj,
            s_cached.energy_absorbed_mj,
        ),
        (
            "passivity_min_mj",
            s_ref.passivity_min_mj,
            s_cached.passivity_min_mj,
        ),
        (
            "uplink_packets_per_s",
            s_ref.uplink_packets_per_s,
            s_cached.uplink_packets_per_s,
        ),
    ];
    for (name, r, c) in rows {
        println!("| {name} | {r} | {c} |");
    }

    println!("\n| slave world alone, 60 s (600 000 sub-steps) | reference ns/sub-step | cached ns/sub-step | ratio | allocations after tick 1 |");
    println!("|---|---|---|---|---|");
    for env in ["foam", "tissue"] {
        let (mut ns_r, mut ns_c) = (vec![], vec![]);
        let mut allocs = 0;
        let (mut last_r, mut last_c) = (0.0, 0.0);
        for _ in 0..rounds.min(5) {
            let (n, a, f) = time_world(env, true);
            ns_r.push(n);
            allocs += a;
            last_r = f;
            let (n, a, f) = time_world(env, false);
            ns_c.push(n);
            allocs += a;
            last_c = f;
        }
        let (r, c) = (median(&mut ns_r), median(&mut ns_c));
        println!(
            "| {env} (last reading {last_r} / {last_c} N) | {r:.1} | {c:.1} | {:.3} | {allocs} |",
            c / r
        );
    }

    let a0 = allocations();
    let out = trial::run(&cached).expect("trial runs");
    let allocs = allocations() - a0;
    let master_ticks = out.records.master.len() as f64;
    println!(
        "\nallocations over one whole cached trial: {allocs} ({:.2} per master tick, {} master + {} slave ticks)",
        allocs as f64 / master_ticks,
        out.records.master.len(),
        out.records.slave.len()
    );
    println!("load average at end: {}", loadavg());
}
