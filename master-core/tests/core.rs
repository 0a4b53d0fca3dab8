//! MasterCore in virtual time: fade on a silent link, saturation, slew limit, bad input.

mod common;

use common::{hc_core, pressing, still_at, update};
use teleop_master_core::{DeviceSample, MasterCore};
use teleop_wire::{encode, SeqCounter, SessionCore};

/// Runs `ms` ticks with the stylus at `x`; feeds a parameter update every 5 ms while `fresh(t)`.
fn drive(
    core: &mut MasterCore,
    seq: &mut SeqCounter,
    from_ms: u64,
    ms: u64,
    x: f64,
    k: f64,
    fresh: impl Fn(u64) -> bool,
) -> Vec<f64> {
    drive_with(core, seq, from_ms, ms, |_| still_at(x), k, fresh)
}

/// [`drive`] with the stylus moving as `at(ms since from_ms)` says.
fn drive_with(
    core: &mut MasterCore,
    seq: &mut SeqCounter,
    from_ms: u64,
    ms: u64,
    at: impl Fn(u64) -> DeviceSample,
    k: f64,
    fresh: impl Fn(u64) -> bool,
) -> Vec<f64> {
    let mut out = Vec::new();
    for i in from_ms..from_ms + ms {
        let t = i * 1000;
        if i % 5 == 0 && fresh(i) {
            core.handle_datagram(t, &encode(&seq.wrap(t, update(k))));
        }
        core.handle_device(t, at(i - from_ms));
        let f = core.poll_force().expect("one force per tick");
        assert!(f.rendered_n.is_finite() && f.rendered_n.abs() <= 3.3);
        out.push(f.rendered_n);
        while core.poll_transmit().is_some() {}
    }
    out
}

#[test]
fn a_silent_slave_fades_the_force_to_zero_within_50_ms_without_jumps() {
    let mut core = hc_core();
    let mut seq = SeqCounter::default();
    // The model arrives with the stylus outside (so the rendered surface is the estimate),
    // then the stylus is pressed 6 mm in: K 6^1.6 = 0.08 × 17.6 ≈ 1.41 N. Silence from t = 2 s.
    drive(&mut core, &mut seq, 0, 100, -1.0, 0.08, |_| true);
    let mut f = vec![0.0; 100];
    f.extend(drive_with(
        &mut core,
        &mut seq,
        100,
        2900,
        |ms| pressing(-1.0, 6.0, ms),
        0.08,
        |ms| ms < 2000,
    ));
    let steady = f[1990];
    assert!(
        (steady - 0.08 * 6f64.powf(1.6)).abs() < 0.01,
        "rendered {steady}"
    );
    // Staleness is declared 250 ms after the last update (t = 1995 ms): at 2245 ms.
    assert!(
        f[2240] > steady - 0.01,
        "still rendering before the stale limit"
    );
    let zero_at = f
        .iter()
        .enumerate()
        .skip(2245)
        .find(|(_, v)| **v == 0.0)
        .map(|(i, _)| i)
        .unwrap();
    assert!(zero_at <= 2245 + 50 + 1, "faded to zero at {zero_at} ms");
    for w in f.windows(2) {
        assert!(
            (w[1] - w[0]).abs() <= 0.5 + 1e-12,
            "jump {} → {}",
            w[0],
            w[1]
        );
    }
    // The slave comes back: the force returns, slew-limited and faded in.
    let back = drive(&mut core, &mut seq, 3000, 1000, 6.0, 0.08, |_| true);
    assert!((back[999] - steady).abs() < 0.01);
    for w in back.windows(2) {
        assert!((w[1] - w[0]).abs() <= 0.5 + 1e-12);
    }
}

#[test]
fn force_is_saturated_at_the_device_limit_and_slew_limited() {
    let mut core = hc_core();
    let mut seq = SeqCounter::default();
    // A very stiff estimate: 0.5 × 10^1.6 ≈ 20 N predicted.
    drive(&mut core, &mut seq, 0, 100, -1.0, 0.5, |_| true);
    let f = drive_with(
        &mut core,
        &mut seq,
        100,
        1500,
        |ms| pressing(-1.0, 10.0, ms),
        0.5,
        |_| true,
    );
    assert_eq!(*f.last().unwrap(), 3.3);
    assert!(f.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.5 + 1e-12));
}

#[test]
fn bad_datagrams_are_counted_and_change_nothing() {
    let mut core = hc_core();
    let mut seq = SeqCounter::default();
    drive(&mut core, &mut seq, 0, 100, -1.0, 0.08, |_| true);
    let before = drive_with(
        &mut core,
        &mut seq,
        100,
        1900,
        |ms| pressing(-1.0, 6.0, ms),
        0.08,
        |_| true,
    );
    // Held still long enough for the 3 Hz velocity filter (the model's damping) to settle.
    let before = before[1899..].to_vec();
    core.handle_datagram(2_000_000, b"\x01\x00garbage");
    let bad = seq.wrap(2_000_000, update(f64::INFINITY));
    core.handle_datagram(2_000_000, &encode(&bad));
    // A replay of an old update with another stiffness is dropped as stale.
    let mut replay = seq.wrap(2_000_000, update(0.3));
    replay.seq = 1;
    core.handle_datagram(2_000_000, &encode(&replay));
    assert_eq!(core.status(2_000_000).counters.wire.stale, 1);
    let status = core.status(2_000_000);
    assert_eq!(status.counters.wire.invalid, 2);
    assert!(
        (status.estimate.k - 0.08).abs() < 1e-12,
        "the infinite stiffness never arrived"
    );
    let after = drive(&mut core, &mut seq, 2001, 10, 6.0, 0.08, |_| true);
    assert!(
        (after[9] - before[0]).abs() < 1e-9,
        "{} vs {}",
        after[9],
        before[0]
    );
    // A non-finite device sample renders zero force (slew-limited), never NaN.
    core.handle_device(
        2_100_000,
        DeviceSample {
            x_mm: f64::NAN,
            xdot_mm_s: 0.0,
        },
    );
    let f = core.poll_force().unwrap();
    assert!(f.rendered_n.is_finite() && f.rendered_n < before[0]);
}
