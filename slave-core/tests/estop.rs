//! E-stop and re-engagement at the slave, in virtual time (docs/ARCHITECTURE.md#e-stop-and-re-engagement):
//! a master's latch holds through the slave's own reset; the slave's own reset clears only its
//! own latch; after the last latch clears the robot holds until the stylus is within
//! `align_mm` of it, then follows at the speed limit; the watchdog starts over at its hold
//! when a long latch clears, so the robot neither retracts nor counts a trip for the silence
//! the latch itself asked for.

mod common;

use common::{master_hello, Rig};
use teleop_slave_core::{EStopOrigin, Engagement, SlaveEvent, Watchdog};
use teleop_wire::{EStop, EStopReason, Latches, Message, SafetyState};

const DT_US: u64 = 5_000;
/// The speed limit's step per sample: 92 mm/s × 5 ms.
const STEP_MM: f64 = 0.46;

/// The robot pressed into a tissue of 0.5 N/mm (surface at 0) at `depth_mm`, tracking, at
/// 1 s; returns the rig.
fn pressed_at(depth_mm: f64) -> Rig {
    let mut r = Rig::new();
    r.stream(0, master_hello());
    for i in 0..200u64 {
        r.force_n = tissue(r.x_mm);
        r.command(i * DT_US, depth_mm);
        r.step(i * DT_US);
    }
    assert!((r.x_mm - depth_mm).abs() < 1e-9);
    r.events();
    r
}

fn tissue(x_mm: f64) -> f64 {
    (0.5 * x_mm).max(0.0)
}

/// One sample at `t_us` with the tissue's force, after a command to `x_cmd` if given.
fn tick(r: &mut Rig, t_us: u64, x_cmd: Option<f64>) -> f64 {
    if let Some(x) = x_cmd {
        r.command(t_us, x);
    }
    r.force_n = tissue(r.x_mm);
    r.sample(t_us)
}

fn master_estop(r: &mut Rig, t_us: u64) {
    r.stream(
        t_us,
        Message::EStop(EStop {
            reason: EStopReason::Operator,
        }),
    );
}

fn safety_states(sent: &[Message]) -> Vec<SafetyState> {
    sent.iter()
        .filter_map(|m| match m {
            Message::SafetyState(s) => Some(*s),
            _ => None,
        })
        .collect()
}

#[test]
fn a_masters_latch_holds_through_the_slaves_own_reset_and_no_command_moves_the_robot() {
    let mut r = pressed_at(1.8);
    let t0 = 1_000_000;
    master_estop(&mut r, t0);
    let held = r.x_mm;
    r.core.reset(t0 + 1_000);
    assert_eq!(
        r.core.latches(),
        Latches {
            master: Some(EStopReason::Operator),
            slave: None
        },
        "the slave's reset let the master's latch go"
    );
    // The stylus drifts to 17.6 mm while the master still sends (a master that should not):
    // nothing moves for 5 s.
    for i in 0..1000u64 {
        let t = t0 + 5_000 + i * DT_US;
        let x = (1.8 + 15.8 * i as f64 / 500.0).min(17.6);
        assert_eq!(tick(&mut r, t, Some(x)), held, "moved at {t} µs");
    }
    assert_eq!(r.core.status().limits.force, 0);
    let e = r.events();
    assert!(e.contains(&SlaveEvent::EStopLatched {
        reason: EStopReason::Operator,
        origin: EStopOrigin::Peer
    }));
    assert!(!e
        .iter()
        .any(|e| matches!(e, SlaveEvent::EStopCleared { .. } | SlaveEvent::EStopReset)));
    // Upstream: the master's latch, reported as the master's; no e-stop of the slave's own.
    let sent = r.sent();
    assert!(!sent.iter().any(|m| matches!(m, Message::EStop(_))));
    let last = *safety_states(&sent).last().expect("the latch was reported");
    assert_eq!(last.latches.master, Some(EStopReason::Operator));
    assert_eq!(last.hold_mm, Some(held));
    // Only the master's reset lets it go.
    r.stream(t0 + 6_000_000, Message::Reset);
    assert_eq!(r.core.latches(), Latches::NONE);
    assert!(r.events().contains(&SlaveEvent::EStopReset));
}

#[test]
fn the_slaves_own_reset_clears_its_own_latch_only_and_the_masters_reset_clears_both() {
    let mut r = pressed_at(1.0);
    r.core.estop(1_000_000, EStopReason::Operator);
    master_estop(&mut r, 1_001_000);
    let sent = r.sent();
    assert!(matches!(sent[0], Message::EStop(e) if e.reason == EStopReason::Operator));
    assert_eq!(
        safety_states(&sent).last().unwrap().latches,
        Latches {
            master: Some(EStopReason::Operator),
            slave: Some(EStopReason::Operator)
        }
    );
    r.events();
    r.core.reset(1_002_000);
    assert_eq!(
        r.events(),
        vec![SlaveEvent::EStopCleared {
            origin: EStopOrigin::Local
        }]
    );
    let sent = r.sent();
    assert_eq!(
        safety_states(&sent).last().unwrap().latches,
        Latches {
            master: Some(EStopReason::Operator),
            slave: None
        }
    );
    r.core.estop(1_003_000, EStopReason::Operator);
    r.stream(1_004_000, Message::Reset);
    assert_eq!(r.core.latches(), Latches::NONE);
    let e = r.events();
    for origin in [EStopOrigin::Peer, EStopOrigin::Local] {
        assert!(e.contains(&SlaveEvent::EStopCleared { origin }), "{e:?}");
    }
    assert_eq!(e.last(), Some(&SlaveEvent::EStopReset));
}

#[test]
fn after_a_reset_with_the_stylus_18_mm_away_the_robot_holds_until_aligned_then_follows_at_the_speed_limit(
) {
    let mut r = pressed_at(1.8);
    let f_before = r.force_n;
    let t0 = 1_000_000;
    master_estop(&mut r, t0);
    let held = r.x_mm;
    // 8 s latched: the master sends no commands; the watchdog's silence counts no trip.
    let mut t = t0;
    for _ in 0..1600 {
        t += DT_US;
        assert_eq!(tick(&mut r, t, None), held);
    }
    assert_eq!(r.core.watchdog(), Watchdog::Retracting);
    r.stream(t, Message::Reset);
    // The stylus is 18 mm deeper than the robot: 2 s of commands there, nothing moves.
    let mut forces = Vec::new();
    for _ in 0..400 {
        t += DT_US;
        assert_eq!(tick(&mut r, t, Some(held + 18.0)), held);
        forces.push(r.force_n);
    }
    let s = r.core.status();
    assert_eq!(s.engagement, Engagement::Aligning);
    let a = s.alignment.expect("waiting for alignment");
    assert!((a.distance_mm.unwrap() - 18.0).abs() < 1e-9, "{a:?}");
    assert!(forces.iter().all(|&f| f <= f_before + 0.5));
    assert_eq!(s.limits.force, 0);
    assert_eq!(s.limits.watchdog_trips, 0, "the latch's silence is no trip");
    // The operator comes back at 10 mm/s: the robot re-engages within 1 mm of its position
    // and then follows the stylus out at the speed limit.
    let mut x = held + 18.0;
    let mut targets = vec![held];
    let mut engaged_at = None;
    for i in 0..600 {
        t += DT_US;
        x = (x - 10.0 * 0.005).max(held - 3.0);
        targets.push(tick(&mut r, t, Some(x)));
        if engaged_at.is_none() && r.core.engagement() == Engagement::Following {
            engaged_at = Some((i, x));
        }
    }
    let (i, x_engaged) = engaged_at.expect("never re-engaged");
    assert!(
        (x_engaged - held).abs() <= 1.0,
        "engaged {} mm away",
        x_engaged - held
    );
    assert!(targets[..=i].iter().all(|&x| x == held), "moved before");
    assert!(targets
        .windows(2)
        .all(|w| (w[1] - w[0]).abs() <= STEP_MM + 1e-9));
    assert!(
        (r.x_mm - (held - 3.0)).abs() < 1e-9,
        "followed to {}",
        r.x_mm
    );
}

#[test]
fn a_reset_after_a_long_latch_restarts_the_watchdog_at_its_hold_instead_of_retracting() {
    let mut r = pressed_at(3.0);
    let t0 = 1_000_000;
    master_estop(&mut r, t0);
    let held = r.x_mm;
    let mut t = t0;
    for _ in 0..400 {
        t += DT_US;
        tick(&mut r, t, None);
    }
    assert_eq!(
        r.core.watchdog(),
        Watchdog::Retracting,
        "2 s without commands"
    );
    r.stream(t, Message::Reset);
    let reset_at = t;
    // Still no command: it holds for retract − hold = 0.9 s, then retracts.
    loop {
        t += DT_US;
        let x = tick(&mut r, t, None);
        let since_ms = (t - reset_at) as f64 / 1000.0;
        if since_ms < 900.0 {
            assert_eq!(r.core.watchdog(), Watchdog::Holding, "{since_ms} ms");
            assert_eq!(x, held, "moved {since_ms} ms after the reset");
        } else {
            assert_eq!(r.core.watchdog(), Watchdog::Retracting);
            assert!(x < held, "no retraction once the master is silent too");
            break;
        }
    }
    assert_eq!(r.core.poll_timeout(), None);
    assert_eq!(r.core.status().limits.watchdog_trips, 0);
}
