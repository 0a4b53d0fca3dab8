//! SlaveCore's safety behaviour in virtual time: watchdog, e-stop, limits, bad input, replay,
//! mode switches. The core is driven directly with encoded envelopes, as the lab and the live
//! binary drive it.

mod common;

use common::Rig;
use teleop_slave_core::{SlaveConfig, SlaveSample, Watchdog};
use teleop_wire::{
    encode, EStop, EStopReason, Envelope, Message, Mode, ModeSwitch, PositionCommand, SessionCore,
    TOOL_AXIS,
};

#[test]
fn watchdog_holds_after_100_ms_and_retracts_after_1_s() {
    let mut r = Rig::new();
    // Make contact so that a surface is known: press on a "tissue" at x ≥ 0.
    for i in 0..400u64 {
        let t = i * 5_000;
        for k in 0..5 {
            r.command(t + k * 1_000, 3.0);
        }
        r.force_n = (0.4 * r.x_mm).max(0.0);
        r.step(t + 5_000);
    }
    assert!(r.core.status().in_contact);
    let surface = r.core.status().surface_mm.unwrap();
    assert!(
        (2.0..=3.0).contains(&r.x_mm),
        "tracking the 3 mm command: {}",
        r.x_mm
    );
    let last_cmd = 399 * 5_000 + 4_000;
    // Commands stop. Samples continue every 5 ms.
    let mut states = Vec::new();
    let mut t = 400 * 5_000;
    while t <= last_cmd + 1_600_000 {
        let held_before = r.x_mm;
        r.force_n = (0.4 * r.x_mm).max(0.0);
        let target = r.step(t);
        let wd = r.core.status().watchdog;
        let age_ms = (t - last_cmd) as f64 / 1000.0;
        match wd {
            Watchdog::Tracking => assert!(age_ms <= 100.0, "tracking at {age_ms} ms"),
            Watchdog::Holding => {
                assert!(age_ms > 100.0 && age_ms <= 1000.0, "holding at {age_ms} ms");
                assert_eq!(target, held_before, "holding means no motion");
            }
            Watchdog::Retracting => {
                assert!(age_ms > 1000.0, "retracting at {age_ms} ms");
                assert!(target <= held_before, "retracting never goes deeper");
                assert!(held_before - target <= 92.0 * 0.005 + 1e-9, "speed-limited");
            }
            Watchdog::Waiting => panic!("never waiting after commands"),
        }
        states.push(wd);
        t += 5_000;
    }
    assert!(states.contains(&Watchdog::Holding) && states.contains(&Watchdog::Retracting));
    // Retracted to the pre-contact position: 2 mm above the detected surface.
    assert!(
        (r.x_mm - (surface - 2.0)).abs() < 1e-9,
        "x = {}, surface = {surface}",
        r.x_mm
    );
    assert_eq!(r.core.status().limits.watchdog_trips, 1);
    // Commands again: the watchdog tracks, but the robot waits for the stylus to come within
    // 1 mm of where it holds; then it follows, speed-limited (no jump).
    let before = r.x_mm;
    r.command(t, 3.0);
    assert_eq!(r.step(t + 1000), before, "3 mm command while not aligned");
    assert_eq!(r.core.status().watchdog, Watchdog::Tracking);
    r.command(t + 5_000, before + 0.8);
    let aligned = r.step(t + 6_000);
    assert!((aligned - (before + 0.46)).abs() < 1e-9, "{aligned}");
    r.command(t + 10_000, 3.0);
    let after = r.step(t + 11_000);
    assert!(after > aligned && after - aligned <= 0.46 + 1e-9);
}

#[test]
fn estop_latches_until_reset() {
    let mut r = Rig::new();
    r.command(0, 1.0);
    r.step(5_000);
    r.stream(
        6_000,
        Message::EStop(EStop {
            reason: EStopReason::Operator,
        }),
    );
    let held = r.x_mm;
    for i in 2..100u64 {
        r.command(i * 5_000 - 1_000, 10.0);
        assert_eq!(r.step(i * 5_000), held, "latched: commands are ignored");
    }
    assert_eq!(r.core.status().estop, Some(EStopReason::Operator.code()));
    r.stream(500_000, Message::Reset);
    r.command(501_000, 10.0);
    assert_eq!(r.step(505_000), held, "reset, but the stylus is 9 mm away");
    assert_eq!(r.core.status().estop, None);
    r.command(506_000, held + 1.0);
    assert!(r.step(510_000) > held, "aligned within 1 mm: following");
}

#[test]
fn force_above_the_estop_limit_latches_it() {
    let mut r = Rig::new();
    r.command(0, 5.0);
    r.force_n = 20.0;
    r.step(5_000);
    assert_eq!(r.core.status().estop, Some(EStopReason::ForceLimit.code()));
}

#[test]
fn limits_clamp_the_target() {
    let mut r = Rig::new();
    // Far command: 0.46 mm per 5 ms at most (92 mm/s).
    r.command(0, 40.0);
    assert!((r.step(5_000) - 0.46).abs() < 1e-12);
    // Beyond the workspace: clamped at 50 mm.
    for i in 2..400u64 {
        r.command(i * 5_000 - 1_000, 80.0);
        r.step(i * 5_000);
    }
    assert_eq!(r.x_mm, 50.0);
    let hits = r.core.status().limits;
    assert!(hits.workspace > 0 && hits.speed > 0);
    // Force above force_max: no deeper, but retreat allowed.
    r.force_n = 9.0;
    r.command(2_000_000, 60.0);
    assert_eq!(r.step(2_005_000), 50.0);
    r.command(2_006_000, 45.0);
    assert!(r.step(2_010_000) < 50.0);
    assert!(r.core.status().limits.force > 0);
}

#[test]
fn malformed_non_finite_and_replayed_datagrams_never_move_the_robot() {
    let mut r = Rig::new();
    r.command(0, 2.0);
    let t0 = r.step(5_000);
    // Garbage, truncated and NaN-carrying datagrams.
    r.core.handle_datagram(6_000, b"not an envelope");
    let mut pos = [0.0; 3];
    pos[TOOL_AXIS] = f64::NAN;
    let nan = Envelope::new(
        1000,
        6_000,
        Message::PositionCommand(PositionCommand {
            x_mm: pos,
            xdot_mm_s: [0.0; 3],
            model_version: None,
        }),
    );
    r.core.handle_datagram(6_000, &encode(&nan));
    let bytes = encode(&nan);
    r.core.handle_datagram(6_000, &bytes[..bytes.len() - 3]);
    assert_eq!(r.core.status().counters.wire.invalid, 3);
    // A replayed (old-sequence) command is dropped as stale.
    let mut old_pos = [0.0; 3];
    old_pos[TOOL_AXIS] = -30.0;
    let replay = Envelope::new(
        0,
        0,
        Message::PositionCommand(PositionCommand {
            x_mm: old_pos,
            xdot_mm_s: [0.0; 3],
            model_version: None,
        }),
    );
    r.core.handle_datagram(7_000, &encode(&replay));
    assert_eq!(r.core.status().counters.wire.stale, 1);
    // A NaN sensor sample is ignored too.
    r.core.handle_sample(
        8_000,
        SlaveSample {
            x_mm: f64::NAN,
            xdot_mm_s: 0.0,
            force_n: 0.0,
        },
    );
    assert_eq!(r.core.poll_actuation().unwrap().x_target_mm, t0);
    assert_eq!(r.core.status().counters.invalid_samples, 1);
    let t1 = r.step(10_000);
    assert!(
        t1 >= t0 && t1 <= 2.0,
        "still tracking the valid 2 mm command: {t1}"
    );
}

#[test]
fn mode_switch_happens_at_the_agreed_sequence_point() {
    let mut r = Rig::new();
    r.command(0, 0.0);
    r.step(5_000);
    let next = r.seq.peek();
    // The switch itself takes number `next`; the commands after it take next + 1, next + 2.
    r.stream(
        6_000,
        Message::ModeSwitch(ModeSwitch {
            mode: Mode::Direct,
            at_seq: next + 2,
        }),
    );
    // Commands before the sequence point: still hc.
    r.command(7_000, 0.0);
    r.step(10_000);
    assert_eq!(r.core.status().mode, Mode::Hc);
    assert_eq!(r.core.status().pending_mode, Some(Mode::Direct));
    r.command(11_000, 0.0);
    // The first command at or after at_seq switches, and the slave acknowledges.
    r.core.handle_sample(15_000, SlaveSample::default());
    let mut acked = false;
    let mut forces = 0;
    while let Some(tx) = r.core.poll_transmit() {
        let env = teleop_wire::decode(&tx.bytes).unwrap();
        match env.body {
            Message::ModeAck(a) => {
                acked = a.mode == Mode::Direct;
            }
            Message::ForceSample(_) => forces += 1,
            _ => {}
        }
    }
    assert_eq!(r.core.status().mode, Mode::Direct);
    assert!(acked, "ModeAck sent");
    assert_eq!(forces, 1, "direct mode sends the measured force upstream");
}

#[test]
fn a_static_forgetting_factor_is_honoured() {
    let cfg = SlaveConfig {
        lambda_static: Some(0.995),
        ..SlaveConfig::default()
    };
    assert_eq!(
        cfg.forgetting().unwrap(),
        teleop_control::forgetting::Forgetting::Static(0.995)
    );
    assert_eq!(
        SlaveConfig {
            lambda_static: Some(1.5),
            ..SlaveConfig::default()
        }
        .validate()
        .unwrap_err()
        .name,
        "lambda"
    );
    assert!(matches!(
        SlaveConfig::default().forgetting().unwrap(),
        teleop_control::forgetting::Forgetting::Adaptive(_)
    ));
}

#[test]
fn a_tool_first_seen_outside_the_workspace_gets_a_first_target_on_its_edge() {
    for (x_mm, edge_mm) in [(89.5, 50.0), (-70.0, -50.0)] {
        let mut r = Rig::new();
        r.x_mm = x_mm;
        // Waiting (no command yet): the first target is the tool's position, clamped.
        assert_eq!(r.sample(5_000), edge_mm, "tool at {x_mm} mm");
        // Commanded beyond the same edge: the target stays on it.
        for i in 2..50u64 {
            r.command(i * 5_000 - 1_000, 2.0 * x_mm);
            assert_eq!(r.step(i * 5_000), edge_mm);
        }
        // The e-stop's hold stays on it too.
        r.core.estop(300_000, EStopReason::Operator);
        r.x_mm = x_mm;
        assert_eq!(r.sample(305_000), edge_mm);
    }
}

#[test]
fn a_stopping_core_holds_its_target_at_once_and_whatever_commands_still_arrive() {
    let mut r = Rig::new();
    let before = r.track(0, 20, 10.0);
    assert!(before > 5.0 && before < 10.0, "{before}");
    r.core.handle_shutdown(100_000);
    let hold = r.core.poll_actuation().expect("the hold goes out at once");
    assert_eq!(hold.x_target_mm, before);
    // Commands still arriving (the link is closing) do not move it.
    assert_eq!(r.track(100_000, 20, 30.0), before);
    assert_eq!(r.core.watchdog(), Watchdog::Tracking);
    // A core that never had a sample has nothing to hold.
    let mut idle = Rig::new();
    idle.core.handle_shutdown(0);
    assert_eq!(idle.core.poll_actuation(), None);
}
