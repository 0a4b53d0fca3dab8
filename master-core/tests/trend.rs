//! The model's trend (`teleop_master_core::trend`) in virtual time: on a material that softens
//! while it is palpated, the master renders the force the slave's tool will meet rather than
//! the one its late estimate describes; on a stationary material it changes nothing.
//!
//! The slave is simulated: a Hunt-Crossley material K(t) p^n whose K decays, an estimate that
//! lags it by the estimator's memory (K_est(t) = K(t − L), reported with λ = 1 − Δt/L), and a
//! link of D each way (the updates and the heartbeat echo arrive D after the slave sent them).
//! The prediction error is the master's predicted force at the stylus's depth less the force
//! the slave meets there D later (`docs/ESTIMATION.md`, delay-aware).

mod common;

use common::slave_hello;
use teleop_master_core::{DeviceSample, MasterConfig, MasterCore};
use teleop_wire::{
    encode, ContactParams, Heartbeat, HeartbeatEcho, Message, Mode, ParameterUpdate, SeqCounter,
    SessionCore, SessionId,
};

/// One-way delay, µs.
const D_US: u64 = 300_000;
/// The estimator's lag L, s, and the slave's sample spacing Δt, s.
const LAG_S: f64 = 0.5;
const DT_S: f64 = 0.005;
const N: f64 = 1.5;
const K0: f64 = 0.2;

/// The material's stiffness at slave time `t_s`: decaying with `tau_s` (∞: stationary).
fn k_true(t_s: f64, tau_s: f64) -> f64 {
    K0 * (-t_s.max(0.0) / tau_s).exp()
}

/// The stylus: outside until 0.5 s, pressing in at 10 mm/s to 5 mm, then palpating ±1.5 mm
/// at 1 Hz from 1.5 s on.
fn stylus(t_s: f64) -> DeviceSample {
    if t_s < 0.5 {
        DeviceSample {
            x_mm: -1.0,
            xdot_mm_s: 0.0,
        }
    } else if t_s < 1.1 {
        DeviceSample {
            x_mm: -1.0 + 10.0 * (t_s - 0.5),
            xdot_mm_s: 10.0,
        }
    } else if t_s < 1.5 {
        DeviceSample {
            x_mm: 5.0,
            xdot_mm_s: 0.0,
        }
    } else {
        let w = 2.0 * std::f64::consts::PI;
        DeviceSample {
            x_mm: 5.0 + 1.5 * (w * (t_s - 1.5)).sin(),
            xdot_mm_s: 1.5 * w * (w * (t_s - 1.5)).cos(),
        }
    }
}

/// What a run gives: every tick's (time s, predicted force N, rendered force N, stylus mm).
struct Run {
    ticks: Vec<(f64, f64, f64, f64)>,
}

impl Run {
    /// The mean signed prediction error over the palpation from `from_s`, N: the predicted
    /// force less the force the slave meets at that depth D later.
    fn bias_n(&self, from_s: f64, tau_s: f64) -> f64 {
        let d_s = D_US as f64 / 1e6;
        let e: Vec<f64> = self
            .ticks
            .iter()
            .filter(|(t, _, _, x)| *t >= from_s && *x > 0.0)
            .map(|(t, pred, _, x)| pred - k_true(t + d_s, tau_s) * x.powf(N))
            .collect();
        e.iter().sum::<f64>() / e.len() as f64
    }
}

/// Runs `secs` of palpation against the simulated slave with the material's time constant
/// `tau_s` and the trend `on` or off; `noise` (fraction) perturbs every estimate of K.
fn run(tau_s: f64, on: bool, noise: f64, secs: f64) -> Run {
    let cfg = MasterConfig {
        mode: Mode::Hc,
        reindex: false,
        trend_window_s: if on { 0.5 } else { 0.0 },
        ..MasterConfig::default()
    };
    let mut core = MasterCore::new(cfg, SessionId(1)).unwrap();
    let mut seq = SeqCounter::default();
    core.handle_stream(0, &encode(&seq.wrap(0, slave_hello())));
    // Messages in flight to the master: (arrival µs, bytes, on the stream).
    let mut flight: Vec<(u64, Vec<u8>, bool)> = Vec::new();
    let mut ticks = Vec::new();
    let steps = (secs * 1000.0) as u64;
    for ms in 0..steps {
        let now = ms * 1000;
        let t_s = now as f64 / 1e6;
        // The slave sends an update every 5 ms from 0.2 s on (its clock is the master's).
        if ms >= 200 && ms % 5 == 0 {
            let k_est = k_true(t_s - LAG_S, tau_s)
                * (1.0 + noise * (37.0 * t_s).sin() * (11.0 * t_s).cos());
            let p_ref = 5.0_f64;
            let e_est =
                (k_true(t_s, tau_s) - k_est) * p_ref.powf(N) + noise * 0.2 * (53.0 * t_s).sin();
            let u = Message::ParameterUpdate(ParameterUpdate {
                params: ContactParams::Hc {
                    k: k_est,
                    b: 0.0,
                    n: N,
                },
                surface_mm: 0.0,
                lambda: 1.0 - DT_S / LAG_S,
                e_est_n: e_est,
                confidence: 1.0,
                valid: true,
                sample_us: now,
            });
            flight.push((now + D_US, encode(&seq.wrap(now, u)), false));
        }
        // Due messages first, then the tick.
        flight.sort_by_key(|f| f.0);
        while flight.first().is_some_and(|f| f.0 <= now) {
            let (_, bytes, stream) = flight.remove(0);
            if stream {
                core.handle_stream(now, &bytes);
            } else {
                core.handle_datagram(now, &bytes);
            }
        }
        core.handle_device(now, stylus(t_s));
        let f = core.poll_force().expect("one force per tick");
        ticks.push((t_s, f.predicted_n, f.rendered_n, stylus(t_s).x_mm));
        // The slave answers every heartbeat at once; the echo arrives D later still.
        while let Some(t) = core.poll_transmit() {
            if let Message::Heartbeat(hb) = teleop_wire::decode(&t.bytes).unwrap().body {
                let at = now + D_US;
                let echo = Message::Heartbeat(Heartbeat {
                    t_send_us: at,
                    echo: Some(HeartbeatEcho {
                        t_echo_us: hb.t_send_us,
                        t_recv_us: at,
                    }),
                });
                flight.push((at + D_US, encode(&seq.wrap(at, echo)), true));
            }
        }
    }
    Run { ticks }
}

#[test]
fn on_a_softening_material_the_bias_shrinks() {
    // K falls 5 %/s (τ = 20 s): the update is 2D + L = 1.1 s late, some 5 % stiff.
    let tau_s = 20.0;
    let off = run(tau_s, false, 0.0, 8.0);
    let on = run(tau_s, true, 0.0, 8.0);
    let (b_off, b_on) = (off.bias_n(3.0, tau_s), on.bias_n(3.0, tau_s));
    eprintln!("bias off {b_off} on {b_on}");
    assert!(b_off > 0.05, "the late model renders stiffer: {b_off}");
    assert!(
        b_on.abs() < 0.2 * b_off,
        "the trend removes most of it: {b_on} against {b_off}"
    );
    // Softer, never stiffer than the model as sent, and by at most the bound (15 %).
    for (a, b) in off.ticks.iter().zip(&on.ticks) {
        assert!(b.1 <= a.1 + 1e-12, "{a:?} {b:?}");
        assert!(b.1 >= 0.85 * a.1 - 1e-9, "{a:?} {b:?}");
    }
}

#[test]
fn on_a_stationary_material_nothing_changes() {
    // Estimates scattered ±2 % about a constant K, errors ±0.04 N about zero: the mean error
    // stays within the dead band, the model is rendered exactly as sent.
    let off = run(f64::INFINITY, false, 0.02, 6.0);
    let on = run(f64::INFINITY, true, 0.02, 6.0);
    assert!(off.ticks.iter().any(|t| t.2 > 1.0), "the model is felt");
    for (a, b) in off.ticks.iter().zip(&on.ticks) {
        assert_eq!(a, b, "the trend is inert on a stationary material");
    }
}
