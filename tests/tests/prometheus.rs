//! The three programs' `/metrics` as Prometheus's own tools read them (issue 12): `promtool
//! check metrics` (the exposition format and the naming conventions: base units, `_total`
//! counters, no abbreviated units) passes on the slave, the master and the relay, each sample
//! says its `role`, each exports `teleop_build_info` with the commit it was built from, and
//! every series the shipped Grafana dashboard (docs/grafana-dashboard.json) queries is one a
//! program exports, so a rename that forgets the dashboard fails here.
//!
//! promtool comes from Debian's `prometheus` package (`.ci/run` installs it); without it the
//! test fails when `CI` is set and is skipped otherwise.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;
use teleop_link::keygen;
use teleop_tests::{http_addr, master_exe, promtool, start_master, start_netem, start_slave};

const WAIT: Duration = Duration::from_secs(60);

fn get(url: &str) -> String {
    ureq::get(url)
        .timeout(Duration::from_secs(10))
        .call()
        .unwrap_or_else(|e| panic!("{url}: {e}"))
        .into_string()
        .unwrap()
}

/// `promtool check metrics` on `text`: its exit status and everything it said.
fn check_metrics(promtool: &Path, text: &str) -> (bool, String) {
    let mut child = Command::new(promtool)
        .args(["check", "metrics"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), said)
}

/// The metric names in a PromQL expression: the identifiers that start with `teleop_` or
/// `netem_` (label names and values never do here).
fn metric_names(expr: &str) -> Vec<String> {
    let mut out = Vec::new();
    let bytes = expr.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let starts = (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_'))
            && (expr[i..].starts_with("teleop_") || expr[i..].starts_with("netem_"));
        if starts {
            let end = expr[i..]
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .map_or(expr.len(), |n| i + n);
            out.push(expr[i..end].to_owned());
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

/// Every `expr` of the dashboard's panels.
fn dashboard_exprs() -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/grafana-dashboard.json");
    let text = std::fs::read_to_string(&path).unwrap();
    let dash: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut out = Vec::new();
    for panel in dash["panels"].as_array().unwrap() {
        for target in panel["targets"].as_array().into_iter().flatten() {
            out.push(target["expr"].as_str().unwrap().to_owned());
        }
    }
    out
}

#[test]
fn promtool_passes_every_programs_metrics_and_the_dashboard_queries_only_exported_series() {
    let Some(promtool) = promtool() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let _ = master_exe();
    let http = ["--http", "127.0.0.1:0"];
    let station = ["--http", "127.0.0.1:0", "--duration-s", "120"];
    let (slave, quic) = start_slave(dir.path(), "127.0.0.1:0", &station, WAIT);
    let (netem, relay) = start_netem(dir.path(), quic, &http, WAIT);
    let master = start_master(dir.path(), &relay.to_string(), &station);
    let mut exported = BTreeSet::new();
    for (role, p) in [("slave", &slave), ("netem", &netem), ("master", &master)] {
        let base = format!("http://{}", http_addr(p, WAIT));
        let text = get(&format!("{base}/metrics"));
        let (ok, said) = check_metrics(&promtool, &text);
        assert!(
            ok && said.trim().is_empty(),
            "{role}: promtool says:\n{said}\n{text}"
        );
        let samples = teleop_api::check_exposition(&text).unwrap();
        let role_label = ("role".to_owned(), role.to_owned());
        assert!(
            samples.iter().all(|s| s.labels.contains(&role_label)),
            "{role}: a sample without role=\"{role}\":\n{text}"
        );
        let info = samples
            .iter()
            .find(|s| s.name == "teleop_build_info")
            .unwrap_or_else(|| panic!("{role}: no teleop_build_info"));
        let commit = info
            .labels
            .iter()
            .find(|(k, _)| k == "commit")
            .map(|(_, v)| v.as_str())
            .unwrap();
        // Built in this checkout: the commit is a git hash (unknown only without git).
        let in_git = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../.git")
            .exists();
        if in_git {
            assert!(
                commit.len() == 40 && commit.bytes().all(|b| b.is_ascii_hexdigit()),
                "{role}: commit {commit:?}"
            );
        }
        exported.extend(samples.into_iter().map(|s| s.name));
    }
    // Every series the dashboard queries is exported (histograms through their _bucket).
    let mut queried = 0;
    for expr in dashboard_exprs() {
        for name in metric_names(&expr) {
            queried += 1;
            assert!(
                exported.contains(&name),
                "the dashboard queries {name} ({expr}), which no program exports; exported: \
                 {exported:?}"
            );
        }
    }
    assert!(queried >= 20, "the dashboard queries only {queried} series");
}

#[test]
fn the_name_scanner_finds_every_series_of_an_expression() {
    assert_eq!(
        metric_names(
            "histogram_quantile(0.99, sum by (le) (rate(teleop_rtt_seconds_bucket{role=\"master\"}[30s]))) / netem_delay_seconds"
        ),
        vec!["teleop_rtt_seconds_bucket", "netem_delay_seconds"]
    );
    assert!(metric_names("rate(x_teleop_y[1m])").is_empty());
}
