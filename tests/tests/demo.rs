//! `teleop-lab demo` as a user runs it: the whole live stack (slave-station, netem,
//! master-station) on loopback, for a fixed duration or until SIGINT; it writes
//! endpoints.json while running (with the children's HTTP APIs, the dashboard URL and the
//! token) and summary.json at the end, and leaves no child behind.
//!
//! Every wait has a deadline. The demo is killed when its guard drops, and its children
//! (whose PIDs endpoints.json names) are killed by [`Orphans`] should a test fail half-way.
//! No timing is asserted.

use serde_json::Value;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_tests::{binary, Process};

/// Startup, the run itself and the stop, with room for a slow machine.
const WAIT: Duration = Duration::from_secs(300);

/// teleop-lab, with the three programs it starts built beside it (the demo looks for them
/// next to its own executable).
fn demo_exe() -> PathBuf {
    binary("slave-station", "slave-station");
    binary("master-station", "master-station");
    binary("teleop-netem-relay", "netem");
    binary("teleop-lab", "teleop-lab")
}

/// Whether `pid` is a live process (not gone, not a zombie).
fn alive(pid: u64) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z'))
    })
}

/// Kills the children named in endpoints.json that are still running when dropped (only
/// processes whose command line still names the program, so a reused PID is left alone).
struct Orphans(Vec<(u64, &'static str)>);

impl Drop for Orphans {
    fn drop(&mut self) {
        for &(pid, program) in &self.0 {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            if alive(pid) && String::from_utf8_lossy(&cmdline).contains(program) {
                let _ = Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status();
            }
        }
    }
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}:\n{text}", path.display()))
}

/// Waits for endpoints.json (written once all three children are up).
fn wait_for_endpoints(out: &Path, demo: &Process) -> Value {
    let path = out.join("endpoints.json");
    let deadline = Instant::now() + WAIT;
    while !path.exists() {
        assert!(
            Instant::now() < deadline,
            "no endpoints.json within {WAIT:?}; stderr:\n{}",
            demo.stderr().join("\n")
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    read_json(&path)
}

/// The three children of endpoints.json, checked: a PID, a loopback address and a log each.
fn check_endpoints(e: &Value) -> Orphans {
    let mut pids = Vec::new();
    for (who, program) in [
        ("slave", "slave-station"),
        ("netem", "netem"),
        ("master", "master-station"),
    ] {
        let pid = e[who]["pid"]
            .as_u64()
            .unwrap_or_else(|| panic!("no {who}.pid in {e}"));
        pids.push((pid, program));
        assert!(
            Path::new(e[who]["log"].as_str().expect("a log path")).is_file(),
            "{e}"
        );
    }
    let orphans = Orphans(pids);
    for who in ["slave", "netem"] {
        let addr: std::net::SocketAddr = e[who]["addr"].as_str().unwrap().parse().unwrap();
        assert!(addr.ip().is_loopback(), "{e}");
        assert_eq!(e[who]["port"].as_u64(), Some(u64::from(addr.port())), "{e}");
        assert_ne!(addr.port(), 0, "{e}");
    }
    assert_eq!(e["master"]["connect"], e["netem"]["addr"], "{e}");
    assert_eq!(e["netem"]["forward"], e["slave"]["addr"], "{e}");
    orphans
}

/// `GET url` over HTTP/1.1 (loopback, `Connection: close`): the status code and the body.
fn http_get(url: &str) -> (u16, String) {
    let rest = url.strip_prefix("http://").expect("an http URL");
    let (host, path) = rest
        .split_once('/')
        .map_or((rest, "/".to_owned()), |(h, p)| (h, format!("/{p}")));
    let mut stream = std::net::TcpStream::connect(host).expect("the API accepts");
    stream.set_read_timeout(Some(WAIT)).unwrap();
    write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut response = Vec::new();
    stream.read_to_end(&mut response).expect("a response");
    let text = String::from_utf8_lossy(&response).into_owned();
    let (head, body) = text.split_once("\r\n\r\n").expect("headers and a body");
    let code = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no status in {head}"));
    let body = if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        dechunk(body)
    } else {
        body.to_owned()
    };
    (code, body)
}

/// The payload of a chunked body.
fn dechunk(mut body: &str) -> String {
    let mut out = String::new();
    for _ in 0..10_000 {
        let Some((size, rest)) = body.split_once("\r\n") else {
            break;
        };
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        body = rest[n..].trim_start_matches("\r\n");
    }
    out
}

/// The permission bits of `path`.
fn mode_of(path: &Path) -> u32 {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

/// endpoints.json's HTTP side: the three APIs on loopback, the dashboard with both other
/// APIs and the token (the one in DIR/api-token, mode 0600, and endpoints.json itself, which
/// holds it, 0600 too: issue 11), and the master's status.
fn check_http(e: &Value, out: &Path) {
    let token = e["token"]
        .as_str()
        .unwrap_or_else(|| panic!("no token in {e}"));
    assert_eq!(token.len(), 32, "{e}");
    assert!(token.bytes().all(|b| b.is_ascii_hexdigit()), "{e}");
    let file = out.join("api-token");
    assert_eq!(std::fs::read_to_string(&file).unwrap().trim(), token);
    assert_eq!(mode_of(&file), 0o600, "{}", file.display());
    let endpoints = out.join("endpoints.json");
    assert_eq!(mode_of(&endpoints), 0o600, "{}", endpoints.display());
    // The keys the demo generated are its stations' own.
    for key in ["certs/master.key", "certs/slave.key"] {
        assert_eq!(mode_of(&out.join(key)), 0o600, "{key}");
    }
    let mut urls = Vec::new();
    for key in ["master_http", "slave_http", "netem_http"] {
        let url = e[key].as_str().unwrap_or_else(|| panic!("no {key} in {e}"));
        let addr: std::net::SocketAddr = url.strip_prefix("http://").unwrap().parse().unwrap();
        assert!(addr.ip().is_loopback() && addr.port() != 0, "{e}");
        urls.push(url);
    }
    assert_eq!(
        e["dashboard"].as_str().unwrap(),
        format!(
            "{}/?slave={}&netem={}#token={token}",
            urls[0], urls[1], urls[2]
        ),
        "{e}"
    );
    for (url, role) in [(urls[0], "master"), (urls[1], "slave"), (urls[2], "netem")] {
        let (code, body) = http_get(&format!("{url}/api/status"));
        assert_eq!(code, 200, "{url}/api/status: {body}");
        let v: Value = serde_json::from_str(&body).unwrap_or_else(|e| panic!("{e}: {body}"));
        assert_eq!(v["role"], role, "{body}");
    }
    check_scrape_config(out, &urls);
}

/// prometheus.yml in the run folder: one target per API, at the ports endpoints.json names,
/// each with its program; `promtool check config` accepts it where promtool is installed.
fn check_scrape_config(out: &Path, urls: &[&str]) {
    let path = out.join("prometheus.yml");
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("no {}: {e}", path.display()));
    for (url, program) in urls
        .iter()
        .zip(["master-station", "slave-station", "netem"])
    {
        let target = format!(
            "- targets: [\"{}\"]\n        labels:\n          program: {program}",
            url.strip_prefix("http://").unwrap()
        );
        assert!(text.contains(&target), "{target} not in:\n{text}");
    }
    if let Some(promtool) = teleop_tests::promtool() {
        let check = Command::new(promtool)
            .args(["check", "config", "--syntax-only"])
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            check.status.success(),
            "promtool check config:\n{}{}",
            String::from_utf8_lossy(&check.stdout),
            String::from_utf8_lossy(&check.stderr)
        );
    }
}

/// summary.json: the settings, a finite RMSE or the documented null with its reason, and
/// every child ended.
fn check_summary(out: &Path, stopped_by: &str) -> Value {
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["stopped_by"], stopped_by, "{s}");
    assert_eq!(s["mode"], "hc", "{s}");
    assert_eq!(s["delay_ms"].as_f64(), Some(50.0), "{s}");
    assert_eq!(s["seed"].as_u64(), Some(1), "{s}");
    assert_eq!(s["env"], "foam", "{s}");
    let source = s["source"].as_str().expect("a source");
    assert!(["status lines", "mcap recordings"].contains(&source), "{s}");
    // Both figures, named by their windows; the palpation one only where the recordings
    // mark the operator's phase.
    for key in ["prediction_rmse_all_n", "prediction_rmse_palpation_n"] {
        match &s[key] {
            Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{s}"),
            // The documented fallback: null when no slave sample found a match, with why.
            Value::Null => assert!(!s["evaluated"].as_str().unwrap().is_empty(), "{s}"),
            other => panic!("{key} = {other}: {s}"),
        }
    }
    if source == "status lines" {
        assert!(s["prediction_rmse_palpation_n"].is_null(), "{s}");
    }
    let max_force = s["max_force_n"].as_f64().expect("a max force");
    assert!(max_force.is_finite() && max_force >= 0.0, "{s}");
    for who in ["slave", "netem", "master"] {
        assert!(s["children"][who]["status"].is_string(), "{s}");
        assert!(out.join(format!("{who}.log")).is_file());
    }
    s
}

#[test]
fn a_demo_with_a_duration_runs_the_stack_and_writes_endpoints_summary_and_logs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let mut demo = Process::start(
        &demo_exe(),
        &[
            "demo",
            "--duration-s",
            "8",
            "--delay-ms",
            "50",
            "--out",
            out_s,
        ],
        dir.path(),
    );
    let e = wait_for_endpoints(&out, &demo);
    let _orphans = check_endpoints(&e);
    let status = demo.wait(WAIT);
    let log = demo.stderr().join("\n");
    assert!(status.success(), "demo exited with {status}:\n{log}");
    let s = check_summary(&out, "duration");
    for who in ["slave", "netem", "master"] {
        let pid = e[who]["pid"].as_u64().unwrap();
        assert!(!alive(pid), "{who} (pid {pid}) still runs");
        assert_eq!(s["children"][who]["pid"].as_u64(), Some(pid), "{s}");
    }
    // The run was connected: the master logged its link, the relay its counters.
    let master_log = std::fs::read_to_string(out.join("master.log")).unwrap();
    assert!(
        master_log.contains("connected to the slave"),
        "{master_log}"
    );
    assert!(
        s["netem"]["up"]["delivered"].as_u64().unwrap_or(0) > 0,
        "{s}"
    );
    assert!(out.join("certs/ca.pem").is_file());
    assert!(log.contains("prediction RMSE"), "{log}");
    assert!(log.contains("summary.json"), "{log}");
}

/// A port P with P, P+1 and P+2 free on 127.0.0.1 just now (bounded tries).
fn three_free_ports() -> u16 {
    for _ in 0..50 {
        let first = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let p = first.local_addr().unwrap().port();
        if p > 65_000 {
            continue;
        }
        drop(first);
        let all: Vec<_> = (p..p + 3)
            .map(|q| std::net::TcpListener::bind(("127.0.0.1", q)))
            .collect();
        if all.iter().all(Result::is_ok) {
            return p;
        }
    }
    panic!("no three consecutive free ports on 127.0.0.1");
}

/// Also: the installed binaries (--no-build: the three built beside teleop-lab), fixed HTTP
/// ports (--ports), a per-direction delay and a percentage handed to the relay.
#[test]
fn a_demo_stopped_by_sigint_still_writes_the_summary_and_leaves_no_child() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let base = three_free_ports();
    let base_s = base.to_string();
    let mut demo = Process::start(
        &demo_exe(),
        &[
            "demo",
            "--delay-ms",
            "50",
            "--up-delay-ms",
            "20",
            "--loss",
            "1%",
            "--ports",
            &base_s,
            "--no-build",
            "--out",
            out_s,
        ],
        dir.path(),
    );
    let e = wait_for_endpoints(&out, &demo);
    let _orphans = check_endpoints(&e);
    check_http(&e, &out);
    for (key, port) in [
        ("master_http", base),
        ("slave_http", base + 1),
        ("netem_http", base + 2),
    ] {
        assert_eq!(e[key], format!("http://127.0.0.1:{port}"), "{e}");
    }
    let (code, body) = http_get(&format!("http://127.0.0.1:{}/api/netem", base + 2));
    assert_eq!(code, 200, "{body}");
    let imp: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(imp["down"]["delay_ms"].as_f64(), Some(50.0), "{imp}");
    assert_eq!(imp["up"]["delay_ms"].as_f64(), Some(20.0), "{imp}");
    for d in ["down", "up"] {
        assert_eq!(imp[d]["loss"].as_f64(), Some(0.01), "{imp}");
    }
    assert!(
        !demo.stderr().join("\n").contains("cargo build"),
        "--no-build ran cargo"
    );
    let dashboard = e["dashboard"].as_str().unwrap();
    let printed = format!("open {dashboard} in a browser");
    assert!(
        demo.stderr_line(WAIT, |l| l.contains(&printed)).is_some(),
        "the dashboard URL is printed:\n{}",
        demo.stderr().join("\n")
    );
    std::thread::sleep(Duration::from_secs(4));
    let sent = Command::new("kill")
        .args(["-INT", &demo.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let status = demo.wait(WAIT);
    let log = demo.stderr().join("\n");
    assert!(status.success(), "demo exited with {status}:\n{log}");
    let s = check_summary(&out, "signal");
    assert_eq!(s["loss"].as_f64(), Some(0.01), "{s}");
    assert_eq!(
        s["netem_options"],
        serde_json::json!(["--loss", "0.01", "--up-delay-ms", "20"]),
        "{s}"
    );
    for who in ["slave", "netem", "master"] {
        let pid = e[who]["pid"].as_u64().unwrap();
        assert!(!alive(pid), "{who} (pid {pid}) still runs:\n{log}");
        assert_eq!(s["children"][who]["killed"], false, "{s}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_value_and_help_teaches() {
    let exe = demo_exe();
    for (args, named) in [
        (vec!["demo", "--loss", "1.5"], "--loss"),
        (vec!["demo", "--up-loss", "150%"], "--up-loss"),
        (vec!["demo", "--down-rate-kbit", "0"], "--down-rate-kbit"),
        (vec!["demo", "--ports", "70000"], "--ports"),
        (vec!["demo", "--delay-ms", "-5"], "--delay-ms"),
        (vec!["demo", "--env", "granite"], "--env"),
        (vec!["demo", "--mode", "telepathy"], "--mode"),
    ] {
        let out = Command::new(&exe).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(named) && err.contains(args[2]),
            "{args:?}: {err}"
        );
    }
    let help = Command::new(&exe)
        .args(["demo", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    for needle in [
        "Examples:",
        "endpoints.json",
        "summary.json",
        "--duration-s",
        "auto",
    ] {
        assert!(help.contains(needle), "{needle}:\n{help}");
    }
}
