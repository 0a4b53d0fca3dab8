//! `prometheus.yml`: a Prometheus scrape configuration for this demo's ports, written into the
//! run folder beside `endpoints.json` (docs/API.md#prometheus-and-grafana). `prometheus
//! --config.file=DIR/prometheus.yml` then scrapes the three programs every second; their
//! samples carry `role="master"|"slave"|"netem"` themselves, and each target adds the
//! `program` it is.

use super::stack::HttpAddrs;
use anyhow::Context;
use std::fmt::Write as _;
use std::path::Path;

/// The file's name in the run folder.
pub const FILE: &str = "prometheus.yml";

/// The configuration text for the programs of `http` that serve an API (none: no target).
pub fn config(http: HttpAddrs) -> String {
    let mut out = String::from(
        "# Prometheus scrape configuration for one `teleop-lab demo` run, written by the demo for\n\
         # its ports (docs/API.md#prometheus-and-grafana):\n\
         #   prometheus --config.file=prometheus.yml\n\
         # The Grafana dashboard docs/grafana-dashboard.json reads these series.\n\
         global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\n\
         scrape_configs:\n  - job_name: teleop\n    metrics_path: /metrics\n    static_configs:\n",
    );
    let programs = [
        ("master-station", http.master),
        ("slave-station", http.slave),
        ("netem", http.netem),
    ];
    let mut any = false;
    for (program, addr) in programs {
        if let Some(addr) = addr {
            any = true;
            let _ = writeln!(
                out,
                "      - targets: [\"{addr}\"]\n        labels:\n          program: {program}"
            );
        }
    }
    if !any {
        out.push_str("      []\n");
    }
    out
}

/// Writes [`config`] to `dir/prometheus.yml`.
pub fn write(dir: &Path, http: HttpAddrs) -> anyhow::Result<()> {
    let path = dir.join(FILE);
    std::fs::write(&path, config(http)).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_program_with_an_api_is_a_target_with_its_name() {
        let http = HttpAddrs {
            master: Some("127.0.0.1:40003".parse().unwrap()),
            slave: None,
            netem: Some("127.0.0.1:40005".parse().unwrap()),
        };
        let text = config(http);
        assert!(text.contains("- targets: [\"127.0.0.1:40003\"]\n        labels:\n          program: master-station"), "{text}");
        assert!(
            text.contains(
                "- targets: [\"127.0.0.1:40005\"]\n        labels:\n          program: netem"
            ),
            "{text}"
        );
        assert!(!text.contains("slave-station"), "{text}");
        let none = config(HttpAddrs {
            master: None,
            slave: None,
            netem: None,
        });
        assert!(none.ends_with("    static_configs:\n      []\n"), "{none}");
    }
}
