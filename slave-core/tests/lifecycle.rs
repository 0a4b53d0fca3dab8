//! SlaveCore's time and session lifecycle: the watchdog moves on time alone
//! (`handle_timeout` at `poll_timeout`), events say what changed, and a reconnect restarts the
//! wire only — the new session's commands (numbered from 0 again) are tracked, the old
//! session's pending mode switch is forgotten, a latched e-stop is re-sent and still holds.

mod common;

use common::{master_hello as hello, Rig};
use teleop_slave_core::{EStopOrigin, Engagement, SlaveConfig, SlaveCore, SlaveEvent, Watchdog};
use teleop_wire::{
    decode, EStop, EStopReason, Hello, Latches, Message, Mode, ModeSwitch, Role, SeqCounter,
    SessionCore, SessionId,
};

#[test]
fn the_watchdog_holds_then_retracts_on_time_alone_at_the_deadlines_poll_timeout_gives() {
    let mut r = Rig::new();
    assert_eq!(r.core.poll_timeout(), None, "waiting: nothing due");
    r.stream(0, hello());
    r.track(0, 20, 3.0);
    assert_eq!(r.core.watchdog(), Watchdog::Tracking);
    let last_cmd = 19 * 5000;
    let e = r.events();
    assert!(e.contains(&SlaveEvent::PeerHello), "{e:?}");
    assert!(e.contains(&SlaveEvent::Watchdog {
        from: Watchdog::Waiting,
        to: Watchdog::Tracking
    }));
    // No more samples, no more commands: time alone.
    let hold_at = r.core.poll_timeout().unwrap();
    assert_eq!(hold_at, last_cmd + 100_001);
    r.core.handle_timeout(hold_at - 1);
    assert_eq!(r.core.watchdog(), Watchdog::Tracking);
    r.core.handle_timeout(hold_at);
    assert_eq!(
        r.events(),
        vec![
            SlaveEvent::Watchdog {
                from: Watchdog::Tracking,
                to: Watchdog::Holding
            },
            SlaveEvent::Aligning { hold_mm: 3.0 }
        ]
    );
    assert_eq!(r.core.engagement(), Engagement::Aligning);
    let retract_at = r.core.poll_timeout().unwrap();
    assert_eq!(retract_at, last_cmd + 1_000_001);
    r.core.handle_timeout(retract_at);
    assert_eq!(r.core.watchdog(), Watchdog::Retracting);
    assert_eq!(r.core.poll_timeout(), None);
    assert_eq!(r.core.status().limits.watchdog_trips, 1);
    // handle_timeout and the next sample agree: no second trip, no second event.
    r.sample(retract_at + 5000);
    assert_eq!(r.core.status().limits.watchdog_trips, 1);
    assert_eq!(
        r.events(),
        vec![SlaveEvent::Watchdog {
            from: Watchdog::Holding,
            to: Watchdog::Retracting
        }]
    );
}

#[test]
fn a_new_session_tracks_its_own_commands_and_forgets_the_old_sessions_mode_point() {
    let mut r = Rig::new();
    r.stream(0, hello());
    r.track(0, 200, 1.0);
    // A mode switch whose sequence point never came in the old session.
    r.stream(
        1_000_000,
        Message::ModeSwitch(ModeSwitch {
            mode: Mode::Kv,
            at_seq: 10_000,
        }),
    );
    r.sample(1_000_000);
    assert_eq!(r.core.status().pending_mode, Some(Mode::Kv));
    r.core.handle_disconnected(1_000_000);
    assert!(r.events().contains(&SlaveEvent::Disconnected));
    for i in 0..30 {
        r.sample(1_005_000 + i * 5000);
    }
    assert!(r.sent().is_empty(), "nothing is sent without a session");
    assert_eq!(r.core.watchdog(), Watchdog::Holding, "the watchdog held");
    r.events();
    let held = r.x_mm;
    r.core.handle_connected(1_200_000, SessionId(8));
    assert_eq!(
        r.events(),
        vec![SlaveEvent::Connected {
            session: SessionId(8)
        }]
    );
    assert_eq!(r.core.status().pending_mode, None);
    assert!(!r.core.status().connected);
    // Still holding until the new session's first command.
    assert_eq!(r.sample(1_200_000), held);
    assert_eq!(r.core.watchdog(), Watchdog::Holding);
    // The new master numbers from 0: its commands are accepted (the old newest-wins would
    // have refused them as stale), but the robot waits for alignment: 3 mm away, it holds.
    r.seq = SeqCounter::default();
    r.stream(1_205_000, hello());
    assert_eq!(r.track(1_205_000, 20, 4.0), held);
    assert_eq!(r.core.watchdog(), Watchdog::Tracking);
    assert_eq!(r.core.engagement(), Engagement::Aligning);
    let a = r.core.status().alignment.expect("waiting for alignment");
    assert!((a.distance_mm.unwrap() - 3.0).abs() < 1e-9 && a.align_mm == 1.0);
    // Within 1 mm it follows again, then at the speed limit to 4 mm.
    r.track(1_305_000, 1, held + 0.9);
    assert_eq!(r.core.engagement(), Engagement::Following);
    assert!(r.events().iter().any(
        |e| matches!(e, SlaveEvent::Engaged { distance_mm } if (distance_mm - 0.9).abs() < 1e-9)
    ));
    let last = r.track(1_310_000, 100, 4.0);
    assert!(
        (last - 4.0).abs() < 1e-9,
        "tracking the new session: {last}"
    );
    assert_eq!(r.core.status().counters.wire.stale, 0);
    let hellos: Vec<Hello> = r
        .sent()
        .into_iter()
        .filter_map(|m| match m {
            Message::Hello(h) => Some(h),
            _ => None,
        })
        .collect();
    assert_eq!(hellos.len(), 1);
    assert_eq!(hellos[0].session_id, SessionId(8));
    assert_eq!(hellos[0].role, Role::Slave);
}

#[test]
fn a_latched_estop_survives_a_reconnect_is_re_sent_and_no_command_moves_the_robot() {
    let mut r = Rig::new();
    r.stream(0, hello());
    r.track(0, 50, 2.0);
    r.stream(
        250_000,
        Message::EStop(EStop {
            reason: EStopReason::Operator,
        }),
    );
    r.sample(250_000);
    assert!(r.events().contains(&SlaveEvent::EStopLatched {
        reason: EStopReason::Operator,
        origin: EStopOrigin::Peer
    }));
    let held = r.x_mm;
    r.core.handle_disconnected(255_000);
    r.core.handle_connected(300_000, SessionId(9));
    // The master's latch goes back up as the master's (not as an e-stop of the slave's own).
    let sent = r.sent();
    assert!(
        matches!(sent[..], [Message::SafetyState(s)] if s.latches == Latches {
            master: Some(EStopReason::Operator),
            slave: None,
        } && s.hold_mm == Some(held)),
        "the latch is re-sent first: {sent:?}"
    );
    r.seq = SeqCounter::default();
    r.stream(300_000, hello());
    for i in 0..100 {
        let t = 300_000 + i * 5000;
        r.command(t, 10.0);
        assert_eq!(r.sample(t), held, "a command moved the robot while latched");
    }
    assert_eq!(r.core.estop_reason(), Some(EStopReason::Operator));
    r.stream(800_000, Message::Reset);
    assert!(r.events().contains(&SlaveEvent::EStopReset));
    // After the reset it waits for the stylus (8 mm away), then follows.
    assert_eq!(r.track(800_000, 10, 10.0), held);
    r.track(850_000, 1, held + 0.5);
    r.track(855_000, 100, 10.0);
    assert!(
        (r.x_mm - 10.0).abs() < 1e-9,
        "tracking after the reset: {}",
        r.x_mm
    );
}

#[test]
fn an_idle_core_sends_nothing_and_waits() {
    let mut c = SlaveCore::idle(SlaveConfig::default()).unwrap();
    assert!(!c.session().linked());
    c.estop(0, EStopReason::Operator);
    assert!(c.poll_transmit().is_none());
    c.handle_connected(1000, SessionId(3));
    let t = c.poll_transmit().expect("the latch goes out on connect");
    assert!(matches!(decode(&t.bytes).unwrap().body, Message::EStop(_)));
    assert_eq!(c.watchdog(), Watchdog::Waiting);
}
