//! The stations' HTTP API over the real binaries on 127.0.0.1 (issue 5): status fields,
//! 401/400/200, a mode change and the e-stop reaching both cores, history, metrics, the live
//! WebSocket, and the token printed once on stdout and never logged; plus the start-up
//! errors of a bad `--http` and a taken port.
//!
//! Every wait polls with a deadline; every child is killed when its guard drops. The loop
//! rates are checked only for being the right order of magnitude (1 kHz vs 200 Hz), never
//! judged as performance.

use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{http_addr, master_exe, slave_exe, start_master, start_slave, Process};

const WAIT: Duration = Duration::from_secs(30);

struct Station {
    process: Process,
    base: String,
}

/// A slave with a generated token (read from its stdout) and a master with a token file.
fn start_pair(dir: &Path) -> (Station, String, Station, String) {
    // Build both first, so that the slave's duration is not spent building the master.
    let _ = master_exe();
    let (slave, quic) = start_slave(
        dir,
        "127.0.0.1:0",
        &["--http", "127.0.0.1:0", "--duration-s", "90"],
        WAIT,
    );
    let quic = quic.to_string();
    let token_line = slave
        .stdout_line(WAIT, |l| l.starts_with("api token: "))
        .unwrap_or_else(|| panic!("no `api token:` on stdout:\n{:?}", slave.stdout()));
    let slave_token = token_line["api token: ".len()..].trim().to_string();
    let slave_base = format!("http://{}", http_addr(&slave, WAIT));

    let master_token = "master-token-from-a-file-0042".to_string();
    std::fs::write(dir.join("master.token"), format!("{master_token}\n")).unwrap();
    let master = start_master(
        dir,
        &quic,
        &[
            "--http",
            "127.0.0.1:0",
            "--api-token-file",
            "master.token",
            "--duration-s",
            "80",
        ],
    );
    let master_base = format!("http://{}", http_addr(&master, WAIT));
    (
        Station {
            process: slave,
            base: slave_base,
        },
        slave_token,
        Station {
            process: master,
            base: master_base,
        },
        master_token,
    )
}

/// `(status, body)` of one request.
fn call(method: &str, url: &str, token: Option<&str>, body: Option<&str>) -> (u16, String) {
    let mut req = ureq::request(method, url).timeout(Duration::from_secs(10));
    if let Some(t) = token {
        req = req.set("Authorization", &format!("Bearer {t}"));
    }
    let result = match body {
        Some(b) => req.set("Content-Type", "application/json").send_string(b),
        None => req.call(),
    };
    let resp = match result {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("{method} {url}: {e}"),
    };
    (resp.status(), resp.into_string().unwrap())
}

/// `POST BASE/api/PATH` with `token` and no body; asserts 200.
fn post_ok(base: &str, path: &str, token: &str) {
    let (code, body) = call("POST", &format!("{base}/api/{path}"), Some(token), None);
    assert_eq!(code, 200, "{body}");
}

fn json(body: &str) -> Value {
    serde_json::from_str(body).unwrap_or_else(|e| panic!("not JSON ({e}): {body}"))
}

fn status(s: &Station) -> Value {
    let (code, body) = call("GET", &format!("{}/api/status", s.base), None, None);
    assert_eq!(code, 200, "{body}");
    json(&body)
}

/// Polls both stations' status until `pred` holds for each, or panics after [`WAIT`].
fn wait_both(stations: [&Station; 2], what: &str, pred: impl Fn(&Value) -> bool) -> [Value; 2] {
    let deadline = Instant::now() + WAIT;
    loop {
        let got = stations.map(status);
        if got.iter().all(&pred) {
            return got;
        }
        if Instant::now() >= deadline {
            panic!(
                "{what}: not within {WAIT:?}; statuses:\n{}\n{}\nmaster log:\n{}",
                got[0],
                got[1],
                stations[1].process.stderr().join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn the_api_reports_both_stations_and_its_commands_reach_both_cores() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let (slave, slave_token, master, master_token) = start_pair(dir.path());
    let both = [&slave, &master];

    // Status: connected, roles, the loop measured.
    let [s, m] = wait_both(both, "link up and loop measured", |v| {
        v["link"]["connected"] == true && v["loop"]["period_p50_us"].is_number()
    });
    assert_eq!(
        (s["role"].as_str(), m["role"].as_str()),
        (Some("slave"), Some("master"))
    );
    for v in [&s, &m] {
        for key in teleop_api::status::STATUS_SECTIONS {
            assert!(!v[key].is_null(), "{key} missing: {v}");
        }
        assert_eq!(v["session"]["number"], 1);
        assert!(
            v["session"]["id"].as_str().is_some_and(|id| id.len() == 16),
            "{v}"
        );
        assert_eq!(v["safety"]["estop_latched"], false);
    }
    assert_eq!(
        s["session"]["id"], m["session"]["id"],
        "the slave reports the master's session id"
    );
    let rate = |v: &Value| v["loop"]["rate_hz"].as_f64().unwrap();
    assert!(
        (300.0..=1_100.0).contains(&rate(&m)),
        "master rate_hz {}",
        rate(&m)
    );
    assert!(
        (50.0..=220.0).contains(&rate(&s)),
        "slave rate_hz {}",
        rate(&s)
    );
    assert!(m["link"]["rtt_ms"].is_number() || m["link"]["datagrams_received"].as_u64() > Some(0));
    assert!(s["link"]["datagrams_received"].as_u64().unwrap() > 0);
    assert!(m["sample"]["x_m_mm"].is_number(), "{m}");
    assert!(
        s["sample"]["x_s_mm"].is_number() && s["sample"]["f_s_n"].is_number(),
        "{s}"
    );

    // 401 without a token and with a wrong one (the slave's token is wrong for the master).
    let mode_url = format!("{}/api/mode", master.base);
    let (code, body) = call("POST", &mode_url, None, Some(r#"{"mode":"kv"}"#));
    assert_eq!(code, 401, "{body}");
    assert!(json(&body)["error"].is_string());
    let (code, _) = call(
        "POST",
        &mode_url,
        Some(&slave_token),
        Some(r#"{"mode":"kv"}"#),
    );
    assert_eq!(code, 401);
    let (code, body) = call(
        "POST",
        &format!("{}/api/estop", slave.base),
        Some("nope"),
        None,
    );
    assert_eq!(code, 401, "{body}");
    // 400 naming the bad value.
    let (code, body) = call(
        "POST",
        &mode_url,
        Some(&master_token),
        Some(r#"{"mode":"fast"}"#),
    );
    assert_eq!(code, 400, "{body}");
    assert!(
        json(&body)["error"].as_str().unwrap().contains("fast"),
        "{body}"
    );
    // The slave's mode is the master's to choose.
    let (code, body) = call(
        "POST",
        &format!("{}/api/mode", slave.base),
        Some(&slave_token),
        Some(r#"{"mode":"kv"}"#),
    );
    assert_eq!(code, 409, "{body}");
    assert!(
        json(&body)["error"].as_str().unwrap().contains("master"),
        "{body}"
    );
    // Nothing changed so far.
    assert_eq!(status(&master)["mode"]["requested"], "hc");

    // 200, and both cores switch.
    let (code, body) = call(
        "POST",
        &mode_url,
        Some(&master_token),
        Some(r#"{"mode":"kv"}"#),
    );
    assert_eq!(code, 200, "{body}");
    wait_both(both, "kv active on both", |v| v["mode"]["active"] == "kv");

    // E-stop from the master latches both, each naming it the master's; reset from the
    // master clears both.
    let origin = |v: &Value, i: usize| v["safety"]["estop_latches"][i]["origin"].clone();
    post_ok(&master.base, "estop", &master_token);
    wait_both(both, "e-stop latched on both", |v| {
        v["safety"]["estop_latched"] == true && origin(v, 0) == "master"
    });
    post_ok(&master.base, "estop/reset", &master_token);
    wait_both(both, "e-stop cleared on both", |v| {
        v["safety"]["estop_latched"] == false
    });
    // E-stop from the slave reaches the master too, as the slave's.
    post_ok(&slave.base, "estop", &slave_token);
    wait_both(both, "slave e-stop latched on both", |v| {
        v["safety"]["estop_latched"] == true && origin(v, 0) == "slave"
    });
    post_ok(&master.base, "estop/reset", &master_token);
    wait_both(both, "cleared again", |v| {
        v["safety"]["estop_latched"] == false
    });

    // History: 100 Hz samples, oldest first, at most the window.
    for st in both {
        let (code, body) = call(
            "GET",
            &format!("{}/api/history?seconds=2", st.base),
            None,
            None,
        );
        assert_eq!(code, 200, "{body}");
        let h = json(&body);
        let samples = h["samples"].as_array().unwrap();
        assert!(
            !samples.is_empty() && samples.len() <= 201,
            "{} samples",
            samples.len()
        );
        let t: Vec<f64> = samples.iter().map(|s| s["t_s"].as_f64().unwrap()).collect();
        assert!(t.windows(2).all(|w| w[0] < w[1]));
        assert!(t.last().unwrap() - t[0] <= 2.0 + 1e-9);
        assert_eq!(h["period_s"], 0.01);
    }

    // Metrics: valid exposition with every named series.
    for st in both {
        let (code, text) = call("GET", &format!("{}/metrics", st.base), None, None);
        assert_eq!(code, 200);
        let samples = teleop_api::check_exposition(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let role = status(st)["role"].as_str().unwrap().to_owned();
        let master = role == "master";
        // The role's families, none of the other role's alone, each sample labelled.
        for family in teleop_api::station::METRIC_FAMILIES {
            let present = samples
                .iter()
                .any(|s| s.name == family.name || s.name.starts_with(&format!("{}_", family.name)));
            let expected = if master { family.master } else { family.slave };
            assert_eq!(present, expected, "{role}: {}:\n{text}", family.name);
        }
        assert!(samples
            .iter()
            .all(|s| s.labels.first() == Some(&("role".to_owned(), role.clone()))));
        let count = samples
            .iter()
            .find(|s| s.name == "teleop_loop_period_seconds_count")
            .unwrap();
        assert!(count.value > 0.0, "no loop periods counted");
    }

    // The live socket delivers snapshots.
    let url = format!("{}/api/live", master.base.replace("http://", "ws://"));
    let (mut socket, _) = tungstenite::connect(url).unwrap();
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = socket.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    let deadline = Instant::now() + WAIT;
    let (mut frames, mut samples) = (0, 0);
    while frames < 10 && Instant::now() < deadline {
        if let tungstenite::Message::Text(text) = socket.read().unwrap() {
            let f = json(&text);
            assert_eq!(f["type"], "snapshot");
            assert_eq!(f["status"]["role"], "master");
            samples += f["samples"].as_array().unwrap().len();
            frames += 1;
        }
    }
    assert_eq!(frames, 10, "fewer than 10 live frames within {WAIT:?}");
    assert!(samples > 0, "no samples in 10 frames");
    let _ = socket.close(None);

    // The generated token is on the slave's stdout once, and in no log line of either.
    let printed: Vec<String> = slave
        .process
        .stdout()
        .into_iter()
        .filter(|l| l.starts_with("api token: "))
        .collect();
    assert_eq!(printed.len(), 1, "{printed:?}");
    assert!(
        !master
            .process
            .stdout()
            .iter()
            .any(|l| l.contains("api token")),
        "a token from a file is not printed"
    );
    for st in both {
        for token in [&slave_token, &master_token] {
            assert!(
                !st.process
                    .stderr()
                    .iter()
                    .any(|l| l.contains(token.as_str())),
                "a token in the log"
            );
        }
    }
}

#[test]
fn a_bad_http_address_and_a_taken_port_stop_start_up_naming_the_address() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let mut p = start_master(dir.path(), "127.0.0.1:9", &["--http", "localhost"]);
    assert!(!p.wait(WAIT).success());
    let log = p.stderr().join("\n");
    assert!(
        log.contains("--http") && log.contains("\"localhost\"") && log.contains("ip:port"),
        "{log}"
    );

    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let mut p = Process::start(
        &slave_exe(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--certs",
            "certs",
            "--http",
            &addr,
        ],
        dir.path(),
    );
    assert!(!p.wait(WAIT).success());
    let log = p.stderr().join("\n");
    assert!(log.contains(&addr) && log.contains("cannot bind"), "{log}");
}
