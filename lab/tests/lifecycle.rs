//! The session lifecycle in virtual time: the real cores against the simulated world, a link
//! that goes dark, sessions that end and begin again, and the operator's e-stop and reset —
//! driven through the cores' lifecycle API exactly as a live shell drives it
//! (`teleop_lab::trial::run_scenario`).
//!
//! - A cut longer than the watchdog: the slave holds, then retracts; the master's force fades
//!   out, never stepping more than the slew limit; a new session resumes tracking and the force
//!   without a jump, with the mode requested while down announced to the slave.
//! - A quick reconnect: the force does not even fade, and never jumps.
//! - An e-stop latched on the master stays latched across a reconnect, no motion command is
//!   executed while it is, and a reset resumes; one latched while the session is down reaches
//!   the slave with the new session.

use teleop_lab::trial::{
    run_scenario, Action, EnvChoice, MasterTick, Scenario, ScenarioOutput, SlaveTick, TrialConfig,
};
use teleop_master_core::MasterEvent;
use teleop_sim::operator::OperatorKind;
use teleop_slave_core::{EStopOrigin, SlaveEvent, Watchdog};
use teleop_wire::Mode;

fn scenario(seconds: f64, actions: Vec<(f64, Action)>) -> (Scenario, ScenarioOutput) {
    let mut trial = TrialConfig::new(
        Mode::Hc,
        20.0,
        EnvChoice::load("foam").unwrap(),
        OperatorKind::Palpation,
        5,
    );
    trial.duration_s = seconds;
    let sc = Scenario { trial, actions };
    let out = run_scenario(&sc).unwrap();
    (sc, out)
}

fn us(s: f64) -> u64 {
    (s * 1e6).round() as u64
}

/// Every step of the rendered force within the slew limit, and of the robot's target within
/// its speed limit.
fn no_jumps(sc: &Scenario, out: &ScenarioOutput) {
    let slew = sc.trial.master.slew_n_per_s / sc.trial.master.rate_hz;
    for w in out.master.windows(2) {
        assert!(
            (w[1].rendered_n - w[0].rendered_n).abs() <= slew + 1e-9,
            "the force jumped at {} µs: {} → {} N",
            w[1].t_us,
            w[0].rendered_n,
            w[1].rendered_n
        );
    }
    let step = sc.trial.slave.safety.speed_max_mm_s / sc.trial.slave.rate_hz;
    for w in out.slave.windows(2) {
        assert!(
            (w[1].target_mm - w[0].target_mm).abs() <= step + 1e-9,
            "the target jumped at {} µs: {} → {} mm",
            w[1].t_us,
            w[0].target_mm,
            w[1].target_mm
        );
    }
}

fn master_in(out: &ScenarioOutput, from_s: f64, to_s: f64) -> impl Iterator<Item = &MasterTick> {
    out.master
        .iter()
        .filter(move |m| m.t_us >= us(from_s) && m.t_us < us(to_s))
}

fn slave_in(out: &ScenarioOutput, from_s: f64, to_s: f64) -> impl Iterator<Item = &SlaveTick> {
    out.slave
        .iter()
        .filter(move |s| s.t_us >= us(from_s) && s.t_us < us(to_s))
}

fn max_force(out: &ScenarioOutput, from_s: f64, to_s: f64) -> f64 {
    master_in(out, from_s, to_s)
        .map(|m| m.rendered_n)
        .fold(0.0, f64::max)
}

/// After an e-stop cleared at `cleared_s`: the force is felt again, and the robot follows the
/// hand again — its target spans what the hand spans (20 ms later) to within two encoder
/// counts. (The hand sank in while the force was off; the energy tank does not let the spring
/// reappear compressed around it, so the hand is pushed back by the tank's ramp from where it
/// is, and its strokes there are short: the robot follows them, however short.)
fn resumes(out: &ScenarioOutput, cleared_s: f64, end_s: f64) {
    assert!(
        max_force(out, cleared_s, end_s) > 0.2,
        "no force after the reset"
    );
    let span = |it: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = it.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
        hi - lo
    };
    let hand = span(&mut master_in(out, cleared_s + 0.5, end_s - 0.05).map(|m| m.x_mm));
    let robot = span(&mut slave_in(out, cleared_s + 0.52, end_s - 0.03).map(|s| s.target_mm));
    assert!(hand > 0.1, "the hand did not move: {hand} mm");
    assert!(
        (robot - hand).abs() < 0.11,
        "the robot spans {robot} mm, the hand {hand} mm"
    );
}

/// The first master event after `from_s` matching `f`, with its time (s).
fn master_event(
    out: &ScenarioOutput,
    from_s: f64,
    f: impl Fn(&MasterEvent) -> bool,
) -> Option<f64> {
    out.master_events
        .iter()
        .find(|(t, e)| *t >= us(from_s) && f(e))
        .map(|(t, _)| *t as f64 * 1e-6)
}

fn slave_event(out: &ScenarioOutput, from_s: f64, f: impl Fn(&SlaveEvent) -> bool) -> Option<f64> {
    out.slave_events
        .iter()
        .find(|(t, e)| *t >= us(from_s) && f(e))
        .map(|(t, _)| *t as f64 * 1e-6)
}

#[test]
fn a_cut_longer_than_the_watchdog_holds_retracts_fades_and_a_new_session_resumes_without_a_jump() {
    let (cut, down, up) = (12.0, 13.0, 14.5);
    let (sc, out) = scenario(
        22.0,
        vec![
            (cut, Action::Cut),
            (down, Action::Down),
            (13.2, Action::Mode(Mode::Kv)),
            (up, Action::Up),
        ],
    );
    let (pa, pb) = out.palpation_s.expect("no palpation");
    assert!(pa < cut - 2.0 && pb > up + 4.0, "palpation {pa}..{pb}");
    no_jumps(&sc, &out);
    let safety = sc.trial.slave.safety;
    let slave_dt_s = 1.0 / sc.trial.slave.rate_hz;

    // The slave: the last command before the cut, then hold, then retract — on time alone, at
    // the watchdog's deadlines (the command arrived within the slave tick that counted it).
    let last_rx_s = out
        .slave
        .windows(2)
        .filter(|w| w[1].t_us < us(up) && w[1].received > w[0].received)
        .map(|w| w[1].t_us as f64 * 1e-6)
        .next_back()
        .unwrap();
    assert!(last_rx_s >= cut && last_rx_s < cut + 0.05, "{last_rx_s}");
    let hold_s = slave_event(&out, cut, |e| {
        *e == SlaveEvent::Watchdog {
            from: Watchdog::Tracking,
            to: Watchdog::Holding,
        }
    })
    .expect("the slave never held");
    let retract_s = slave_event(&out, cut, |e| {
        *e == SlaveEvent::Watchdog {
            from: Watchdog::Holding,
            to: Watchdog::Retracting,
        }
    })
    .expect("the slave never retracted");
    let hold_after = hold_s - last_rx_s;
    let retract_after = retract_s - last_rx_s;
    assert!(
        hold_after > safety.hold_after_ms / 1000.0 - slave_dt_s
            && hold_after <= safety.hold_after_ms / 1000.0 + 0.001,
        "held {hold_after} s after the last command"
    );
    assert!(
        retract_after > safety.retract_after_ms / 1000.0 - slave_dt_s
            && retract_after <= safety.retract_after_ms / 1000.0 + 0.001,
        "retracted {retract_after} s after the last command"
    );
    let held: Vec<f64> = slave_in(&out, hold_s + 0.001, retract_s)
        .map(|s| s.target_mm)
        .collect();
    assert!(held.len() > 100 && held.iter().all(|&x| x == held[0]));
    let retracted = slave_in(&out, retract_s, up)
        .map(|s| s.target_mm)
        .fold(f64::MAX, f64::min);
    assert!(
        retracted < held[0] - safety.retract_clearance_mm,
        "retracted only to {retracted} from {}",
        held[0]
    );

    // The master: stale, faded to zero (the no_jumps check covers the way down).
    assert!(max_force(&out, cut - 1.0, cut) > 0.2, "no force to fade");
    let stale_s = master_event(&out, cut, |e| matches!(e, MasterEvent::LinkStale { .. }))
        .expect("never stale");
    let stale_after_s = sc.trial.master.stale_after_ms / 1000.0;
    assert!(stale_s > cut + stale_after_s - 0.05 && stale_s < cut + stale_after_s + 0.05);
    let fade_s = sc.trial.master.fade_ms / 1000.0;
    assert!(
        master_in(&out, stale_s + fade_s + 0.002, up).all(|m| m.fade == 0.0 && m.rendered_n == 0.0)
    );
    assert!(master_event(&out, 0.0, |e| *e == MasterEvent::Disconnected).is_some_and(|t| t >= down));

    // The new session: the requested mode re-announced and switched on both sides, tracking
    // again, the force back.
    let connected = |e: &MasterEvent| matches!(e, MasterEvent::Connected { .. });
    assert!(master_event(&out, up, connected).is_some_and(|t| t < up + 0.002));
    assert!(master_event(&out, up, |e| *e
        == MasterEvent::ModeRequested { mode: Mode::Kv })
    .is_some_and(|t| t < up + 0.002));
    let slave_asked = slave_event(&out, up, |e| {
        matches!(e, SlaveEvent::ModeRequested { mode: Mode::Kv, .. })
    })
    .expect("the slave never heard the requested mode");
    assert!(
        slave_event(&out, 0.0, |e| {
            matches!(e, SlaveEvent::ModeRequested { mode: Mode::Kv, .. })
        })
        .is_some_and(|t| t >= up),
        "the request reached the slave before the new session"
    );
    let switched = slave_event(&out, slave_asked, |e| {
        *e == SlaveEvent::ModeChanged {
            from: Mode::Hc,
            to: Mode::Kv,
        }
    })
    .expect("the slave never switched");
    let rendered = master_event(&out, switched, |e| {
        *e == MasterEvent::ModeChanged {
            from: Mode::Hc,
            to: Mode::Kv,
        }
    })
    .expect("the master never rendered the new mode");
    assert!(rendered < up + 0.5, "mode switched at {rendered}");
    let tracking = slave_event(&out, up, |e| {
        *e == SlaveEvent::Watchdog {
            from: Watchdog::Retracting,
            to: Watchdog::Tracking,
        }
    })
    .expect("never tracking again");
    assert!(tracking < up + 0.1, "tracking again at {tracking}");
    assert!(master_event(&out, up, |e| *e == MasterEvent::LinkFresh).is_some_and(|t| t < up + 0.1));
    assert!(master_in(&out, up + 1.0, 22.0).all(|m| m.fade == 1.0 && m.active == Mode::Kv));
    assert!(
        max_force(&out, up + 1.0, pb) > 0.2,
        "the force did not come back"
    );
}

#[test]
fn a_quick_reconnect_neither_fades_nor_jumps_the_force() {
    let (down, up) = (12.0, 12.06);
    let (sc, out) = scenario(16.0, vec![(down, Action::Down), (up, Action::Up)]);
    no_jumps(&sc, &out);
    let before = max_force(&out, down - 0.5, down);
    assert!(before > 0.2, "no force: {before}");
    assert!(master_event(&out, down, |e| matches!(e, MasterEvent::Connected { .. })).is_some());
    assert!(
        master_event(&out, 0.0, |e| matches!(e, MasterEvent::LinkStale { .. })).is_none(),
        "the link went stale"
    );
    assert!(
        master_in(&out, 1.0, 16.0).all(|m| m.fade == 1.0),
        "the force faded"
    );
    assert!(
        slave_event(&out, down, |e| matches!(e, SlaveEvent::Watchdog { .. })).is_none(),
        "the slave stopped tracking"
    );
    // The new session's commands, numbered from 0 again, are tracked.
    let rx: Vec<u64> = slave_in(&out, up + 0.1, 16.0).map(|s| s.received).collect();
    assert!(
        rx[0] < 200 && rx.last().unwrap() > &500,
        "{} .. {}",
        rx[0],
        rx.last().unwrap()
    );
    assert!(max_force(&out, up, up + 1.0) > 0.2);
}

/// No motion while latched: the robot's target stays where it was from the slave's latch to
/// its reset.
fn held_while_latched(out: &ScenarioOutput, from_s: f64, to_s: f64) {
    let latched: Vec<&SlaveTick> = slave_in(out, from_s, to_s).filter(|s| s.estop).collect();
    assert!(!latched.is_empty());
    let x = latched[0].target_mm;
    for s in &latched {
        assert_eq!(
            s.target_mm, x,
            "the robot moved at {} µs while latched",
            s.t_us
        );
    }
}

#[test]
fn an_estop_stays_latched_across_a_reconnect_holds_the_robot_and_a_reset_resumes() {
    let (estop, cut, down, up, reset) = (11.0, 11.5, 12.0, 13.0, 16.0);
    let (sc, out) = scenario(
        20.0,
        vec![
            (estop, Action::EStop),
            (cut, Action::Cut),
            (down, Action::Down),
            (up, Action::Up),
            (reset, Action::Reset),
        ],
    );
    no_jumps(&sc, &out);
    assert!(max_force(&out, estop - 1.0, estop) > 0.2, "no force before");
    // Latched at the master from the e-stop to the reset, across the new session.
    assert!(master_in(&out, estop, reset).all(|m| m.estop));
    assert!(master_in(&out, reset, 20.0).all(|m| !m.estop));
    let fade_s = sc.trial.master.fade_ms / 1000.0;
    assert!(master_in(&out, estop + fade_s + 0.002, reset).all(|m| m.rendered_n == 0.0));
    // Latched at the slave within a one-way delay, until the reset arrives; the robot holds.
    let latched = slave_event(&out, estop, |e| {
        matches!(e, SlaveEvent::EStopLatched { .. })
    })
    .expect("the slave never latched");
    assert!(latched < estop + 0.03, "latched at {latched}");
    let cleared = slave_event(&out, reset, |e| *e == SlaveEvent::EStopReset)
        .expect("the reset never reached the slave");
    assert!(cleared < reset + 0.03);
    assert!(slave_in(&out, latched, cleared).all(|s| s.estop));
    held_while_latched(&out, latched, cleared);
    // The new session tracked commands (watchdog back to tracking) while still latched.
    assert!(slave_in(&out, up + 0.2, reset).all(|s| s.watchdog == Watchdog::Tracking));
    // After the reset: feeling again, and the robot following the hand again.
    resumes(&out, cleared, 20.0);
    assert!(master_in(&out, reset + 0.5, 20.0).all(|m| m.fade == 1.0));
}

#[test]
fn an_estop_latched_while_the_session_is_down_reaches_the_slave_with_the_next_one() {
    let (down, estop, up, reset) = (11.0, 11.5, 12.5, 15.0);
    let (sc, out) = scenario(
        18.0,
        vec![
            (down, Action::Down),
            (estop, Action::EStop),
            (up, Action::Up),
            (reset, Action::Reset),
        ],
    );
    no_jumps(&sc, &out);
    assert!(slave_in(&out, 0.0, up).all(|s| !s.estop));
    let latched = slave_event(&out, 0.0, |e| {
        matches!(
            e,
            SlaveEvent::EStopLatched {
                origin: EStopOrigin::Peer,
                ..
            }
        )
    })
    .expect("the latch never reached the slave");
    assert!(latched >= up && latched < up + 0.03, "latched at {latched}");
    let cleared = slave_event(&out, reset, |e| *e == SlaveEvent::EStopReset).unwrap();
    held_while_latched(&out, latched, cleared);
    assert!(slave_in(&out, latched, cleared).all(|s| s.estop));
    assert!(master_in(&out, estop, reset)
        .all(|m| m.estop && m.rendered_n == 0.0 || m.t_us < us(estop + 0.06)));
    resumes(&out, cleared, 18.0);
}
