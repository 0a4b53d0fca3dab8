//! The first contact at a long delay (issue 14, part 1): at 2000 ms each way the operator feels
//! nothing for a round trip after the tool touches. The slave's contact guard keeps the tool
//! within `contact_guard_mm` of the surface until the master renders a model, and the master
//! re-indexes its position offset when the model arrives, so the first contact's slave force
//! stays near the force the operator aims at (2.9 N) — it reached 8.4 N before.

use teleop_lab::trial::{run, summarize, EnvChoice, TrialConfig};
use teleop_sim::operator::OperatorKind;
use teleop_wire::Mode;

fn trial(guard_mm: f64, reindex: bool) -> teleop_lab::summary::TrialSummary {
    let mut c = TrialConfig::new(
        Mode::Hc,
        2000.0,
        EnvChoice::load("tissue").unwrap(),
        OperatorKind::Palpation,
        1,
    );
    c.duration_s = 20.0;
    c.slave.safety.contact_guard_mm = guard_mm;
    c.master.reindex = reindex;
    let out = run(&c).unwrap();
    summarize(&c, &out, 0.0)
}

#[test]
fn at_2000_ms_the_first_contact_stays_below_3_5_n() {
    let s = trial(1.0, true);
    let f = s.first_contact;
    println!("{f:?}");
    assert!(
        f.first_contact_peak_n <= 3.5,
        "first contact {:.2} N",
        f.first_contact_peak_n
    );
    assert!(
        f.unmodelled_peak_n <= 2.0,
        "unmodelled {:.2} N",
        f.unmodelled_peak_n
    );
    assert!(s.passivity_min_mj >= -0.05, "E min {}", s.passivity_min_mj);
}

#[test]
fn without_the_guard_the_slave_presses_far_harder() {
    let f = trial(0.0, true).first_contact;
    println!("{f:?}");
    assert!(
        f.unmodelled_peak_n > 3.5,
        "unguarded {:.2} N",
        f.unmodelled_peak_n
    );
}

#[test]
fn without_the_reindex_the_released_slave_follows_the_deep_stylus() {
    // The guard alone: once the master renders the model, the slave is released towards the
    // stylus, which went a round trip's insertion deeper.
    let f = trial(1.0, false).first_contact;
    println!("{f:?}");
    assert!(
        f.first_contact_peak_n > 3.5,
        "not re-indexed {:.2} N",
        f.first_contact_peak_n
    );
    assert!(f.palpation_offset_mm.abs() < 1e-9);
}
