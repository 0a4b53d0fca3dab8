//! Behaviour of the model, each test in virtual time with bounded loops.

use super::test_packet::Pkt;
use super::Netem;
use crate::config::{GilbertElliott, JitterDistribution, LinkConfig, Loss};

/// A delivery: release time (µs) and packet.
type Delivery = (u64, Pkt);

/// Release everything due by `until_us`, stepping to each release time; checks that nothing
/// is released a microsecond early.
fn drain(net: &mut Netem<Pkt>, until_us: u64, out: &mut Vec<Delivery>) {
    let bound = net.stats().in_queue + 1;
    for _ in 0..bound {
        match net.poll_timeout() {
            Some(at) if at <= until_us => {
                if at > 0 {
                    assert!(net.poll_transmit(at - 1).is_none(), "released early");
                }
                let p = net.poll_transmit(at).expect("due packet");
                assert!(at >= p.sent_us, "released before it was sent");
                out.push((at, p));
            }
            _ => return,
        }
    }
    panic!("drain did not finish within its bound");
}

/// Hand in packets of `len` bytes at the given times (sorted), then drain the path.
fn drive(net: &mut Netem<Pkt>, times_us: &[u64], len: usize) -> Vec<Delivery> {
    let mut out = Vec::with_capacity(times_us.len());
    for (seq, &t) in times_us.iter().enumerate() {
        drain(net, t, &mut out);
        net.handle_packet(
            t,
            Pkt {
                seq: seq as u64,
                sent_us: t,
                len,
            },
        );
    }
    drain(net, u64::MAX, &mut out);
    let stats = net.stats();
    assert_eq!(stats.in_queue, 0);
    assert_eq!(
        stats.delivered + stats.dropped(),
        stats.received + stats.duplicated,
        "{stats:?}"
    );
    out
}

fn every(n: usize, spacing_us: u64) -> Vec<u64> {
    (0..n as u64).map(|i| i * spacing_us).collect()
}

fn netem(cfg: LinkConfig, seed: u64) -> Netem<Pkt> {
    Netem::new(cfg, seed).expect("valid config")
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

fn delays_ms(out: &[Delivery]) -> Vec<f64> {
    out.iter()
        .map(|(at, p)| (at - p.sent_us) as f64 / 1000.0)
        .collect()
}

fn seqs(out: &[Delivery]) -> Vec<u64> {
    out.iter().map(|(_, p)| p.seq).collect()
}

#[test]
fn ideal_link_releases_at_once() {
    let mut net = netem(LinkConfig::default(), 0);
    let out = drive(&mut net, &[0, 5, 5, 17], 100);
    let got: Vec<(u64, u64)> = out.iter().map(|(at, p)| (*at, p.seq)).collect();
    assert_eq!(got, vec![(0, 0), (5, 1), (5, 2), (17, 3)]);
}

#[test]
fn constant_delay_is_exact() {
    let mut net = netem(LinkConfig::with_delay_ms(37.5), 1);
    let times = [0, 1, 333, 1_000, 1_001, 50_000, 123_456_789];
    let out = drive(&mut net, &times, 64);
    assert_eq!(seqs(&out), (0..times.len() as u64).collect::<Vec<_>>());
    for (at, p) in &out {
        assert_eq!(*at, p.sent_us + 37_500);
    }
    let s = net.stats();
    assert_eq!((s.received, s.delivered, s.dropped()), (7, 7, 0));
}

/// Packets 1 s apart, so the FIFO hold never binds and the delays are the raw samples.
fn jitter_delays(dist: JitterDistribution, correlation: f64, seed: u64) -> Vec<f64> {
    let cfg = LinkConfig {
        delay_ms: 100.0,
        jitter_ms: 10.0,
        jitter_distribution: dist,
        jitter_correlation: correlation,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, seed);
    delays_ms(&drive(&mut net, &every(20_000, 1_000_000), 100))
}

#[test]
fn normal_jitter_statistics() {
    let d = jitter_delays(JitterDistribution::Normal, 0.0, 2);
    let (mean, std) = mean_std(&d);
    // Standard errors: mean 0.07 ms, std 0.05 ms.
    assert!((mean - 100.0).abs() < 0.3, "mean {mean}");
    assert!((std - 10.0).abs() < 0.3, "std {std}");
    // About 68 % within one σ.
    let within = d.iter().filter(|x| (*x - 100.0).abs() < 10.0).count() as f64 / d.len() as f64;
    assert!((within - 0.6827).abs() < 0.015, "within 1σ: {within}");
}

#[test]
fn uniform_jitter_statistics() {
    let d = jitter_delays(JitterDistribution::Uniform, 0.0, 3);
    let (mean, std) = mean_std(&d);
    assert!((mean - 100.0).abs() < 0.2, "mean {mean}");
    assert!((std - 10.0 / 3f64.sqrt()).abs() < 0.2, "std {std}");
    let (lo, hi) = d
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    assert!((90.0..90.1).contains(&lo), "min {lo}");
    assert!(hi > 109.9 && hi <= 110.0, "max {hi}");
}

#[test]
fn pareto_jitter_is_mean_preserving_and_right_skewed() {
    for dist in [JitterDistribution::Pareto, JitterDistribution::ParetoNormal] {
        let d = jitter_delays(dist, 0.0, 4);
        let (mean, std) = mean_std(&d);
        assert!((mean - 100.0).abs() < 0.5, "{dist:?} mean {mean}");
        // α = 3: the sample σ converges slowly (infinite fourth moment).
        assert!((std - 10.0).abs() < 1.5, "{dist:?} std {std}");
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        assert!(
            median < mean - 1.0,
            "{dist:?}: median {median} not below mean {mean}"
        );
        assert!(sorted[sorted.len() - 1] - 100.0 > 3.0 * (100.0 - sorted[0]));
    }
}

#[test]
fn correlated_jitter_keeps_its_spread() {
    let d = jitter_delays(JitterDistribution::Normal, 0.9, 5);
    let (mean, std) = mean_std(&d);
    // ρ = 0.9 inflates the standard error of the mean by √((1+ρ)/(1−ρ)) ≈ 4.4.
    assert!((mean - 100.0).abs() < 1.0, "mean {mean}");
    assert!((std - 10.0).abs() < 0.5, "std {std}");
    let lag1 = d
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / ((d.len() - 1) as f64 * std * std);
    assert!((lag1 - 0.9).abs() < 0.02, "lag-1 correlation {lag1}");
}

#[test]
fn jitter_alone_never_reorders() {
    for dist in [JitterDistribution::Normal, JitterDistribution::Pareto] {
        let cfg = LinkConfig {
            delay_ms: 50.0,
            jitter_ms: 20.0,
            jitter_distribution: dist,
            ..LinkConfig::default()
        };
        let mut net = netem(cfg, 6);
        let out = drive(&mut net, &every(5_000, 1_000), 100);
        assert_eq!(seqs(&out), (0..5_000).collect::<Vec<_>>());
        assert!(out.windows(2).all(|w| w[0].0 <= w[1].0));
        // The hold is what kept the order: many packets waited for a predecessor, so their
        // release time equals the previous one.
        let held = out.windows(2).filter(|w| w[0].0 == w[1].0).count();
        assert!(held > 500, "{dist:?}: only {held} packets held");
        assert_eq!(net.stats().reordered, 0);
    }
}

/// Packets delivered before some packet that was sent earlier.
fn early_deliveries(out: &[Delivery]) -> usize {
    let mut min_after = u64::MAX;
    let mut early = 0;
    for (_, p) in out.iter().rev() {
        if p.seq > min_after {
            early += 1;
        }
        min_after = min_after.min(p.seq);
    }
    early
}

#[test]
fn reorder_rate_matches_probability() {
    let n = 20_000;
    let cfg = LinkConfig {
        delay_ms: 50.0,
        reorder_probability: 0.05,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 7);
    let out = drive(&mut net, &every(n, 1_000), 100);
    let stats = net.stats();
    let early = early_deliveries(&out);
    let rate = early as f64 / n as f64;
    // Standard error 0.0015.
    assert!((rate - 0.05).abs() < 0.006, "out-of-order rate {rate}");
    // Every chosen packet overtakes (the delay is 50 packet gaps), except one with nothing
    // ahead of it.
    assert!(
        stats.reordered.abs_diff(early as u64) <= 1,
        "{stats:?}, early {early}"
    );
    // A reordered packet is released as it is sent; the others keep their order.
    let mut last_in_order = None;
    for (at, p) in &out {
        if *at == p.sent_us {
            continue;
        }
        assert_eq!(*at, p.sent_us + 50_000);
        assert!(last_in_order < Some(p.seq));
        last_in_order = Some(p.seq);
    }
}

#[test]
fn random_loss_rate() {
    let n = 50_000;
    let cfg = LinkConfig {
        loss: Loss::random(0.1),
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 8);
    let out = drive(&mut net, &every(n, 1_000), 100);
    let s = net.stats();
    let rate = s.dropped_loss as f64 / n as f64;
    assert!((rate - 0.1).abs() < 0.006, "loss rate {rate}");
    assert_eq!(out.len() as u64 + s.dropped_loss, n as u64);
}

/// Loss rate and mean length of runs of consecutive lost sequence numbers.
fn loss_pattern(loss: Loss, n: usize, seed: u64) -> (f64, f64) {
    let cfg = LinkConfig {
        loss,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, seed);
    let out = drive(&mut net, &every(n, 1_000), 100);
    let mut delivered = vec![false; n];
    for (_, p) in &out {
        delivered[p.seq as usize] = true;
    }
    let lost = delivered.iter().filter(|d| !**d).count();
    let bursts =
        delivered.windows(2).filter(|w| w[0] && !w[1]).count() + usize::from(!delivered[0]);
    (lost as f64 / n as f64, lost as f64 / bursts.max(1) as f64)
}

#[test]
fn gilbert_elliott_mean_loss_and_bursts() {
    let ge = GilbertElliott::simple(0.01, 0.25);
    let want = ge.mean_loss();
    assert!((want - 0.01 / 0.26).abs() < 1e-12);
    let (rate, burst) = loss_pattern(Loss::GilbertElliott(ge), 200_000, 9);
    assert!(
        (rate - want).abs() < 0.1 * want,
        "loss {rate}, stationary {want}"
    );
    // Bursts are sojourns in the bad state: geometric, mean 1/r = 4.
    assert!((burst - 4.0).abs() < 0.3, "mean burst {burst}");

    // Random loss at the same mean rate is not bursty: mean run 1/(1 − p) ≈ 1.04.
    let (rate_iid, burst_iid) = loss_pattern(Loss::random(want), 200_000, 9);
    assert!((rate_iid - want).abs() < 0.1 * want);
    assert!(burst_iid < 1.1, "iid mean burst {burst_iid}");
}

#[test]
fn duplicate_rate() {
    let n = 50_000;
    let cfg = LinkConfig {
        delay_ms: 2.0,
        jitter_ms: 1.0,
        duplicate_probability: 0.1,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 10);
    let out = drive(&mut net, &every(n, 1_000), 100);
    let s = net.stats();
    let rate = s.duplicated as f64 / n as f64;
    assert!((rate - 0.1).abs() < 0.006, "duplicate rate {rate}");
    assert_eq!(s.delivered, s.received + s.duplicated);
    let mut copies = vec![0u8; n];
    for (_, p) in &out {
        copies[p.seq as usize] += 1;
    }
    assert!(copies.iter().all(|c| *c == 1 || *c == 2));
    assert_eq!(
        copies.iter().filter(|c| **c == 2).count() as u64,
        s.duplicated
    );
}

#[test]
fn rate_limit_serialises_a_burst() {
    // 125 bytes at 1000 kbit/s = 1 ms each.
    let cfg = LinkConfig {
        delay_ms: 10.0,
        rate_kbit: Some(1_000.0),
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 11);
    let out = drive(&mut net, &[0; 100], 125);
    for (k, (at, p)) in out.iter().enumerate() {
        assert_eq!(p.seq, k as u64);
        assert_eq!(*at, 10_000 + 1_000 * (k as u64 + 1));
    }
}

#[test]
fn rate_limit_throughput_and_idle_link() {
    // 1000 bytes at 800 kbit/s = 10 ms each. Offered every 5 ms: the link is the bottleneck.
    let cfg = LinkConfig {
        rate_kbit: Some(800.0),
        ..LinkConfig::default()
    };
    let mut net = netem(cfg.clone(), 12);
    let out = drive(&mut net, &every(200, 5_000), 1_000);
    assert!(out.windows(2).all(|w| w[1].0 - w[0].0 == 10_000));
    let span_s = (out[199].0 - out[0].0 + 10_000) as f64 / 1e6;
    let kbit_per_s = 200.0 * 1_000.0 * 8.0 / span_s / 1_000.0;
    assert!((kbit_per_s - 800.0).abs() < 1e-9, "throughput {kbit_per_s}");

    // Offered every 20 ms: no queueing, only the 10 ms serialisation delay.
    let mut net = netem(cfg, 12);
    let out = drive(&mut net, &every(50, 20_000), 1_000);
    assert!(out.iter().all(|(at, p)| *at == p.sent_us + 10_000));
}

#[test]
fn rate_limit_does_not_drift_with_fractional_times() {
    // 1 byte at 3 kbit/s = 2666.67 µs: 300 of them take exactly 0.8 s.
    let cfg = LinkConfig {
        rate_kbit: Some(3.0),
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 13);
    let out = drive(&mut net, &[0; 300], 1);
    assert_eq!(out.last().unwrap().0, 800_000);
    assert_eq!(out[2].0, 8_000);
}

#[test]
fn queue_limit_drops_and_counts() {
    let cfg = LinkConfig {
        delay_ms: 100.0,
        queue_limit_packets: 10,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 14);
    for i in 0..25 {
        net.handle_packet(
            i,
            Pkt {
                seq: i,
                sent_us: i,
                len: 10,
            },
        );
    }
    let s = net.stats();
    assert_eq!((s.received, s.in_queue, s.dropped_queue), (25, 10, 15));
    let mut out = Vec::new();
    drain(&mut net, u64::MAX, &mut out);
    assert_eq!(seqs(&out), (0..10).collect::<Vec<_>>());
    // Room again once drained.
    net.handle_packet(
        1_000_000,
        Pkt {
            seq: 99,
            sent_us: 1_000_000,
            len: 10,
        },
    );
    assert_eq!(net.stats().in_queue, 1);
    assert_eq!(net.stats().dropped_queue, 15);
}

#[test]
fn queue_limit_behind_a_bottleneck() {
    // Offered at twice the link rate into a 5-packet queue: about half is dropped, and the
    // link stays busy at its rate.
    let cfg = LinkConfig {
        rate_kbit: Some(800.0),
        queue_limit_packets: 5,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 15);
    let out = drive(&mut net, &every(1_000, 5_000), 1_000);
    let s = net.stats();
    assert!((500..=506).contains(&out.len()), "delivered {}", out.len());
    assert_eq!(s.dropped_queue as usize, 1_000 - out.len());
    assert!(out.windows(2).all(|w| w[1].0 - w[0].0 == 10_000));
}

fn rich_config() -> LinkConfig {
    LinkConfig {
        delay_ms: 30.0,
        jitter_ms: 8.0,
        jitter_distribution: JitterDistribution::ParetoNormal,
        jitter_correlation: 0.3,
        loss: Loss::GilbertElliott(GilbertElliott {
            p: 0.02,
            r: 0.3,
            loss_bad: 0.8,
            loss_good: 0.005,
        }),
        duplicate_probability: 0.02,
        reorder_probability: 0.03,
        rate_kbit: Some(2_000.0),
        queue_limit_packets: 40,
    }
}

fn trace(seed: u64) -> Vec<(u64, u64)> {
    let mut net = netem(rich_config(), seed);
    drive(&mut net, &every(3_000, 700), 150)
        .into_iter()
        .map(|(at, p)| (at, p.seq))
        .collect()
}

#[test]
fn same_seed_same_deliveries_different_seed_different() {
    let a = trace(42);
    assert_eq!(a, trace(42));
    assert_ne!(a, trace(43));
    // The run exercised every impairment.
    let mut net = netem(rich_config(), 42);
    drive(&mut net, &every(3_000, 700), 150);
    let s = net.stats();
    assert!(
        s.dropped_loss > 0 && s.duplicated > 0 && s.reordered > 0,
        "{s:?}"
    );
}

#[test]
fn changing_loss_keeps_the_jitter_draws() {
    // Common random numbers: the same seed gives the same delay to each surviving packet,
    // whatever the loss setting; and a higher random loss drops a superset.
    let base = LinkConfig {
        delay_ms: 40.0,
        jitter_ms: 5.0,
        ..LinkConfig::default()
    };
    let run = |loss: Loss| {
        let mut net = netem(
            LinkConfig {
                loss,
                ..base.clone()
            },
            16,
        );
        let mut by_seq = vec![None; 2_000];
        for (at, p) in drive(&mut net, &every(2_000, 1_000_000), 100) {
            by_seq[p.seq as usize] = Some(at);
        }
        by_seq
    };
    let none = run(Loss::None);
    let low = run(Loss::random(0.05));
    let high = run(Loss::random(0.2));
    for i in 0..2_000 {
        if let Some(at) = high[i] {
            assert_eq!(low[i], Some(at), "seq {i}");
        }
        if let Some(at) = low[i] {
            assert_eq!(none[i], Some(at), "seq {i}");
        }
    }
    assert!(high.iter().filter(|x| x.is_none()).count() > 300);
}

#[test]
fn set_config_keeps_queued_schedules() {
    let mut net = netem(LinkConfig::with_delay_ms(10.0), 17);
    let pkt = |seq, t| Pkt {
        seq,
        sent_us: t,
        len: 10,
    };
    net.handle_packet(0, pkt(0, 0));
    net.set_config(1, LinkConfig::with_delay_ms(100.0)).unwrap();
    assert_eq!(net.config_since(), 1);
    net.handle_packet(1, pkt(1, 1));
    // Lowering the delay again: the new packet may not overtake packet 1.
    net.set_config(2, LinkConfig::with_delay_ms(5.0)).unwrap();
    net.handle_packet(2, pkt(2, 2));
    net.handle_packet(200_000, pkt(3, 200_000));
    let mut out = Vec::new();
    drain(&mut net, u64::MAX, &mut out);
    let got: Vec<(u64, u64)> = out.iter().map(|(at, p)| (*at, p.seq)).collect();
    assert_eq!(
        got,
        vec![(10_000, 0), (100_001, 1), (100_001, 2), (205_000, 3)]
    );
}

#[test]
fn a_second_rate_change_holds_behind_the_re_timed_packets_not_their_old_times() {
    // Found by the model's property test: a packet's FIFO hold was the one recorded when it
    // was scheduled, so after a first re-serialisation had moved the packet ahead of it
    // earlier, a second one held it behind that packet's old release time.
    // 100 bytes = 800 bits: 800 ms at 1 kbit/s, 100 ms at 8 kbit/s.
    let slow = LinkConfig {
        rate_kbit: Some(1.0),
        ..LinkConfig::with_delay_ms(60_000.0)
    };
    let mut net = netem(slow, 23);
    let pkt = |seq| Pkt {
        seq,
        sent_us: 0,
        len: 100,
    };
    net.handle_packet(0, pkt(0));
    // Packet 1 gets no delay, but waits behind packet 0 (FIFO): 60.8 s.
    let fast_no_delay = |rate| LinkConfig {
        rate_kbit: rate,
        ..LinkConfig::default()
    };
    net.set_config(0, fast_no_delay(Some(1.0))).unwrap();
    net.handle_packet(0, pkt(1));
    assert_eq!(net.poll_timeout(), Some(60_800_000));
    // 8 kbit/s: packet 0 leaves the link at 100 ms, released at 60.1 s; packet 1 behind it.
    net.set_config(0, fast_no_delay(Some(8.0))).unwrap();
    assert_eq!(net.poll_timeout(), Some(60_100_000));
    // At 150 ms packet 0 has left the link; packet 1 is still on it. Lifting the rate must
    // hold packet 1 behind packet 0's new time, 60.1 s, not its old 60.8 s.
    assert_eq!(net.poll_transmit(150_000), None);
    net.set_config(150_000, fast_no_delay(None)).unwrap();
    let mut out = Vec::new();
    drain(&mut net, u64::MAX, &mut out);
    let got: Vec<(u64, u64)> = out.iter().map(|(at, p)| (*at, p.seq)).collect();
    assert_eq!(got, vec![(60_100_000, 0), (60_100_000, 1)]);
}

#[test]
fn a_rate_change_re_serialises_the_backlog() {
    // 100 bytes = 800 bits: 800 ms each at 1 kbit/s, 100 ms at 8 kbit/s.
    let slow = LinkConfig {
        rate_kbit: Some(1.0),
        ..LinkConfig::with_delay_ms(5.0)
    };
    let mut net = netem(slow.clone(), 21);
    let pkt = |seq, t| Pkt {
        seq,
        sent_us: t,
        len: 100,
    };
    net.handle_packet(0, pkt(0, 0));
    net.handle_packet(0, pkt(1, 0));
    assert_eq!(net.poll_timeout(), Some(805_000));
    // Half of packet 0 is on the wire at 400 ms: the other 400 bits take 50 ms at 8 kbit/s,
    // packet 1 then 100 ms; each keeps its 5 ms delay.
    let fast = LinkConfig {
        rate_kbit: Some(8.0),
        ..slow
    };
    net.set_config(400_000, fast).unwrap();
    let mut out = Vec::new();
    drain(&mut net, u64::MAX, &mut out);
    let got: Vec<(u64, u64)> = out.iter().map(|(at, p)| (*at, p.seq)).collect();
    assert_eq!(got, vec![(455_000, 0), (555_000, 1)]);
}

#[test]
fn a_tiny_rate_changed_back_leaves_nothing_wedged() {
    // Issue 11: a tiny rate, then the old config again. At 1 kbit/s (the least accepted),
    // 50 packets of 100 bytes handed in 1 ms apart would leave over 40 s; changed back to
    // unlimited at 50 ms, every one is out by 50 ms + the 10 ms delay, and new packets
    // flow as before.
    let normal = LinkConfig::with_delay_ms(10.0);
    let mut net = netem(normal.clone(), 22);
    let pkt = |seq, t| Pkt {
        seq,
        sent_us: t,
        len: 100,
    };
    net.set_config(
        0,
        LinkConfig {
            rate_kbit: Some(1.0),
            ..normal.clone()
        },
    )
    .unwrap();
    for i in 0..50 {
        net.handle_packet(i * 1_000, pkt(i, i * 1_000));
    }
    assert!(net.poll_timeout().unwrap() >= 800_000);
    net.set_config(50_000, normal).unwrap();
    let mut out = Vec::new();
    drain(&mut net, 60_000, &mut out);
    assert_eq!(out.len(), 50, "{:?}", net.stats());
    assert!(out.iter().all(|(at, _)| *at == 60_000), "{out:?}");
    assert_eq!(seqs(&out), (0..50).collect::<Vec<_>>());
    net.handle_packet(70_000, pkt(50, 70_000));
    assert_eq!(net.poll_timeout(), Some(80_000));
}

#[test]
fn set_config_rejects_bad_config_and_keeps_the_old() {
    let mut net = netem(LinkConfig::with_delay_ms(10.0), 18);
    let bad = LinkConfig {
        duplicate_probability: 2.0,
        ..LinkConfig::default()
    };
    let err = net.set_config(5, bad).unwrap_err();
    assert_eq!(err.field(), "duplicate_probability");
    assert_eq!(net.config().delay_ms, 10.0);
    assert_eq!(net.config_since(), 0);
    let err = Netem::<Vec<u8>>::new(
        LinkConfig {
            jitter_correlation: 1.0,
            ..LinkConfig::default()
        },
        0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("jitter_correlation"), "{err}");
}

#[test]
fn negative_delay_is_clamped_to_zero() {
    // Jitter far larger than the delay: delays clamp at 0, never before the send time.
    let cfg = LinkConfig {
        delay_ms: 1.0,
        jitter_ms: 50.0,
        ..LinkConfig::default()
    };
    let mut net = netem(cfg, 19);
    let out = drive(&mut net, &every(1_000, 1_000_000), 10);
    let zero = out.iter().filter(|(at, p)| *at == p.sent_us).count();
    assert!(zero > 400, "{zero} packets at zero delay");
}

#[test]
fn byte_payloads_work() {
    let cfg = LinkConfig {
        rate_kbit: Some(8.0),
        ..LinkConfig::default()
    };
    // 1 byte at 8 kbit/s = 1 ms.
    let mut net: Netem<Vec<u8>> = Netem::new(cfg, 0).unwrap();
    net.handle_packet(0, vec![0; 3]);
    assert_eq!(net.poll_timeout(), Some(3_000));
    let mut arr: Netem<[u8; 2]> = Netem::new(LinkConfig::with_delay_ms(1.0), 0).unwrap();
    arr.handle_packet(0, [1, 2]);
    assert_eq!(arr.poll_transmit(1_000), Some([1, 2]));
}
