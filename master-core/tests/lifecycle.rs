//! MasterCore's time and session lifecycle: heartbeats and the fade move on time alone
//! (`handle_timeout` at `poll_timeout`), events say what changed, and a reconnect restarts the
//! wire only — the force never jumps, the requested mode and a latched e-stop are re-sent.

mod common;

use common::{events, hc_core as core, pressing, sent, slave_hello, still_at, update};
use teleop_master_core::DeviceSample;
use teleop_master_core::{EStopOrigin, MasterConfig, MasterCore, MasterEvent};
use teleop_wire::{encode, EStopReason, Message, Mode, Role, SeqCounter, SessionCore, SessionId};

/// One 1 ms tick at `ms` with the stylus at `x`, an update every 5 ms while `fresh`; the force.
fn tick(core: &mut MasterCore, seq: &mut SeqCounter, ms: u64, x: f64, fresh: bool) -> f64 {
    tick_at(core, seq, ms, still_at(x), fresh)
}

/// [`tick`] with the stylus moving as `d` says.
fn tick_at(
    core: &mut MasterCore,
    seq: &mut SeqCounter,
    ms: u64,
    d: DeviceSample,
    fresh: bool,
) -> f64 {
    let t = ms * 1000;
    if fresh && ms % 5 == 0 {
        core.handle_datagram(t, &encode(&seq.wrap(t, update(0.08))));
    }
    core.handle_device(t, d);
    core.poll_force().expect("one force per tick").rendered_n
}

/// Hello, model with the stylus outside, then pressed 6 mm in until the force is steady
/// (~1.41 N).
fn pressed(core: &mut MasterCore, seq: &mut SeqCounter) -> Vec<f64> {
    core.handle_stream(0, &encode(&seq.wrap(0, slave_hello())));
    let mut f: Vec<f64> = (0..100).map(|ms| tick(core, seq, ms, -1.0, true)).collect();
    f.extend((100..1000).map(|ms| tick_at(core, seq, ms, pressing(-1.0, 6.0, ms - 100), true)));
    assert!((f[999] - 0.08 * 6f64.powf(1.6)).abs() < 0.01, "{}", f[999]);
    f
}

fn no_jump(f: &[f64], slew_n_per_tick: f64) {
    for (i, w) in f.windows(2).enumerate() {
        assert!(
            (w[1] - w[0]).abs() <= slew_n_per_tick + 1e-12,
            "jump at {i}: {} → {}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn time_alone_sends_the_hello_and_heartbeats_and_fades_a_silent_link() {
    let mut c = core();
    let mut seq = SeqCounter::default();
    assert_eq!(c.poll_timeout(), Some(0), "the Hello is due at once");
    c.handle_timeout(0);
    let first = sent(&mut c);
    assert!(matches!(first[0], Message::Hello(h) if h.role == Role::Master));
    assert!(matches!(first[1], Message::Heartbeat(_)));
    // Heartbeats every 100 ms on time alone, at the deadline poll_timeout gives.
    let mut heartbeats = Vec::new();
    let mut now = 0;
    while now < 1_000_000 {
        now = c.poll_timeout().expect("a heartbeat is always due");
        c.handle_timeout(now);
        if sent(&mut c)
            .iter()
            .any(|m| matches!(m, Message::Heartbeat(_)))
        {
            heartbeats.push(now);
        }
    }
    assert_eq!(heartbeats.first(), Some(&100_000));
    assert!(heartbeats.windows(2).all(|w| w[1] - w[0] == 100_000));

    // A pressed stylus, then the device stalls and the slave falls silent: handle_timeout
    // alone declares the link stale and fades to zero.
    let mut c = core();
    pressed(&mut c, &mut seq);
    events(&mut c);
    assert_eq!(c.status(999_000).fade, 1.0);
    let last_update_us = 995_000;
    let mut now = 999_000;
    let mut stale_at = None;
    while now < 2_000_000 {
        now = c.poll_timeout().unwrap();
        c.handle_timeout(now);
        for e in events(&mut c) {
            if let MasterEvent::LinkStale { link_age_ms } = e {
                assert!(link_age_ms.unwrap() > 250.0);
                stale_at.get_or_insert(now);
            }
        }
    }
    let stale_at = stale_at.expect("never stale");
    assert_eq!(
        stale_at,
        last_update_us + 250_001,
        "stale at the first µs past 250 ms"
    );
    assert_eq!(c.status(now).fade, 0.0);
    // The fade took fade_ms (50 ms) from the stale point on: 0 at 50 ms, not before.
    let mut d = core();
    let mut seq = SeqCounter::default();
    pressed(&mut d, &mut seq);
    d.handle_timeout(stale_at + 49_000);
    assert!(d.status(stale_at + 49_000).fade > 0.0);
    d.handle_timeout(stale_at + 50_000);
    assert_eq!(d.status(stale_at + 50_000).fade, 0.0);
    // The slave is heard again: fresh.
    d.handle_datagram(3_000_000, &encode(&seq.wrap(3_000_000, update(0.08))));
    d.handle_timeout(3_000_000);
    assert!(events(&mut d).contains(&MasterEvent::LinkFresh));
}

#[test]
fn a_quick_reconnect_keeps_the_force_without_a_jump_and_re_announces_mode_and_estop() {
    let mut c = core();
    let mut seq = SeqCounter::default();
    let mut f = pressed(&mut c, &mut seq);
    c.request_mode(1_000_000, Mode::Kv);
    assert!(events(&mut c).contains(&MasterEvent::ModeRequested { mode: Mode::Kv }));
    // The link drops (no ack yet) and comes back 30 ms later as a new session.
    c.handle_disconnected(1_000_000);
    assert_eq!(events(&mut c), vec![MasterEvent::Disconnected]);
    sent(&mut c);
    for ms in 1000..1030 {
        f.push(tick(&mut c, &mut seq, ms, 6.0, false));
    }
    assert!(sent(&mut c).is_empty(), "nothing is sent without a session");
    let id = SessionId(42);
    c.handle_connected(1_030_000, id);
    let hello = sent(&mut c);
    assert!(
        matches!(hello[0], Message::Hello(h) if h.session_id == id && h.role == Role::Master),
        "{hello:?}"
    );
    assert!(
        matches!(hello[1], Message::ModeSwitch(m) if m.mode == Mode::Kv),
        "the requested mode is re-announced: {hello:?}"
    );
    assert_eq!(hello.len(), 2, "no e-stop to re-send");
    assert_eq!(
        events(&mut c),
        vec![
            MasterEvent::Connected { session: id },
            MasterEvent::ModeRequested { mode: Mode::Kv }
        ]
    );
    // The new session's slave numbers from 0 again: accepted (the old newest-wins would have
    // dropped them as stale), and the force carries on.
    let mut seq2 = SeqCounter::default();
    c.handle_stream(1_030_000, &encode(&seq2.wrap(1_030_000, slave_hello())));
    let received = c.status(1_030_000).counters.wire.received;
    for ms in 1030..2000 {
        f.push(tick(&mut c, &mut seq2, ms, 6.0, true));
    }
    assert!(c.status(2_000_000).counters.wire.received > received + 150);
    assert!((f.last().unwrap() - 0.08 * 6f64.powf(1.6)).abs() < 0.01);
    let min_after = f[1000..].iter().copied().fold(f64::MAX, f64::min);
    assert!(
        min_after > 1.3,
        "the force dipped to {min_after} over the reconnect"
    );
    no_jump(&f, 0.5);

    // An e-stop latched before a reconnect is latched after it, and re-sent.
    events(&mut c);
    c.estop(2_000_000, EStopReason::Operator);
    assert_eq!(
        events(&mut c),
        vec![MasterEvent::EStopLatched {
            reason: EStopReason::Operator,
            origin: EStopOrigin::Local
        }]
    );
    c.handle_disconnected(2_000_000);
    c.handle_connected(2_010_000, SessionId(43));
    let again = sent(&mut c);
    assert!(
        again
            .iter()
            .any(|m| matches!(m, Message::EStop(e) if e.reason == EStopReason::Operator)),
        "{again:?}"
    );
    assert_eq!(
        c.status(2_010_000).estop,
        Some(EStopReason::Operator.code())
    );
    let mut g = vec![*f.last().unwrap()];
    let mut seq3 = SeqCounter::default();
    for ms in 2010..2200 {
        g.push(tick(&mut c, &mut seq3, ms, 6.0, true));
    }
    assert_eq!(*g.last().unwrap(), 0.0, "latched: the force fades out");
    no_jump(&g, 0.5);
    c.reset(2_200_000);
    assert!(events(&mut c).contains(&MasterEvent::EStopReset));
    assert!(sent(&mut c).contains(&Message::Reset));
    for ms in 2200..2600 {
        g.push(tick(&mut c, &mut seq3, ms, 6.0, true));
    }
    assert!((g.last().unwrap() - 0.08 * 6f64.powf(1.6)).abs() < 0.01);
    no_jump(&g, 0.5);
}

#[test]
fn an_idle_core_sends_nothing_until_connected_and_reports_first_contact() {
    let mut c = MasterCore::idle(MasterConfig::default()).unwrap();
    assert!(!c.session().linked());
    for ms in 0..200 {
        c.handle_device(ms * 1000, still_at(0.0));
        assert_eq!(c.poll_force().unwrap().rendered_n, 0.0);
    }
    assert!(sent(&mut c).is_empty());
    c.handle_connected(200_000, SessionId(9));
    assert!(matches!(sent(&mut c)[0], Message::Hello(h) if h.session_id == SessionId(9)));
    let mut seq = SeqCounter::default();
    c.handle_stream(201_000, &encode(&seq.wrap(201_000, slave_hello())));
    c.handle_datagram(201_000, b"junk");
    let e = events(&mut c);
    assert!(e.contains(&MasterEvent::PeerHello), "{e:?}");
    assert!(e.contains(&MasterEvent::Refused { invalid: 1 }), "{e:?}");
    assert!(c.status(201_000).connected);
}

#[test]
fn a_restarted_slave_whose_model_starts_over_never_makes_the_force_jump() {
    // Pressed at ~1.41 N; the slave dies and a new one (a fresh core: no valid model yet, then
    // one far stiffer) is heard in a new session 100 ms later, inside the stale window.
    let mut c = core();
    let mut seq = SeqCounter::default();
    let mut f = pressed(&mut c, &mut seq);
    c.handle_disconnected(1_000_000);
    for ms in 1000..1100 {
        f.push(tick(&mut c, &mut seq, ms, 6.0, false));
    }
    assert!(f[1099] > 1.3, "the force is still on: {}", f[1099]);
    c.handle_connected(1_100_000, SessionId(2));
    let mut seq2 = SeqCounter::default();
    c.handle_stream(1_100_000, &encode(&seq2.wrap(1_100_000, slave_hello())));
    let not_yet = |k| match update(k) {
        Message::ParameterUpdate(p) => {
            Message::ParameterUpdate(teleop_wire::ParameterUpdate { valid: false, ..p })
        }
        _ => unreachable!(),
    };
    for ms in 1100..2000 {
        let t = ms * 1000;
        if ms % 5 == 0 {
            let m = if ms < 1300 { not_yet(0.5) } else { update(0.5) };
            c.handle_datagram(t, &encode(&seq2.wrap(t, m)));
        }
        c.handle_device(t, still_at(6.0));
        f.push(c.poll_force().unwrap().rendered_n);
    }
    let low = f[1100..1300].iter().copied().fold(f64::MAX, f64::min);
    assert_eq!(low, 0.0, "no valid model: the force went to 0");
    // The stiff model would saturate at 3.3 N here; what its energy under the still stylus
    // costs beyond what the old model's refund pays is not lent to it: the first contact's
    // re-index (master-core/src/reindex.rs) puts its surface as deep as the refund pays, and
    // the commands carry that offset.
    let last = *f.last().unwrap();
    assert!(
        last > f[1099] && last < 3.3,
        "as far as the refund pays: {last}"
    );
    assert!(c.offset_mm() > 0.0, "offset {}", c.offset_mm());
    no_jump(&f, 0.5);
}

#[test]
fn a_stop_ramps_the_force_linearly_to_zero_over_stop_ramp_ms_and_commands_no_more() {
    let mut c = core();
    let mut seq = SeqCounter::default();
    let f0 = *pressed(&mut c, &mut seq).last().unwrap();
    sent(&mut c);
    assert!(!c.shutdown_done());
    c.handle_shutdown(1_000_000);
    assert!(!c.shutdown_done(), "the force is still on");
    // The slave still speaks and the stylus stays pressed: the ramp ignores both.
    let mut ramp = Vec::new();
    for ms in 1000..1100 {
        ramp.push(tick(&mut c, &mut seq, ms, 6.0, true));
        if ms == 1010 {
            c.handle_shutdown(ms * 1000); // a second call keeps the first ramp
        }
        if c.shutdown_done() {
            break;
        }
    }
    let stop_ramp_ms = c.config().stop_ramp_ms;
    assert_eq!(stop_ramp_ms, 20.0);
    assert_eq!(ramp.len(), 21, "done on the tick 20 ms in: {ramp:?}");
    for (k, f) in ramp.iter().enumerate() {
        let want = f0 * (1.0 - k as f64 / stop_ramp_ms);
        assert!(
            (f - want).abs() < 1e-12,
            "tick {k}: {f} N, the ramp {want} N"
        );
    }
    assert_eq!(*ramp.last().unwrap(), 0.0, "exactly zero at the end");
    no_jump(&ramp, f0 / stop_ramp_ms + 1e-12);
    let after = sent(&mut c);
    assert!(
        !after
            .iter()
            .any(|m| matches!(m, Message::PositionCommand(_) | Message::WaveVariable(_))),
        "commands after the stop: {after:?}"
    );
    // Further ticks stay at zero.
    assert_eq!(tick(&mut c, &mut seq, 1100, 6.0, true), 0.0);
    assert!(c.shutdown_done());

    // Without a device (non-finite samples) the same ramp; with no force, done at once.
    let mut d = core();
    let mut seq = SeqCounter::default();
    let f0 = *pressed(&mut d, &mut seq).last().unwrap();
    d.handle_shutdown(1_000_000);
    let nan = teleop_master_core::DeviceSample {
        x_mm: f64::NAN,
        xdot_mm_s: f64::NAN,
    };
    d.handle_device(1_005_000, nan);
    let f = d.poll_force().unwrap().rendered_n;
    assert!((f - 0.75 * f0).abs() < 1e-12, "{f}");
    let mut idle = MasterCore::idle(MasterConfig::default()).unwrap();
    idle.handle_shutdown(0);
    idle.handle_device(0, still_at(0.0));
    assert!(idle.shutdown_done());
}

#[test]
fn the_stop_ramp_must_end_within_50_ms_and_keep_within_the_slew_limit() {
    let err = |cfg: MasterConfig| cfg.validate().unwrap_err().to_string();
    let ok = MasterConfig::default();
    ok.validate().unwrap();
    let long = MasterConfig {
        stop_ramp_ms: 60.0,
        ..ok
    };
    assert!(err(long).contains("stop_ramp_ms"), "{}", err(long));
    // 3.3 N over 20 ms is 165 N/s: a slew limit of 100 N/s cannot follow it.
    let slow = MasterConfig {
        slew_n_per_s: 100.0,
        ..ok
    };
    assert!(err(slow).contains("stop_ramp_ms"), "{}", err(slow));
    MasterConfig {
        slew_n_per_s: 100.0,
        stop_ramp_ms: 33.0,
        ..ok
    }
    .validate()
    .unwrap();
}
