//! Wave mode at the master: the passivity controller cuts the wave force that would give the
//! hand back more than the port absorbed, and u carries the force rendered and the port's
//! energy downstream.

mod common;

use common::sent;
use teleop_control::wave::WaveTransform;
use teleop_master_core::{DeviceSample, MasterConfig, MasterCore};
use teleop_wire::{
    encode, Message, Mode, SeqCounter, SessionCore, SessionId, WaveDirection, WaveVariable,
};

/// Presses in at 10 mm/s for `press_ms`, then pulls out at 10 mm/s, while the slave's v says
/// a constant 2 N (a delayed force that outlasts the press). Returns per tick (velocity,
/// rendered force) and the u's sent.
fn run(press_ms: u64, ms: u64) -> (Vec<(f64, f64)>, Vec<WaveVariable>) {
    let mut c = MasterCore::new(
        MasterConfig {
            mode: Mode::Wave,
            ..MasterConfig::default()
        },
        SessionId(1),
    )
    .unwrap();
    let w = WaveTransform::new(c.config().wave_b).unwrap();
    let mut seq = SeqCounter::default();
    let (mut x, mut out, mut us) = (0.0, Vec::new(), Vec::new());
    for i in 0..ms {
        let t = i * 1000;
        if i % 5 == 0 {
            let v = Message::WaveVariable(WaveVariable {
                direction: WaveDirection::V,
                value: w.slave_v(2.0),
                integral: 0.0,
                x_mm: 0.0,
                b_n_s_mm: w.b,
            });
            c.handle_datagram(t, &encode(&seq.wrap(t, v)));
        }
        let xdot = if i < press_ms { 10.0 } else { -10.0 };
        x += xdot * 1e-3;
        c.handle_device(
            t,
            DeviceSample {
                x_mm: x,
                xdot_mm_s: xdot,
            },
        );
        let f = c.poll_force().unwrap().rendered_n;
        out.push((xdot, f));
        us.extend(sent(&mut c).into_iter().filter_map(|m| match m {
            Message::WaveVariable(u) if u.direction == WaveDirection::U => Some(u),
            _ => None,
        }));
    }
    (out, us)
}

#[test]
fn the_wave_force_never_returns_more_than_the_port_absorbed() {
    let (ticks, us) = run(600, 1600);
    // The books the controller keeps, at the test's exact velocity: E = Σ F ẋ Δt.
    let (mut e, mut e_min) = (0.0f64, 0.0f64);
    for &(xdot, f) in &ticks {
        e += f * xdot * 1e-3;
        e_min = e_min.min(e);
    }
    // (The books integrate the power by the trapezoidal rule: half a tick behind.)
    assert!(e_min >= -0.005, "E min {e_min} mJ");
    // It rendered the force while the hand pressed, and cut it once the hand had taken back
    // what it put in.
    let pressing = ticks[300].1;
    assert!(pressing > 1.5, "{pressing} N while pressing");
    let late = ticks.last().unwrap().1;
    assert!(late < 0.1, "{late} N once the absorbed energy is spent");
    // u is the wave of the force rendered, and carries the port's energy.
    let w = WaveTransform::new(0.02).unwrap();
    let u = us[300];
    assert!((u.value - w.master_u(10.0, ticks[300].1)).abs() < 1e-9);
    assert!(
        u.integral > 0.5,
        "the port's energy after 0.3 s of pressing: {}",
        u.integral
    );
}
