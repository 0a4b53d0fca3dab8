//! The first contact's re-index in virtual time: a model that arrives with the stylus deep
//! inside its surface is rendered on the stylus (nothing stored, no cut), the commands carry
//! the offset so the slave is put at the depth the hand feels, they say which model is
//! rendered, and the offset closes only while the stylus moves inward.

mod common;

use common::{sent, slave_hello, still_at, update};
use teleop_master_core::{DeviceSample, MasterConfig, MasterCore};
use teleop_wire::{encode, Message, Mode, SeqCounter, SessionCore, SessionId, TOOL_AXIS};

fn core(reindex: bool) -> MasterCore {
    MasterCore::new(
        MasterConfig {
            mode: Mode::Hc,
            reindex,
            ..MasterConfig::default()
        },
        SessionId(1),
    )
    .unwrap()
}

/// The commands sent: (x on the tool axis, the model version).
fn commands(c: &mut MasterCore) -> Vec<(f64, Option<u64>)> {
    sent(c)
        .into_iter()
        .filter_map(|m| match m {
            Message::PositionCommand(p) => Some((p.x_mm[TOOL_AXIS], p.model_version)),
            _ => None,
        })
        .collect()
}

/// The slave's Hello, then 300 ms with the stylus still at `x_mm` and no model; then a model on
/// the surface 0 (0.3 N/mm^1.6) every 5 ms for `ms` more.
fn arrive(c: &mut MasterCore, x_mm: f64, ms: u64) -> SeqCounter {
    let mut seq = SeqCounter::default();
    c.handle_stream(0, &encode(&seq.wrap(0, slave_hello())));
    for t in 0..300 {
        c.handle_device(t * 1000, still_at(x_mm));
        c.poll_force();
    }
    let before = commands(c);
    assert!(
        before.iter().all(|&(x, v)| x == x_mm && v.is_none()),
        "{before:?}"
    );
    for t in 300..300 + ms {
        if t % 5 == 0 {
            c.handle_datagram(t * 1000, &encode(&seq.wrap(t * 1000, update(0.3))));
        }
        c.handle_device(t * 1000, still_at(x_mm));
        c.poll_force();
    }
    seq
}

#[test]
fn a_model_arriving_under_a_deep_stylus_sits_on_it_and_the_commands_carry_the_offset() {
    let mut c = core(true);
    arrive(&mut c, 7.0, 500);
    let s = c.tank_spring().expect("rendered");
    // On the stylus, but for the little the tank's T₀ − reserve (0.01 mJ) pays: the stored
    // energy ≈ 0, no cut.
    assert!(
        (6.0..=7.0).contains(&s.model.surface_mm),
        "surface {}",
        s.model.surface_mm
    );
    assert!(s.energy_mj(7.0) < 0.02, "stored {}", s.energy_mj(7.0));
    assert_eq!(s.cut_mm, s.model.surface_mm, "no cut");
    assert_eq!(c.tank_books().deferred_ticks, 0, "nothing deferred");
    let offset = c.offset_mm();
    assert!(
        (offset - s.model.surface_mm).abs() < 1e-12,
        "offset {offset}"
    );
    // The commands: the stylus less the offset, i.e. the estimated surface; and the model
    // version rendered.
    let cmds = commands(&mut c);
    let (x, v) = *cmds.last().unwrap();
    assert!((x - (7.0 - offset)).abs() < 1e-12 && x < 1.0, "command {x}");
    assert!(v.is_some(), "the model version");
    // A still stylus: the offset stays.
    assert!((c.offset_mm() - offset).abs() < 1e-12);
}

#[test]
fn the_offset_closes_only_while_the_stylus_moves_in() {
    let mut c = core(true);
    let mut seq = arrive(&mut c, 7.0, 500);
    let o0 = c.offset_mm();
    // Out by 0.5 mm at 1 mm/s: the offset closes only by what the lift freed (above the
    // stylus, nothing is stored).
    let mut x = 7.0;
    for t in 800..1300u64 {
        if t % 5 == 0 {
            c.handle_datagram(t * 1000, &encode(&seq.wrap(t * 1000, update(0.3))));
        }
        x -= 0.001;
        c.handle_device(
            t * 1000,
            DeviceSample {
                x_mm: x,
                xdot_mm_s: -1.0,
            },
        );
        c.poll_force();
    }
    let o1 = c.offset_mm();
    assert!(o1 <= o0 && o0 - o1 <= 0.5 + 0.01, "{o0} → {o1}");
    // In by 2 mm at 1 mm/s: it closes, at most at 1.5 mm/s, and the port stays passive.
    for t in 1300..3300u64 {
        if t % 5 == 0 {
            c.handle_datagram(t * 1000, &encode(&seq.wrap(t * 1000, update(0.3))));
        }
        x += 0.001;
        c.handle_device(
            t * 1000,
            DeviceSample {
                x_mm: x,
                xdot_mm_s: 1.0,
            },
        );
        c.poll_force();
    }
    let o2 = c.offset_mm();
    assert!(o2 < o1 && o1 - o2 <= 1.5 * 2.0 + 1e-9, "{o1} → {o2}");
    assert!(
        c.tank_port_energy_mj() >= -0.05,
        "{}",
        c.tank_port_energy_mj()
    );
}

#[test]
fn without_the_reindex_the_model_is_cut_and_the_commands_are_the_stylus() {
    let mut c = core(false);
    arrive(&mut c, 7.0, 500);
    let s = c.tank_spring().expect("rendered");
    assert_eq!(s.model.surface_mm, 0.0);
    assert!(s.cut_mm > 6.0, "cut {}", s.cut_mm);
    assert_eq!(c.offset_mm(), 0.0);
    let (x, _) = *commands(&mut c).last().unwrap();
    assert_eq!(x, 7.0);
}
