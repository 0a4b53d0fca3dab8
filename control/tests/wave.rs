//! Wave variables are passive for any constant delay: a property test over random delays,
//! operator motions and tissues, with the impedance-matched slave of `control::wave`.

use proptest::prelude::*;
use std::collections::VecDeque;
use teleop_control::wave::WaveTransform;

/// Runs `n` steps of 1 ms: the master moves along `x_m(t)`, the channel delays u and v by
/// `delay` steps each way, and the slave integrates its velocity command into an elastic
/// tissue of stiffness `k` N/mm (surface at 0). Returns the running minimum of the energy put in at the master port.
fn run(b: f64, delay: usize, k: f64, motion: &[(f64, f64, f64)], n: usize) -> (f64, f64) {
    let w = WaveTransform::new(b).unwrap();
    let dt = 1e-3;
    let mut down: VecDeque<f64> = std::iter::repeat_n(0.0, delay).collect();
    let mut up: VecDeque<f64> = std::iter::repeat_n(0.0, delay).collect();
    let (mut x_s, mut e, mut e_min, mut f_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let t = i as f64 * dt;
        let xdot_m: f64 = motion
            .iter()
            .map(|(a, f, ph)| {
                a * std::f64::consts::TAU * f * (std::f64::consts::TAU * f * t + ph).cos()
            })
            .sum();
        // Master port: render from the v that arrived, send u.
        let v_m = up.pop_front().unwrap_or(0.0);
        let f_m = w.master_force(xdot_m, v_m);
        down.push_back(w.master_u(xdot_m, f_m));
        // Slave port: the tissue force at the current position, the matched wave back.
        let u_s = down.pop_front().unwrap_or(0.0);
        let f_s = if x_s > 0.0 { k * x_s } else { 0.0 };
        let xdot_s = w.slave_velocity(u_s, f_s);
        up.push_back(w.slave_v(f_s));
        x_s += xdot_s * dt;
        e += f_m * xdot_m * dt;
        e_min = e_min.min(e);
        f_max = f_max.max(f_m.abs());
    }
    (e_min, f_max)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_master_port_never_gives_back_more_than_it_received(
        b in 0.005f64..0.2,
        delay in 0usize..2000,
        k in 0.05f64..1.0,
        a1 in 0.5f64..4.0, f1 in 0.2f64..2.0, p1 in 0.0f64..std::f64::consts::TAU,
        a2 in 0.0f64..2.0, f2 in 0.5f64..3.0, p2 in 0.0f64..std::f64::consts::TAU,
    ) {
        let (e_min, f_max) = run(b, delay, k, &[(a1, f1, p1), (a2, f2, p2)], 6000);
        // Passive to rounding: no energy leaves the master port that was not put in.
        prop_assert!(e_min >= -1e-9 * (1.0 + f_max), "E min = {e_min} mJ (b {b}, delay {delay} ms)");
    }
}

#[test]
fn an_unmatched_slave_echoes_every_round_trip() {
    // The same loop with the textbook unmatched slave (ẋ = (√(2b)u − F)/b, v = u − √(2/b)F)
    // rings at 1/(4T); this is what the matched termination removes.
    let b = 0.05;
    let delay = 300;
    let mut down: VecDeque<f64> = std::iter::repeat_n(0.0, delay).collect();
    let mut up: VecDeque<f64> = std::iter::repeat_n(0.0, delay).collect();
    let w = WaveTransform::new(b).unwrap();
    let mut f_last = Vec::new();
    for i in 0..4000 {
        let xdot_m = if i < 200 { 10.0 } else { 0.0 };
        let v_m = up.pop_front().unwrap();
        let f_m = w.master_force(xdot_m, v_m);
        down.push_back(w.master_u(xdot_m, f_m));
        let u_s = down.pop_front().unwrap();
        up.push_back(u_s); // free space, unmatched: v = u
        f_last.push(f_m);
    }
    // A stylus that stopped long ago still feels force echoes, every round trip.
    let late: f64 = f_last[3000..].iter().map(|f| f.abs()).fold(0.0, f64::max);
    assert!(late > 0.1, "echo {late}");
}
