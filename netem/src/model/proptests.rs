//! Properties over random configs and call sequences: no panic, nothing released early,
//! every copy accounted for, order kept unless reordering is asked for.

use proptest::prelude::*;

use super::test_packet::Pkt;
use super::Netem;
use crate::bounds::MAX_DELAY_MS;
use crate::config::{GilbertElliott, JitterDistribution, LinkConfig, Loss};

#[derive(Debug, Clone)]
enum Event {
    /// Advance time (µs) and hand in a packet of this many bytes.
    Send { dt_us: u64, len: usize },
    /// Advance time (µs) and release what is due.
    Poll { dt_us: u64 },
    /// Step time back (callers should not, but the model must cope).
    Back { dt_us: u64 },
    /// Change the config.
    Config(LinkConfig),
}

fn distribution() -> impl Strategy<Value = JitterDistribution> {
    prop_oneof![
        Just(JitterDistribution::Normal),
        Just(JitterDistribution::Uniform),
        Just(JitterDistribution::Pareto),
        Just(JitterDistribution::ParetoNormal),
    ]
}

fn loss() -> impl Strategy<Value = Loss> {
    prop_oneof![
        Just(Loss::None),
        (0.0..=1.0f64).prop_map(Loss::random),
        (0.0..=1.0f64, 0.001..=1.0f64, 0.0..=1.0f64, 0.0..=1.0f64).prop_map(|(p, r, b, g)| {
            Loss::GilbertElliott(GilbertElliott {
                p,
                r,
                loss_bad: b,
                loss_good: g,
            })
        }),
    ]
}

fn delay_ms() -> impl Strategy<Value = f64> {
    prop_oneof![4 => 0.0..200.0f64, 1 => Just(0.0), 1 => Just(MAX_DELAY_MS)]
}

fn config() -> impl Strategy<Value = LinkConfig> {
    (
        delay_ms(),
        delay_ms(),
        distribution(),
        0.0..0.999f64,
        loss(),
        0.0..=1.0f64,
        prop_oneof![Just(0.0), 0.0..=1.0f64],
        proptest::option::of(prop_oneof![1.0..10.0f64, 10.0..1e6f64]),
        1usize..200,
    )
        .prop_map(
            |(delay, jitter, dist, corr, loss, dup, reorder, rate, limit)| LinkConfig {
                delay_ms: delay,
                jitter_ms: jitter,
                jitter_distribution: dist,
                jitter_correlation: corr,
                loss,
                duplicate_probability: dup,
                reorder_probability: reorder,
                rate_kbit: rate,
                queue_limit_packets: limit,
            },
        )
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        8 => (0u64..20_000, 0usize..1_500).prop_map(|(dt_us, len)| Event::Send { dt_us, len }),
        4 => (0u64..50_000).prop_map(|dt_us| Event::Poll { dt_us }),
        1 => (0u64..10_000).prop_map(|dt_us| Event::Back { dt_us }),
        1 => config().prop_map(Event::Config),
    ]
}

/// Release everything due at `now`, checking each release. Returns the released packets.
fn release_due(net: &mut Netem<Pkt>, now: u64, released: &mut Vec<Pkt>) {
    let bound = net.stats().in_queue + 1;
    for _ in 0..bound {
        let next = net.poll_timeout();
        match net.poll_transmit(now) {
            Some(p) => {
                let at = next.expect("a released packet was scheduled");
                assert!(at <= now, "released at {now}, scheduled {at}");
                assert!(at >= p.sent_us, "scheduled {at} before sent {}", p.sent_us);
                released.push(p);
            }
            None => {
                assert!(next.is_none_or(|at| at > now), "due packet not released");
                return;
            }
        }
    }
    panic!("release loop did not finish within its bound");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn model_invariants(
        initial in config(),
        events in proptest::collection::vec(event(), 0..300),
        seed in any::<u64>(),
    ) {
        let mut net: Netem<Pkt> = Netem::new(initial.clone(), seed).unwrap();
        let mut ever_reorders = initial.reorder_probability > 0.0;
        let mut now = 0u64;
        let mut latest = 0u64;
        let mut seq = 0u64;
        let mut released = Vec::new();
        for ev in events {
            match ev {
                Event::Send { dt_us, len } => {
                    now += dt_us;
                    net.handle_packet(now, Pkt { seq, sent_us: now, len });
                    seq += 1;
                }
                Event::Poll { dt_us } => {
                    now += dt_us;
                    release_due(&mut net, now, &mut released);
                }
                Event::Back { dt_us } => now = now.saturating_sub(dt_us),
                Event::Config(cfg) => {
                    ever_reorders |= cfg.reorder_probability > 0.0;
                    net.set_config(now, cfg).unwrap();
                }
            }
            latest = latest.max(now);
            prop_assert!(net.stats().is_balanced());
        }
        // Whatever came before, back to an ideal link: nothing stays held longer than the
        // longest delay past the latest time (issue 11: a tiny rate wedged the queue).
        net.set_config(now, LinkConfig::default()).unwrap();
        let wedge_bound_us = latest + (MAX_DELAY_MS * 1000.0) as u64 + 1;
        // Drain: jump to each release time.
        let bound = net.stats().in_queue + 1;
        for _ in 0..bound {
            match net.poll_timeout() {
                Some(at) => {
                    prop_assert!(at <= wedge_bound_us, "held until {at} µs, latest {latest}");
                    release_due(&mut net, at, &mut released);
                }
                None => break,
            }
        }
        let s = net.stats();
        prop_assert_eq!(s.in_queue, 0);
        prop_assert_eq!(s.received, seq);
        prop_assert_eq!(s.delivered, released.len() as u64);
        prop_assert_eq!(s.delivered + s.dropped(), s.received + s.duplicated);
        if !ever_reorders {
            // Duplicates share a sequence number: non-decreasing, never backwards.
            prop_assert!(released.windows(2).all(|w| w[0].seq <= w[1].seq));
            prop_assert_eq!(s.reordered, 0);
        }
    }
}
