//! The e-stop at the master, in virtual time (docs/ARCHITECTURE.md#e-stop-and-re-engagement):
//! while any latch holds — the master's own, the slave's own, or the master's as the slave
//! still holds it — no motion command goes out (position or wave variable) and the force fades
//! out; only the master's reset clears them; and what the slave reports about alignment shows
//! in the status with the stylus's distance.

mod common;

use common::{events, sent, slave_hello, still_at, update};
use teleop_master_core::{EStopOrigin, MasterConfig, MasterCore, MasterEvent};
use teleop_wire::{
    encode, EStop, EStopReason, Latches, Message, Mode, SafetyState, SeqCounter, SessionCore,
    SessionId,
};

/// Motion commands among `messages`: position commands and wave variables.
fn motion(messages: &[Message]) -> usize {
    messages
        .iter()
        .filter(|m| matches!(m, Message::PositionCommand(_) | Message::WaveVariable(_)))
        .count()
}

/// The slave talking to `core`: its sequence numbers.
struct Slave(SeqCounter);

impl Slave {
    fn stream(&mut self, core: &mut MasterCore, t_us: u64, body: Message) {
        core.handle_stream(t_us, &encode(&self.0.wrap(t_us, body)));
    }

    fn state(&mut self, core: &mut MasterCore, t_us: u64, latches: Latches, hold: Option<f64>) {
        let s = SafetyState {
            latches,
            hold_mm: hold,
            align_mm: 1.0,
        };
        self.stream(core, t_us, Message::SafetyState(s));
    }
}

/// `ms` 1-ms ticks from `from_ms` with the stylus at `x`, a model update every 5 ms; what was
/// sent.
fn run(core: &mut MasterCore, slave: &mut Slave, from_ms: u64, ms: u64, x: f64) -> Vec<Message> {
    for t in from_ms..from_ms + ms {
        if t % 5 == 0 {
            core.handle_datagram(t * 1000, &encode(&slave.0.wrap(t * 1000, update(0.08))));
        }
        core.handle_device(t * 1000, still_at(x));
        core.poll_force();
    }
    sent(core)
}

fn linked(mode: Mode) -> (MasterCore, Slave) {
    let mut c = MasterCore::new(
        MasterConfig {
            mode,
            ..MasterConfig::default()
        },
        SessionId(1),
    )
    .unwrap();
    let mut s = Slave(SeqCounter::default());
    s.stream(&mut c, 0, slave_hello());
    // The first model arrives with the stylus above its surface: no offset to re-index
    // (master-core/src/reindex.rs), the commands are the stylus.
    run(&mut c, &mut s, 0, 100, -1.0);
    events(&mut c);
    (c, s)
}

#[test]
fn no_motion_command_leaves_while_the_masters_latch_holds_and_the_reset_resumes_them() {
    let (mut c, mut s) = linked(Mode::Wave);
    c.estop(100_000, EStopReason::Operator);
    let latched = run(&mut c, &mut s, 100, 1000, 17.6);
    assert!(matches!(latched[0], Message::EStop(e) if e.reason == EStopReason::Operator));
    assert_eq!(motion(&latched), 0, "motion commands while latched");
    assert!(
        latched.iter().any(|m| matches!(m, Message::Heartbeat(_))),
        "the heartbeats go on"
    );
    let st = c.status(1_100_000);
    assert_eq!(st.latches.master, Some(EStopReason::Operator));
    assert_eq!(st.estop, Some(EStopReason::Operator.code()));
    assert_eq!(st.fade, 0.0);
    c.reset(1_100_000);
    let after = run(&mut c, &mut s, 1100, 100, 17.6);
    assert!(after.contains(&Message::Reset));
    assert_eq!(
        motion(&after),
        200,
        "a command and a wave variable per tick"
    );
}

#[test]
fn the_slaves_own_latch_stops_the_commands_too_until_the_slave_reports_it_cleared() {
    let (mut c, mut s) = linked(Mode::Hc);
    s.stream(
        &mut c,
        100_000,
        Message::EStop(EStop {
            reason: EStopReason::ForceLimit,
        }),
    );
    assert_eq!(
        events(&mut c),
        vec![MasterEvent::EStopLatched {
            reason: EStopReason::ForceLimit,
            origin: EStopOrigin::Peer
        }]
    );
    let slave_latch = Latches {
        master: None,
        slave: Some(EStopReason::ForceLimit),
    };
    s.state(&mut c, 100_000, slave_latch, Some(4.0));
    assert_eq!(motion(&run(&mut c, &mut s, 100, 500, 6.0)), 0);
    let st = c.status(600_000);
    assert_eq!(st.latches, slave_latch);
    // The slave's own reset cleared its latch: the master hears it and sends commands again
    // (the slave waits for alignment: the stylus is 2 mm away).
    s.state(&mut c, 600_000, Latches::NONE, Some(4.0));
    assert!(events(&mut c).contains(&MasterEvent::EStopReset));
    assert_eq!(motion(&run(&mut c, &mut s, 600, 100, 6.0)), 100);
    let a = c.status(700_000).alignment.expect("waiting for alignment");
    assert!((a.distance_mm.unwrap() - 2.0).abs() < 1e-9 && a.align_mm == 1.0);
}

#[test]
fn a_master_latch_the_slave_still_holds_shows_and_stops_the_commands_until_a_reset_here() {
    // A master that came back without its latch (restarted, or reset while the link was down)
    // hears from the slave that the master's latch still holds there.
    let (mut c, mut s) = linked(Mode::Hc);
    let held = Latches {
        master: Some(EStopReason::Operator),
        slave: None,
    };
    s.state(&mut c, 100_000, held, Some(1.8));
    assert_eq!(
        events(&mut c),
        vec![
            MasterEvent::EStopLatched {
                reason: EStopReason::Operator,
                origin: EStopOrigin::Local
            },
            MasterEvent::Aligning { hold_mm: 1.8 }
        ]
    );
    assert_eq!(motion(&run(&mut c, &mut s, 100, 300, 19.8)), 0);
    let st = c.status(400_000);
    assert_eq!(st.latches, held);
    let a = st.alignment.unwrap();
    assert!((a.distance_mm.unwrap() - 18.0).abs() < 1e-9, "{a:?}");
    // The reset here: commands at once; a report the slave sent before the Reset reached it
    // does not bring the latch back.
    c.reset(400_000);
    assert!(events(&mut c).contains(&MasterEvent::EStopReset));
    s.state(&mut c, 401_000, held, Some(1.8));
    assert_eq!(c.status(401_000).latches, Latches::NONE, "a stale report");
    assert_eq!(motion(&run(&mut c, &mut s, 401, 100, 19.8)), 100);
    s.state(&mut c, 501_000, Latches::NONE, Some(1.8));
    s.state(&mut c, 502_000, Latches::NONE, None);
    assert_eq!(events(&mut c), vec![MasterEvent::Engaged]);
    assert_eq!(c.status(502_000).alignment, None);
    // From now on a report of the master's latch counts again (a new e-stop).
    s.state(&mut c, 503_000, held, Some(1.8));
    assert_eq!(c.status(503_000).latches, held);
}
