//! The energy tank at the master port, in closed loop with a hand: whatever the estimate does
//! (random stiffness, damping, exponent and surface, arriving late), however the hand strokes,
//! the port never returns more than 0.05 mJ beyond what it absorbed — E(t) = Σ F·Δx at the
//! true stylus, as the lab measures it.

mod common;

use common::slave_hello;
use proptest::prelude::*;
use teleop_master_core::{DeviceSample, MasterConfig, MasterCore};
use teleop_wire::{
    encode, ContactParams, Message, Mode, ParameterUpdate, SeqCounter, SessionCore, SessionId,
};

/// The Phantom Omni's encoder count, mm.
const COUNT_MM: f64 = 0.055;

/// A hand holding the stylus: m ẍ = K_h (x_d − x) + B_h (ẋ_d − ẋ) − F (the lab's soft grasp),
/// integrated in 0.5 ms sub-steps; the intention x_d is a sum of strokes.
struct Hand {
    x: f64,
    v: f64,
}

/// One stroke of the intention: amplitude (mm), frequency (Hz), phase.
type Stroke = (f64, f64, f64);

fn intention(t: f64, depth: f64, strokes: &[Stroke]) -> (f64, f64) {
    let w = |f: f64| 2.0 * std::f64::consts::PI * f;
    let x = depth
        + strokes
            .iter()
            .map(|&(a, f, ph)| a * (w(f) * t + ph).sin())
            .sum::<f64>();
    let v = strokes
        .iter()
        .map(|&(a, f, ph)| a * w(f) * (w(f) * t + ph).cos())
        .sum::<f64>();
    (x, v)
}

impl Hand {
    fn step(&mut self, dt: f64, x_d: f64, v_d: f64, f_felt: f64) {
        let (k_h, b_h, m) = (0.3, 0.008, 0.25e-3);
        for _ in 0..2 {
            let h = dt / 2.0;
            let f = k_h * (x_d - self.x) + b_h * (v_d - self.v) - f_felt;
            self.v += f / m * h;
            self.x += self.v * h;
        }
    }
}

/// One estimate the slave publishes: (time ms, K, B, n, surface mm), HC.
type Estimate = (u64, f64, f64, f64, f64);

/// Runs `ms` ticks; returns the running minimum of E(t) at the true stylus (mJ) and the final
/// tank level.
fn run(
    estimates: &[Estimate],
    delay_ms: u64,
    depth: f64,
    strokes: &[Stroke],
    quantised: bool,
    ms: u64,
) -> (f64, f64) {
    let mut core = MasterCore::new(
        MasterConfig {
            mode: Mode::Hc,
            ..MasterConfig::default()
        },
        SessionId(1),
    )
    .unwrap();
    let mut seq = SeqCounter::default();
    core.handle_stream(0, &encode(&seq.wrap(0, slave_hello())));
    let mut hand = Hand { x: -5.0, v: 0.0 };
    let mut history: Vec<f64> = Vec::new();
    let (mut e, mut e_min, mut felt, mut x_prev) = (0.0f64, 0.0f64, 0.0f64, hand.x);
    let mut next = 0;
    for i in 0..ms {
        let t_us = i * 1000;
        let t = i as f64 * 1e-3;
        // The estimates in force `delay_ms` ago, one datagram every 5 ms (newest wins).
        while next + 1 < estimates.len() && estimates[next + 1].0 + delay_ms <= i {
            next += 1;
        }
        if i % 5 == 0 && estimates[next].0 + delay_ms <= i {
            let (_, k, b, n, s) = estimates[next];
            let update = Message::ParameterUpdate(ParameterUpdate {
                params: ContactParams::Hc { k, b, n },
                surface_mm: s,
                lambda: 0.99,
                e_est_n: 0.01,
                confidence: 0.95,
                valid: true,
                sample_us: t_us,
            });
            core.handle_datagram(t_us, &encode(&seq.wrap(t_us, update)));
        }
        if i > 0 {
            // The intention ramps from −5 mm to the stroke centre over the first second.
            let (xd, vd) = intention(t, depth, strokes);
            let ramp = (t / 1.0).min(1.0);
            hand.step(1e-3, -5.0 + ramp * (xd + 5.0), ramp * vd, felt);
        }
        // The work of the force felt over the last tick, at the true stylus.
        e += felt * (hand.x - x_prev);
        e_min = e_min.min(e);
        x_prev = hand.x;
        let x_read = if quantised {
            COUNT_MM * (hand.x / COUNT_MM).round()
        } else {
            hand.x
        };
        history.push(x_read);
        let back = history.len().min(11) - 1;
        let v_read = if back == 0 {
            0.0
        } else {
            (x_read - history[history.len() - 1 - back]) / (back as f64 * 1e-3)
        };
        core.handle_device(
            t_us,
            DeviceSample {
                x_mm: x_read,
                xdot_mm_s: if quantised { v_read } else { hand.v },
            },
        );
        felt = core.poll_force().unwrap().rendered_n.clamp(-3.3, 3.3);
        while core.poll_transmit().is_some() {}
    }
    (e_min, core.status(ms * 1000).tank_mj)
}

fn estimate() -> impl Strategy<Value = (f64, f64, f64, f64)> {
    (0.05f64..1.0, 0.0f64..0.02, 1.0f64..2.6, -1.0f64..3.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn the_port_never_returns_more_than_005_mj_beyond_what_it_absorbed(
        first in estimate(),
        changes in prop::collection::vec((50u64..9000, estimate()), 0..12),
        delay_ms in prop::sample::select(vec![0u64, 50, 300, 1000, 2000]),
        depth in 0.5f64..8.0,
        strokes in prop::collection::vec((0.2f64..3.0, 0.3f64..2.5, 0.0f64..6.3), 1..3),
        quantised in any::<bool>(),
    ) {
        let mut estimates: Vec<Estimate> = vec![(0, first.0, first.1, first.2, first.3)];
        let mut changes = changes;
        changes.sort_by_key(|c| c.0);
        estimates.extend(changes.into_iter().map(|(t, (k, b, n, s))| (t, k, b, n, s)));
        let (e_min, _) = run(&estimates, delay_ms, depth, &strokes, quantised, 10_000);
        prop_assert!(e_min >= -0.05, "E(t) fell to {e_min} mJ");
    }
}

#[test]
fn a_stiffer_estimate_under_a_pressed_stylus_is_paid_for_not_given_away() {
    // The estimate doubles its stiffness while the hand presses 4 mm in, then the hand lifts
    // out: without the tank, E(t) falls to −0.12 mJ here.
    let estimates = [(0, 0.2, 0.0, 1.5, 0.0), (3000, 0.4, 0.0, 1.5, 0.0)];
    let (e_min, _) = run(&estimates, 0, 4.0, &[(2.0, 0.3, 0.0)], false, 10_000);
    assert!(e_min >= -0.05, "E(t) fell to {e_min} mJ");
}

#[test]
fn a_slewed_force_falling_behind_a_fast_lift_is_paid_for_or_dropped() {
    // The minimal case proptest found (tank.proptest-regressions, 2236ddc8…): at 6.38 s a
    // stiffer estimate (n 2.57) empties the tank on the cut, the hand lifts out at 130 mm/s, and
    // the slew limit (0.5 N a tick) holds the force above the falling spring force; each tick's
    // loss deepens the cut, which lowers the spring's force further. Without the slew's lag
    // paid from the tank, E(t) fell to −0.21 mJ (the books: −0.39).
    let estimates = [
        (0, 0.3642368820352972, 0.0, 1.0, 0.0),
        (
            1186,
            0.18089339635398383,
            0.013134004587829864,
            1.9312721965328807,
            2.4977942241417384,
        ),
        (
            5831,
            0.08263631714022253,
            0.0028516336546959824,
            1.0975112175073456,
            0.0,
        ),
        (6326, 0.4172593200842603, 0.0, 2.565870610203216, 0.0),
    ];
    let strokes = [
        (2.227033453953515, 2.4771458705097147, 2.905992770084428),
        (0.9682280260696849, 0.3, 1.2598314860018915),
    ];
    let (e_min, _) = run(&estimates, 50, 3.291854579048515, &strokes, false, 10_000);
    assert!(e_min >= -0.05, "E(t) fell to {e_min} mJ");
}
