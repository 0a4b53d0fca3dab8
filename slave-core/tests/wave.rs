//! Wave mode at the slave: the robot is given the wave-derived velocity as a velocity command
//! (the target's own rate), the received u is box-averaged, and the drift correction fades
//! with the master port's energy the u carries.

mod common;

use common::Rig;
use teleop_control::wave::WaveTransform;
use teleop_slave_core::{SlaveConfig, SlaveCore, SlaveSample};
use teleop_wire::{encode, Message, Mode, SessionCore, WaveDirection, WaveVariable};

fn rig(mode: Mode) -> Rig {
    let mut r = Rig::new();
    r.core = SlaveCore::new(
        SlaveConfig {
            mode,
            ..SlaveConfig::default()
        },
        common::SESSION,
    )
    .unwrap();
    r
}

/// A wave u from the master at `now_us`, with its position and port energy.
fn send_u(r: &mut Rig, now_us: u64, u: f64, x_m_mm: f64, energy_mj: f64) {
    let env = r.seq.wrap(
        now_us,
        Message::WaveVariable(WaveVariable {
            direction: WaveDirection::U,
            value: u,
            integral: energy_mj,
            x_mm: x_m_mm,
            b_n_s_mm: 0.02,
        }),
    );
    r.core.handle_datagram(now_us, &encode(&env));
}

/// One 5 ms sample with five 1 kHz u's before it; returns (target, velocity command).
fn wave_tick(r: &mut Rig, k: u64, us: [f64; 5], x_m_mm: f64, energy_mj: f64) -> (f64, f64) {
    let t0 = k * 5000;
    for (i, &u) in us.iter().enumerate() {
        send_u(r, t0 + i as u64 * 1000, u, x_m_mm, energy_mj);
    }
    r.core.handle_sample(
        t0 + 4000,
        SlaveSample {
            x_mm: r.x_mm,
            xdot_mm_s: 0.0,
            force_n: r.force_n,
        },
    );
    let a = r.core.poll_actuation().unwrap();
    while r.core.poll_transmit().is_some() {}
    r.x_mm = a.x_target_mm;
    (a.x_target_mm, a.xdot_mm_s)
}

#[test]
fn the_robot_is_given_the_box_averaged_wave_velocity() {
    let w = WaveTransform::new(0.02).unwrap();
    let mut r = rig(Mode::Wave);
    // Free space, the master at the slave (no drift): ẋ = √(2b) ū / (2b), ū the mean of the
    // five u's since the last sample — not the newest.
    let us = [0.2, 0.4, 0.6, 0.8, 1.0];
    let mut last = (0.0, 0.0);
    for k in 0..4 {
        let x = r.x_mm;
        last = wave_tick(&mut r, k, us, x, 0.0);
    }
    let want = w.slave_velocity(0.6, 0.0);
    assert!((last.1 - want).abs() < 1e-6, "{} vs {want}", last.1);
    // The target moves at the commanded velocity.
    let before = r.x_mm;
    let (t, v) = wave_tick(&mut r, 4, us, before, 0.0);
    assert!((t - before - v * 0.005).abs() < 1e-9);
    // With a force measured, it enters the velocity: ẋ = (√(2b) u − F)/(2b).
    r.force_n = 0.5;
    let x = r.x_mm;
    let (_, v) = wave_tick(&mut r, 5, [0.6; 5], x, 0.0);
    assert!((v - w.slave_velocity(0.6, 0.5)).abs() < 1e-6, "{v}");
}

#[test]
fn the_drift_correction_fades_with_the_master_port_energy() {
    // The master 5 mm deeper than the slave, u = 0, no force: only the drift moves it.
    let run = |energy_mj: f64| {
        let mut r = rig(Mode::Wave);
        let mut v = 0.0;
        for k in 0..3 {
            let x_m = r.x_mm + 5.0;
            v = wave_tick(&mut r, k, [0.0; 5], x_m, energy_mj).1;
        }
        v
    };
    let cfg = SlaveConfig::default();
    let full = run(2.0 * cfg.wave_drift_budget_mj);
    assert!(
        (full - cfg.wave_drift_gain_per_s * 5.0).abs() < 1e-9,
        "{full}"
    );
    let half = run(0.5 * cfg.wave_drift_budget_mj);
    assert!((half - 0.5 * full).abs() < 1e-9, "{half}");
    assert_eq!(
        run(0.0),
        0.0,
        "nothing absorbed at the master: no correction"
    );
    assert_eq!(run(-1.0), 0.0);
}

#[test]
fn other_modes_give_no_velocity_command() {
    let mut r = rig(Mode::Hc);
    for k in 0..20 {
        r.command(k * 5000, 2.0);
        r.core.handle_sample(
            k * 5000,
            SlaveSample {
                x_mm: r.x_mm,
                xdot_mm_s: 0.0,
                force_n: 0.0,
            },
        );
        let a = r.core.poll_actuation().unwrap();
        assert_eq!(a.xdot_mm_s, 0.0);
        r.x_mm = a.x_target_mm;
    }
    assert!(r.x_mm > 0.5, "it followed the commands: {}", r.x_mm);
}
