//! The session lifecycle in virtual time: the real cores against the simulated world, a link
//! that goes dark, sessions that end and begin again, and the operator's e-stop and reset —
//! driven through the cores' lifecycle API exactly as a live shell drives it
//! (`teleop_lab::trial::run_scenario`).
//!
//! - A cut longer than the watchdog: the slave holds, then retracts; the master's force fades
//!   out, never stepping more than the slew limit; in the new session the slave waits (still)
//!   until the operator brings the stylus within 1 mm of it, then follows and the force comes
//!   back without a jump, with the mode requested while down announced to the slave.
//! - A quick reconnect: the force does not even fade, and never jumps.
//! - An e-stop latched on the master stays latched across a reconnect, no motion command is
//!   sent or executed while it is, and after a reset the slave waits for alignment; one
//!   latched while the session is down reaches the slave with the new session.
//! - The master's e-stop holds through the slave's own reset: no motion, latched on both.
//! - A reset with the stylus 18 mm from the slave: the slave waits for alignment (no motion,
//!   no force above its level before the e-stop + 0.5 N, no force-limit hit), re-engages when
//!   the stylus is within 1 mm and then follows at the speed limit.

use teleop_lab::trial::{
    run_scenario, Action, EnvChoice, MasterTick, Scenario, ScenarioOutput, SlaveTick, TrialConfig,
};
use teleop_master_core::MasterEvent;
use teleop_sim::operator::OperatorKind;
use teleop_slave_core::{EStopOrigin, Engagement, SlaveEvent, Watchdog};
use teleop_wire::{EStopReason, Latches, Mode};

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

/// The operator takes the stylus back to the slave at `at_s` (10 mm/s), then presses
/// `press_mm` deeper from there 3 s later (2 mm/s).
fn realign_then_press(at_s: f64, press_mm: f64) -> [(f64, Action); 2] {
    [
        (
            at_s,
            Action::HandToSlave {
                offset_mm: 0.0,
                speed_mm_s: 10.0,
            },
        ),
        (
            at_s + 3.0,
            Action::HandToSlave {
                offset_mm: press_mm,
                speed_mm_s: 2.0,
            },
        ),
    ]
}

/// When the slave re-engaged after `from_s` (s), checking on the way that it did not move
/// from `from_s` until then and that the stylus was then within `align_mm` of it.
fn engaged_after(sc: &Scenario, out: &ScenarioOutput, from_s: f64) -> f64 {
    let engaged = slave_event(out, from_s, |e| matches!(e, SlaveEvent::Engaged { .. }))
        .expect("the slave never re-engaged");
    let waiting: Vec<&SlaveTick> = slave_in(out, from_s, engaged).collect();
    assert!(
        waiting.iter().all(|s| s.target_mm == waiting[0].target_mm),
        "the slave moved while waiting for alignment"
    );
    let align = sc.trial.slave.safety.align_mm;
    let (_, SlaveEvent::Engaged { distance_mm }) = out
        .slave_events
        .iter()
        .find(|(t, _)| *t == us(engaged))
        .copied()
        .filter(|(_, e)| matches!(e, SlaveEvent::Engaged { .. }))
        .unwrap()
    else {
        unreachable!()
    };
    assert!(distance_mm <= align, "engaged {distance_mm} mm away");
    engaged
}

fn max_force(out: &ScenarioOutput, from_s: f64, to_s: f64) -> f64 {
    master_in(out, from_s, to_s)
        .map(|m| m.rendered_n)
        .fold(0.0, f64::max)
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
    let mut actions = vec![
        (cut, Action::Cut),
        (down, Action::Down),
        (13.2, Action::Mode(Mode::Kv)),
        (up, Action::Up),
    ];
    actions.extend(realign_then_press(up + 0.5, 6.0));
    let (sc, out) = scenario(22.0, actions);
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
    // … but the robot holds until the operator brings the stylus back to it.
    let engaged = engaged_after(&sc, &out, up);
    assert!(
        engaged > up + 0.5,
        "engaged at {engaged}, before the hand came back"
    );
    assert!(master_event(&out, up, |e| *e == MasterEvent::LinkFresh).is_some_and(|t| t < up + 0.1));
    assert!(master_in(&out, up + 1.0, 22.0).all(|m| m.fade == 1.0 && m.active == Mode::Kv));
    assert!(
        max_force(&out, up + 4.0, pb) > 0.2,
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
    let mut actions = vec![
        (estop, Action::EStop),
        (cut, Action::Cut),
        (down, Action::Down),
        (up, Action::Up),
        (reset, Action::Reset),
    ];
    actions.extend(realign_then_press(reset + 0.5, -2.0));
    let (sc, out) = scenario(22.0, actions);
    no_jumps(&sc, &out);
    assert!(max_force(&out, estop - 1.0, estop) > 0.2, "no force before");
    // Latched at the master from the e-stop to the reset, across the new session.
    assert!(master_in(&out, estop, reset).all(|m| m.estop));
    assert!(master_in(&out, reset, 22.0).all(|m| !m.estop));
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
    // No motion command crossed while latched: the new session's watchdog never tracked, and
    // the silence the latch asked for counted no trip.
    assert!(slave_in(&out, up, cleared).all(|s| s.watchdog != Watchdog::Tracking));
    assert!(slave_in(&out, estop + 0.05, cleared).all(|s| s.latches.master.is_some()));
    // After the reset: still until the stylus is back, then moving and feeling again.
    let engaged = engaged_after(&sc, &out, cleared);
    let moved = slave_in(&out, engaged, 22.0)
        .map(|s| s.target_mm)
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    assert!(
        moved.1 - moved.0 > 1.0,
        "the robot did not resume: {moved:?}"
    );
    assert!(master_in(&out, reset + 0.5, 22.0).all(|m| m.fade == 1.0));
}

#[test]
fn an_estop_latched_while_the_session_is_down_reaches_the_slave_with_the_next_one() {
    let (down, estop, up, reset) = (11.0, 11.5, 12.5, 15.0);
    let mut actions = vec![
        (down, Action::Down),
        (estop, Action::EStop),
        (up, Action::Up),
        (reset, Action::Reset),
    ];
    actions.extend(realign_then_press(reset + 0.5, 6.0));
    let (sc, out) = scenario(21.0, actions);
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
    let engaged = engaged_after(&sc, &out, cleared);
    let moved = slave_in(&out, engaged, 21.0)
        .map(|s| s.target_mm)
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    assert!(
        moved.1 - moved.0 > 1.0,
        "the robot did not resume: {moved:?}"
    );
}

#[test]
fn the_masters_estop_holds_through_the_slaves_own_reset_with_no_motion_and_latched_on_both() {
    let (estop, slave_reset, end) = (11.0, 11.5, 17.0);
    let (sc, out) = scenario(
        end,
        vec![(estop, Action::EStop), (slave_reset, Action::SlaveReset)],
    );
    no_jumps(&sc, &out);
    let latched = slave_event(&out, estop, |e| {
        matches!(
            e,
            SlaveEvent::EStopLatched {
                origin: EStopOrigin::Peer,
                ..
            }
        )
    })
    .expect("the slave never latched");
    // The slave's reset let nothing go: latched on both (the master's latch, as the master's)
    // to the end, and the robot did not move at all.
    assert!(
        slave_event(&out, estop, |e| matches!(
            e,
            SlaveEvent::EStopCleared { .. } | SlaveEvent::EStopReset
        ))
        .is_none(),
        "the slave's reset cleared a latch"
    );
    let master_latch = Latches {
        master: Some(EStopReason::Operator),
        slave: None,
    };
    assert!(slave_in(&out, latched, end).all(|s| s.estop && s.latches == master_latch));
    assert!(master_in(&out, estop, end).all(|m| m.estop && m.latches == master_latch));
    held_while_latched(&out, latched, end);
    let fade_s = sc.trial.master.fade_ms / 1000.0;
    assert!(master_in(&out, estop + fade_s + 0.002, end).all(|m| m.rendered_n == 0.0));
    // Meanwhile the hand, feeling nothing, drifted deep: what the robot would have followed.
    let at = |t: f64| master_in(&out, t, end).next().unwrap().x_mm;
    let drift = master_in(&out, estop, end)
        .map(|m| m.x_mm)
        .fold(f64::MIN, f64::max)
        - at(estop);
    let motion = slave_in(&out, latched, end)
        .map(|s| (s.target_mm - slave_in(&out, latched, end).next().unwrap().target_mm).abs())
        .fold(0.0, f64::max);
    println!(
        "master e-stop + slave reset: stylus drifted {drift:.1} mm deeper, slave moved {motion:.3} mm"
    );
    assert!(drift > 5.0, "the hand did not drift: {drift} mm");
    assert_eq!(motion, 0.0);
}

#[test]
fn a_reset_with_the_stylus_18_mm_away_waits_for_alignment_then_follows_at_the_speed_limit() {
    let (estop, reset, back, out_at, end) = (11.0, 16.0, 19.0, 24.0, 27.0);
    let to_slave = |offset_mm: f64, speed_mm_s: f64| Action::HandToSlave {
        offset_mm,
        speed_mm_s,
    };
    // The operator stops in the foam (a second to settle), the e-stop, the hand drifts 18 mm
    // deeper, the reset there; then the operator comes back to the slave and draws out 3 mm.
    let (sc, out) = scenario(
        end,
        vec![
            (estop - 1.0, to_slave(0.0, 10.0)),
            (estop, Action::EStop),
            (estop + 0.1, to_slave(18.0, 5.0)),
            (reset, Action::Reset),
            (back, to_slave(0.0, 5.0)),
            (out_at, to_slave(-3.0, 10.0)),
        ],
    );
    no_jumps(&sc, &out);
    let before = slave_in(&out, 0.0, estop).last().unwrap();
    let (f_before, held, hits_before) = (before.force_n, before.target_mm, before.force_limited);
    // At the reset the stylus is 18 mm from the slave, and the master says so.
    let at_reset = master_in(&out, reset, end).next().unwrap();
    let away = at_reset.stylus_mm - held;
    assert!((away - 18.0).abs() < 0.05, "{away} mm away at the reset");
    assert!(at_reset
        .alignment_mm
        .is_some_and(|d| (d - 18.0).abs() < 0.05));
    let cleared = slave_event(&out, reset, |e| *e == SlaveEvent::EStopReset)
        .expect("the reset never reached the slave");
    // Waiting for alignment: no motion, no force above its level before the e-stop + 0.5 N,
    // no force-limit hit; re-engaged only within 1 mm.
    let engaged = engaged_after(&sc, &out, cleared);
    assert!(engaged > back, "engaged at {engaged} s");
    assert!(slave_in(&out, cleared, engaged).all(|s| s.engagement == Engagement::Aligning));
    let f_max = slave_in(&out, estop, engaged)
        .map(|s| s.force_n)
        .fold(f64::MIN, f64::max);
    assert!(
        f_max <= f_before + 0.5,
        "force {f_max} N while waiting; {f_before} N before the e-stop"
    );
    let hits = out.slave.last().unwrap().force_limited - hits_before;
    assert_eq!(hits, 0, "force-limit hits");
    // Then it follows the stylus out, at the speed limit at most (no_jumps), to where it is.
    let last = out.slave.last().unwrap();
    assert_eq!(last.engagement, Engagement::Following);
    assert!(
        (last.target_mm - (held - 3.0)).abs() < 0.05,
        "followed to {} (held at {held})",
        last.target_mm
    );
    let speed = out
        .slave
        .windows(2)
        .filter(|w| w[1].t_us >= us(engaged))
        .map(|w| (w[1].target_mm - w[0].target_mm).abs() * sc.trial.slave.rate_hz)
        .fold(0.0, f64::max);
    println!(
        "reset 18 mm away: {f_before:.2} N before the e-stop, at most {f_max:.2} N until \
         re-engaged at {engaged:.2} s, {hits} force-limit hits, then at most {speed:.1} mm/s"
    );
}
