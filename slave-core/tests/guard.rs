//! The first-contact guard in virtual time: until a command says the master renders a model,
//! the slave does not follow the stylus deeper than `contact_guard_mm` past the surface it
//! detected; once one does, it follows.

mod common;

use common::Rig;
use teleop_slave_core::{SafetyConfig, SlaveConfig, SlaveCore};
use teleop_wire::SessionCore;

/// The tissue: a 0.8 N/mm spring from 2 mm on.
const SURFACE_MM: f64 = 2.0;
const K_N_MM: f64 = 0.8;

/// Drives the rig's robot through the tissue with commands ramping from 0 to 12 mm at 4 mm/s
/// (5 ms samples), saying the master renders a model from `ack_at_s` on; returns the deepest
/// position before the acknowledgement and the last position.
fn insert(rig: &mut Rig, ack_at_s: f64) -> (f64, f64) {
    let mut deepest_unacked = f64::NEG_INFINITY;
    for i in 0..1600u64 {
        let t_us = i * 5_000;
        let t_s = t_us as f64 * 1e-6;
        let x_cmd = (4.0 * t_s).min(12.0);
        let version = (t_s >= ack_at_s).then_some(17);
        rig.command_rendering(t_us, x_cmd, version);
        rig.force_n = K_N_MM * (rig.x_mm - SURFACE_MM).max(0.0);
        let x = rig.sample(t_us);
        while rig.core.poll_transmit().is_some() {}
        if version.is_none() {
            deepest_unacked = deepest_unacked.max(x);
        }
    }
    (deepest_unacked, rig.x_mm)
}

fn rig_with_guard(guard_mm: f64) -> Rig {
    let mut rig = Rig::new();
    rig.core = SlaveCore::new(
        SlaveConfig {
            safety: SafetyConfig {
                contact_guard_mm: guard_mm,
                ..SafetyConfig::default()
            },
            ..SlaveConfig::default()
        },
        common::SESSION,
    )
    .unwrap();
    rig
}

#[test]
fn holds_the_penetration_until_the_master_renders_a_model_then_follows() {
    let mut rig = rig_with_guard(1.0);
    let (deepest, last) = insert(&mut rig, 6.0);
    let surface = rig.core.status().surface_mm.expect("contact detected");
    assert!((surface - SURFACE_MM).abs() < 0.5, "surface {surface}");
    // At most 1 mm past the detected surface (the command went 10 mm past it).
    assert!(
        deepest <= surface + 1.0 + 1e-9,
        "deepest {deepest}, surface {surface}"
    );
    assert!(
        deepest >= surface + 0.9,
        "it does go up to the guard: {deepest}"
    );
    // Acknowledged: it follows the command to 12 mm.
    assert!((last - 12.0).abs() < 1e-6, "last {last}");
}

#[test]
fn without_the_guard_the_slave_follows_the_stylus_in() {
    let mut rig = rig_with_guard(0.0);
    let (deepest, _) = insert(&mut rig, 6.0);
    assert!(deepest > 11.0, "deepest {deepest}");
}
