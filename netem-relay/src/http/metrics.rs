//! `GET /metrics`: the relay's counters and impairment in Prometheus text format 0.0.4,
//! every family labelled by `direction` (`down` = master → slave, `up` = slave → master).

use teleop_api::Exposition;

use crate::impairment::LinkImpairment;
use crate::{DirectionStats, RelayStats};
use teleop_netem::PathConfig;

/// The exposition document for these counters, change counts (down, up) and impairment.
pub(super) fn render(stats: &RelayStats, changes: (u64, u64), config: &PathConfig) -> String {
    let down = (
        "down",
        &stats.down,
        changes.0,
        LinkImpairment::from(&config.down),
    );
    let up = ("up", &stats.up, changes.1, LinkImpairment::from(&config.up));
    let directions = [down, up];
    let mut out = Exposition::with_labels(&[("role", "netem")]);
    out.gauge_family(
        "teleop_build_info",
        "Always 1: the program's version and the git commit it was built from.",
        &[(
            &[
                ("version", env!("CARGO_PKG_VERSION")),
                ("commit", teleop_api::GIT_COMMIT),
            ],
            1.0,
        )],
    );

    type Counter = (&'static str, &'static str, fn(&DirectionStats) -> u64);
    let counters: [Counter; 13] = [
        (
            "netem_received_total",
            "Datagrams that entered the impairment model.",
            |d| d.model.received,
        ),
        (
            "netem_sent_total",
            "Datagrams sent on to their destination.",
            |d| d.sent,
        ),
        (
            "netem_delivered_total",
            "Copies the model released at their time (forwarded or failed to send).",
            |d| d.model.delivered,
        ),
        (
            "netem_dropped_loss_total",
            "Datagrams dropped by the loss model.",
            |d| d.model.dropped_loss,
        ),
        (
            "netem_dropped_queue_total",
            "Copies dropped because the queue limit was reached.",
            |d| d.model.dropped_queue,
        ),
        (
            "netem_duplicated_total",
            "Extra copies made by duplication.",
            |d| d.model.duplicated,
        ),
        (
            "netem_reordered_total",
            "Copies that skipped the delay (reorder).",
            |d| d.model.reordered,
        ),
        (
            "netem_send_errors_total",
            "Sends that failed (other than port unreachable).",
            |d| d.send_errors,
        ),
        (
            "netem_unreachable_total",
            "ICMP port-unreachable reports from the destination.",
            |d| d.unreachable,
        ),
        (
            "netem_no_peer_total",
            "Up-direction datagrams released with no client to deliver them to.",
            |d| d.no_peer,
        ),
        (
            "netem_foreign_dropped_total",
            "Datagrams from senders other than the client, dropped at the listen socket \
             (down only).",
            |d| d.foreign,
        ),
        (
            "netem_recv_errors_total",
            "Failed receives on the inbound socket.",
            |d| d.recv_errors,
        ),
        (
            "netem_late_over_200us_total",
            "Releases more than 200 µs after their scheduled time.",
            |d| d.late_over_200us,
        ),
    ];
    for (name, help, get) in counters {
        let samples: Vec<(&[(&str, &str)], u64)> = directions
            .iter()
            .map(|(label, d, _, _)| (label_of(label), get(d)))
            .collect();
        out.counter_family(name, help, &samples);
    }
    let samples: Vec<(&[(&str, &str)], u64)> = directions
        .iter()
        .map(|(label, _, n, _)| (label_of(label), *n))
        .collect();
    out.counter_family(
        "netem_config_changes_total",
        "Changes of the direction's impairment since the start.",
        &samples,
    );

    type Gauge = (
        &'static str,
        &'static str,
        fn(&DirectionStats, &LinkImpairment) -> f64,
    );
    let gauges: [Gauge; 8] = [
        (
            "netem_in_queue",
            "Packets held now, waiting for their release time.",
            |d, _| d.model.in_queue as f64,
        ),
        (
            "netem_late_max_seconds",
            "Largest lateness of a release against its schedule, seconds.",
            |d, _| d.late_max_us as f64 * 1e-6,
        ),
        (
            "netem_delay_seconds",
            "Configured one-way delay, seconds.",
            |_, i| i.delay_ms * 1e-3,
        ),
        (
            "netem_jitter_seconds",
            "Configured jitter, seconds.",
            |_, i| i.jitter_ms * 1e-3,
        ),
        (
            "netem_loss_ratio",
            "Configured long-run loss fraction (independent or Gilbert-Elliott mean), 0-1.",
            |_, i| match i.gemodel {
                Some(ge) => teleop_netem::Loss::GilbertElliott(ge.into()).mean_loss(),
                None => i.loss,
            },
        ),
        (
            "netem_reorder_ratio",
            "Configured reorder probability, 0-1.",
            |_, i| i.reorder,
        ),
        (
            "netem_duplicate_ratio",
            "Configured duplication probability, 0-1.",
            |_, i| i.duplicate,
        ),
        (
            "netem_rate_bytes_per_second",
            "Configured link rate, bytes per second (+Inf: unlimited).",
            |_, i| i.rate_kbit.map_or(f64::INFINITY, |k| k * 1000.0 / 8.0),
        ),
    ];
    for (name, help, get) in gauges {
        let samples: Vec<(&[(&str, &str)], f64)> = directions
            .iter()
            .map(|(label, d, _, imp)| (label_of(label), get(d, imp)))
            .collect();
        out.gauge_family(name, help, &samples);
    }
    out.gauge(
        "netem_uptime_seconds",
        "Seconds since the relay started.",
        stats.elapsed_s,
    );
    out.finish()
}

/// The `direction` label of `name` (`down` or `up`).
fn label_of(name: &str) -> &'static [(&'static str, &'static str)] {
    match name {
        "down" => &[("direction", "down")],
        _ => &[("direction", "up")],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DirectionStats;
    use teleop_netem::{GilbertElliott, LinkConfig, Loss, Stats};

    #[test]
    fn every_family_has_both_directions_and_passes_the_checker() {
        let stats = RelayStats {
            elapsed_s: 2.5,
            seed: 7,
            client: None,
            down: DirectionStats {
                model: Stats {
                    received: 10,
                    delivered: 8,
                    dropped_loss: 2,
                    ..Stats::default()
                },
                sent: 8,
                ..DirectionStats::default()
            },
            up: DirectionStats::default(),
        };
        let config = PathConfig {
            down: LinkConfig::with_delay_ms(40.0),
            up: LinkConfig {
                loss: Loss::GilbertElliott(GilbertElliott::simple(0.01, 0.24)),
                ..LinkConfig::default()
            },
        };
        let text = render(&stats, (3, 0), &config);
        let samples = teleop_api::check_exposition(&text).unwrap();
        let get = |name: &str, direction: &str| {
            samples
                .iter()
                .find(|s| {
                    s.name == name
                        && s.labels
                            == vec![
                                ("role".to_owned(), "netem".to_owned()),
                                ("direction".to_owned(), direction.to_owned()),
                            ]
                })
                .unwrap_or_else(|| panic!("{name}{{direction={direction}}} in\n{text}"))
                .value
        };
        assert_eq!(get("netem_received_total", "down"), 10.0);
        assert_eq!(get("netem_sent_total", "down"), 8.0);
        assert_eq!(get("netem_dropped_loss_total", "down"), 2.0);
        assert_eq!(get("netem_received_total", "up"), 0.0);
        assert_eq!(get("netem_config_changes_total", "down"), 3.0);
        assert_eq!(get("netem_delay_seconds", "down"), 0.04);
        assert!((get("netem_loss_ratio", "up") - 0.04).abs() < 1e-12);
        assert_eq!(get("netem_rate_bytes_per_second", "up"), f64::INFINITY);
    }
}
