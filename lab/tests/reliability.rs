//! Reliability in virtual time (issue 6, points 1 and 3, the lab part): the real station
//! cores, the real codec and the relay's impairment model, run by the lab's harness.
//!
//! - A link cut (100 % loss both ways for 2 s, mid-palpation, in `auto`): the slave holds
//!   within 100 ms of the last command it received; the master detects the silence and its
//!   force fades to 0 within 50 ms of detecting it; `auto` falls back to the wave variables;
//!   after the cut the session recovers (tracking again, force and HC weight back) and the
//!   slave's target never jumps (every step within the speed limit), nor the master's force
//!   (every step within its slew limit).
//! - A bad network (20 % loss, 20 ms jitter, 60 s of operator time) against the same trial
//!   without loss or jitter, same seed, HC at 50 ms: the prediction RMSE stays within 1.5× the
//!   lossless one.
//!
//! Figures are printed (`--nocapture`) for docs/RELIABILITY.md.

use teleop_lab::trial::{run, run_observed, summarize, EnvChoice, Ticked, TrialConfig};
use teleop_sim::operator::OperatorKind;
use teleop_slave_core::Watchdog;
use teleop_wire::Mode;

fn trial(mode: Mode, delay_ms: f64, seconds: f64, seed: u64) -> TrialConfig {
    let mut c = TrialConfig::new(
        mode,
        delay_ms,
        EnvChoice::load("foam").unwrap(),
        OperatorKind::Palpation,
        seed,
    );
    c.duration_s = seconds;
    c
}

#[test]
fn twenty_percent_loss_and_20_ms_jitter_keep_the_hc_prediction_within_1_5_times_lossless() {
    let clean = trial(Mode::Hc, 50.0, 60.0, 11);
    let mut bad = clean.clone();
    bad.loss = 0.2;
    bad.jitter_ms = 20.0;
    let (a, b) = (run(&clean).unwrap(), run(&bad).unwrap());
    let (sa, sb) = (summarize(&clean, &a, 0.0), summarize(&bad, &b, 0.0));
    let ratio = sb.prediction_rmse_palpation_n / sa.prediction_rmse_palpation_n;
    eprintln!(
        "HC at 50 ms, 60 s: prediction RMSE {:.4} N lossless, {:.4} N at 20 % loss + 20 ms \
         jitter: ratio {ratio:.3}; uplink {:.0} vs {:.0} datagrams/s",
        sa.prediction_rmse_palpation_n,
        sb.prediction_rmse_palpation_n,
        sa.uplink_packets_per_s,
        sb.uplink_packets_per_s
    );
    assert!(sa.prediction_rmse_palpation_n.is_finite() && sa.prediction_rmse_palpation_n > 0.0);
    assert!(sb.prediction_rmse_palpation_n.is_finite());
    assert_eq!(
        a.invalid + b.invalid,
        0,
        "loss and jitter never make a message invalid"
    );
    // The impairment was real: the trials differ.
    assert_ne!(
        sa.prediction_rmse_palpation_n,
        sb.prediction_rmse_palpation_n
    );
    assert!(ratio <= 1.5, "prediction RMSE ratio {ratio:.3} > 1.5");
}

/// What the link-cut test follows, tick by tick.
#[derive(Debug, Default)]
struct Trace {
    /// (t_us, watchdog, target mm) per slave tick.
    slave: Vec<(u64, Watchdog, f64)>,
    /// When the slave last received something (its counter grew), µs.
    slave_rx_us: Vec<(u64, u64)>,
    /// (t_us, link_age_ms, fade, rendered force N, blend_hc) per master tick.
    master: Vec<(u64, f64, f64, f64, f64)>,
}

#[test]
fn a_two_second_link_cut_holds_fades_falls_back_and_recovers_without_a_jump() {
    let mut cfg = trial(Mode::Auto, 50.0, 30.0, 5);
    // Palpation starts a few seconds in; cut the link in the middle of it.
    let (cut_from, cut_to) = (12.0, 14.0);
    cfg.outages_s = vec![(cut_from, cut_to)];
    let (stale_after_ms, fade_ms) = (cfg.master.stale_after_ms, cfg.master.fade_ms);
    let slew_n_per_s = cfg.master.slew_n_per_s;
    let (hold_after_ms, speed_max) = (
        cfg.slave.safety.hold_after_ms,
        cfg.slave.safety.speed_max_mm_s,
    );
    let mut tr = Trace::default();
    let mut last_rx = u64::MAX;
    let out = run_observed(&cfg, |t, which, master, slave| match which {
        Ticked::Slave => {
            let s = slave.status();
            tr.slave.push((t, s.watchdog, s.x_target_mm));
            let rx = s.counters.wire.received;
            if rx != last_rx {
                tr.slave_rx_us.push((t, rx));
                last_rx = rx;
            }
        }
        Ticked::Master => {
            let s = master.status(t);
            // The rendered force comes from the records below (same ticks, same order).
            tr.master.push((
                t,
                s.link_age_ms.unwrap_or(f64::NAN),
                s.fade,
                f64::NAN,
                s.blend_hc,
            ));
        }
    })
    .unwrap();
    assert_eq!(tr.master.len(), out.records.master.len());
    for (m, r) in tr.master.iter_mut().zip(&out.records.master) {
        assert!((m.0 as f64 * 1e-6 - r.time_s).abs() < 1e-9);
        m.3 = r.rendered_n;
    }
    assert!(
        out.palpation_s
            .is_some_and(|(a, b)| a < cut_from && b > cut_to),
        "the cut is not mid-palpation: {:?}",
        out.palpation_s
    );
    let us = |s: f64| (s * 1e6) as u64;

    // The slave: the last thing it received before the cut, then holding within 100 ms.
    let last_rx_us = tr
        .slave_rx_us
        .iter()
        .filter(|(t, _)| *t < us(cut_to))
        .map(|&(t, _)| t)
        .max()
        .unwrap();
    let hold_us = tr
        .slave
        .iter()
        .find(|(t, w, _)| *t > last_rx_us && *w != Watchdog::Tracking)
        .map(|&(t, _, _)| t)
        .expect("the slave never stopped tracking");
    let slave_dt_us = (1e6 / cfg.slave.rate_hz) as u64;
    let hold_after_us = hold_us - last_rx_us;
    assert!(
        hold_after_us as f64 <= hold_after_ms * 1000.0 + slave_dt_us as f64,
        "the slave held {hold_after_us} µs after its last message"
    );
    assert_eq!(
        tr.slave.iter().find(|(t, _, _)| *t == hold_us).unwrap().1,
        Watchdog::Holding
    );
    // While holding (before any retract), the target stays put.
    let held: Vec<f64> = tr
        .slave
        .iter()
        .filter(|(t, w, _)| *t >= hold_us && *w == Watchdog::Holding && *t < us(cut_to))
        .map(|&(_, _, x)| x)
        .collect();
    assert!(held.len() > 10);
    assert!(held.iter().all(|&x| (x - held[0]).abs() < 1e-9), "{held:?}");

    // The master: stale once the newest upstream message is older than stale_after_ms; the
    // force is 0 within fade_ms of that (plus the tick the detection falls in).
    let stale_us = tr
        .master
        .iter()
        .find(|m| m.0 > us(cut_from) && m.1 > stale_after_ms)
        .map(|m| m.0)
        .expect("the master never saw the link go stale");
    let zero_us = tr
        .master
        .iter()
        .find(|m| m.0 >= stale_us && m.3 == 0.0 && m.2 == 0.0)
        .map(|m| m.0)
        .expect("the force never faded to 0");
    let faded_after_ms = (zero_us - stale_us) as f64 / 1000.0;
    assert!(
        faded_after_ms <= fade_ms + 1.0,
        "faded to 0 {faded_after_ms} ms after detecting staleness"
    );
    let force_before = tr
        .master
        .iter()
        .filter(|m| m.0 < us(cut_from))
        .map(|m| m.3)
        .fold(0.0, f64::max);
    assert!(force_before > 0.1, "no force to fade: {force_before}");
    // auto falls back: the HC weight goes to 0 during the cut.
    let blend_in_cut = tr
        .master
        .iter()
        .filter(|m| m.0 > stale_us && m.0 < us(cut_to))
        .map(|m| m.4)
        .fold(f64::MAX, f64::min);
    let blend_before = tr
        .master
        .iter()
        .rev()
        .find(|m| m.0 < us(cut_from))
        .unwrap()
        .4;
    assert!(
        blend_before > 0.5,
        "auto was not rendering HC before: {blend_before}"
    );
    assert_eq!(blend_in_cut, 0.0, "auto did not fall back");

    // Recovery: tracking again, the force back, HC weight back.
    let end = us(cfg.duration_s);
    let recovered_us = tr
        .slave
        .iter()
        .find(|(t, w, _)| *t >= us(cut_to) && *w == Watchdog::Tracking)
        .map(|&(t, _, _)| t)
        .expect("the slave never tracked again");
    assert!(recovered_us < end);
    let after: Vec<_> = tr
        .master
        .iter()
        .filter(|m| m.0 > us(cut_to) + 1_000_000)
        .collect();
    assert!(
        after.iter().any(|m| m.2 == 1.0),
        "the force never faded back in"
    );
    assert!(
        after.iter().map(|m| m.4).fold(0.0, f64::max) > 0.5,
        "auto never went back to HC"
    );

    // No jump anywhere: the slave's target moves at most speed_max per tick (the slew limit),
    // the master's force at most slew_n_per_s per tick.
    let dt_s = slave_dt_us as f64 * 1e-6;
    let max_step_mm = tr
        .slave
        .windows(2)
        .map(|w| (w[1].2 - w[0].2).abs())
        .fold(0.0, f64::max);
    assert!(
        max_step_mm <= speed_max * dt_s * (1.0 + 1e-9),
        "the target jumped {max_step_mm} mm in one tick"
    );
    let master_dt_s = 1.0 / cfg.master.rate_hz;
    let max_df = tr
        .master
        .windows(2)
        .map(|w| (w[1].3 - w[0].3).abs())
        .fold(0.0, f64::max);
    assert!(
        max_df <= slew_n_per_s * master_dt_s * (1.0 + 1e-9),
        "the force jumped {max_df} N in one tick"
    );
    eprintln!(
        "link cut {cut_from}–{cut_to} s at 50 ms, auto: slave held {:.1} ms after its last \
         message; master stale at +{:.1} ms, force 0 {faded_after_ms:.1} ms later; HC weight \
         {blend_before:.2} → {blend_in_cut:.2}; tracking again {:.1} ms after the cut; largest \
         target step {max_step_mm:.3} mm/tick (limit {:.3}), largest force step {max_df:.3} N/tick",
        hold_after_us as f64 / 1000.0,
        (stale_us - us(cut_from)) as f64 / 1000.0,
        (recovered_us - us(cut_to)) as f64 / 1000.0,
        speed_max * dt_s,
    );
}
