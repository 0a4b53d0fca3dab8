//! A station's API served for real on 127.0.0.1:0, driven over HTTP and WebSocket: the
//! bearer check (401), bad bodies (400 naming the value), accepted commands reaching the
//! station's control (200), CORS for the configured origin only, the metrics document, the OpenAPI document against the
//! router's routes, history windows, live frames and the embedded dashboard.
//!
//! The "station" here is a recording [`StationControl`] and a [`Publisher`] fed from the
//! test, so what the API says can be compared with what was published. Every wait is
//! bounded.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleop_api::publish::Publisher;
use teleop_api::station::{self, StationControl, StationState, METRIC_FAMILIES};
use teleop_api::status::{Role, Status};
use teleop_api::{check_exposition, ApiError, ApiToken, TokenSource};
use teleop_wire::Mode;

const TOKEN: &str = "test-token-0123456789abcdef";

/// A control that records what it was asked, or refuses the mode (as the slave does).
#[derive(Default)]
struct Recorder {
    calls: Mutex<Vec<String>>,
    refuse_mode: bool,
}

impl StationControl for Recorder {
    fn request_mode(&self, mode: Mode) -> Result<String, ApiError> {
        if self.refuse_mode {
            return Err(ApiError::Conflict("ask the master".into()));
        }
        self.calls.lock().unwrap().push(format!("mode {mode}"));
        Ok("queued".into())
    }
    fn estop(&self) -> Result<String, ApiError> {
        self.calls.lock().unwrap().push("estop".into());
        Ok("queued".into())
    }
    fn reset(&self) -> Result<String, ApiError> {
        self.calls.lock().unwrap().push("reset".into());
        Ok("queued".into())
    }
}

struct Harness {
    base: String,
    control: Arc<Recorder>,
    publisher: Publisher,
    _runtime: tokio::runtime::Runtime,
}

fn status_at(t_s: f64, sent: u64) -> Status {
    let mut s = Status::initial(Role::Master, Mode::Hc, 1000.0);
    s.uptime_s = t_s;
    s.sample.t_s = t_s;
    s.sample.x_m_mm = Some(t_s * 2.0);
    s.link.datagrams_sent = sent;
    s.estimator.k = Some(0.25);
    s
}

/// The origin of the page the tests' server allows (the master's dashboard).
const DASHBOARD: &str = "http://127.0.0.1:7080";

fn start(refuse_mode: bool) -> Harness {
    let options = teleop_api::ServeOptions {
        access: teleop_api::AccessRules {
            allowed_origins: vec![DASHBOARD.parse().unwrap()],
            ..Default::default()
        },
        ..Default::default()
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (publisher, feed) = Publisher::new(1000.0, status_at(0.0, 0));
    let control = Arc::new(Recorder {
        refuse_mode,
        ..Recorder::default()
    });
    let mut state = StationState::new(
        feed,
        control.clone(),
        ApiToken::new(TOKEN, TokenSource::Env).unwrap(),
    );
    state.allowed_origins = options.access.allowed_origins.clone().into();
    let server = runtime
        .block_on(teleop_api::serve(
            "127.0.0.1:0".parse().unwrap(),
            station::router(state),
            &options,
            std::future::pending(),
        ))
        .unwrap();
    Harness {
        base: format!("http://{}", server.addr),
        control,
        publisher,
        _runtime: runtime,
    }
}

/// Publishes `n` samples 10 ms apart starting at `t0_s`.
fn publish(h: &mut Harness, t0_s: f64, n: u64) {
    for i in 0..n {
        let t_s = t0_s + i as f64 * 0.01;
        let now_us = (t_s * 1e6).round() as u64;
        h.publisher.tick(now_us, 0);
        assert!(h.publisher.due(now_us));
        h.publisher.publish(now_us, status_at(t_s, 100 + i));
    }
}

struct Reply {
    status: u16,
    body: String,
    headers: Vec<(String, String)>,
}

impl Reply {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.body))
    }
}

fn call(method: &str, url: &str, headers: &[(&str, &str)], body: Option<&str>) -> Reply {
    let mut req = ureq::request(method, url).timeout(Duration::from_secs(10));
    for (k, v) in headers {
        req = req.set(k, v);
    }
    let result = match body {
        Some(b) => req.send_string(b),
        None => req.call(),
    };
    let resp = match result {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => panic!("{method} {url}: {e}"),
    };
    let status = resp.status();
    let headers = resp
        .headers_names()
        .into_iter()
        .map(|n| {
            let v = resp.header(&n).unwrap_or("").to_owned();
            (n, v)
        })
        .collect();
    let body = resp.into_string().unwrap();
    Reply {
        status,
        body,
        headers,
    }
}

fn bearer(token: &str) -> String {
    format!("Bearer {token}")
}

#[test]
fn commands_need_the_token_and_a_good_body_and_then_reach_the_station() {
    let h = start(false);
    let url = |p: &str| format!("{}{p}", h.base);
    let good = bearer(TOKEN);
    let wrong = bearer("not-the-token");
    for path in ["/api/mode", "/api/estop", "/api/estop/reset"] {
        let r = call("POST", &url(path), &[], Some(r#"{"mode":"kv"}"#));
        assert_eq!(r.status, 401, "{path}: {}", r.body);
        assert!(r.json()["error"]
            .as_str()
            .unwrap()
            .contains("Authorization"));
        let r = call(
            "POST",
            &url(path),
            &[("Authorization", &wrong)],
            Some(r#"{"mode":"kv"}"#),
        );
        assert_eq!(r.status, 401, "{path}: {}", r.body);
        assert!(
            !r.body.contains("not-the-token"),
            "echoes the token: {}",
            r.body
        );
    }
    assert!(
        h.control.calls.lock().unwrap().is_empty(),
        "a refused call got through"
    );

    let auth = [("Authorization", good.as_str())];
    let r = call("POST", &url("/api/mode"), &auth, Some(r#"{"mode":"fast"}"#));
    assert_eq!(r.status, 400);
    let e = r.json()["error"].as_str().unwrap().to_owned();
    assert!(e.contains("\"fast\"") && e.contains("kv"), "{e}");
    let r = call("POST", &url("/api/mode"), &auth, Some("mode=kv"));
    assert_eq!(r.status, 400);
    assert!(r.json()["error"].as_str().unwrap().contains("not JSON"));
    let r = call("POST", &url("/api/mode"), &auth, Some(r#"{"mood":"kv"}"#));
    assert_eq!(r.status, 400);
    assert!(r.json()["error"].as_str().unwrap().contains("no \"mode\""));
    assert!(h.control.calls.lock().unwrap().is_empty());

    let r = call("POST", &url("/api/mode"), &auth, Some(r#"{"mode":"kv"}"#));
    assert_eq!(r.status, 200, "{}", r.body);
    assert_eq!(r.json()["mode"], "kv");
    let r = call("POST", &url("/api/estop"), &auth, None);
    assert_eq!(
        (r.status, r.json()["command"].as_str()),
        (200, Some("estop"))
    );
    let r = call("POST", &url("/api/estop/reset"), &auth, None);
    assert_eq!(r.status, 200);
    assert_eq!(
        *h.control.calls.lock().unwrap(),
        vec!["mode kv".to_owned(), "estop".into(), "reset".into()]
    );
}

#[test]
fn a_station_that_refuses_the_mode_answers_409() {
    let h = start(true);
    let good = bearer(TOKEN);
    let r = call(
        "POST",
        &format!("{}/api/mode", h.base),
        &[("Authorization", &good)],
        Some(r#"{"mode":"kv"}"#),
    );
    assert_eq!(r.status, 409);
    assert!(r.json()["error"].as_str().unwrap().contains("master"));
}

#[test]
fn only_the_configured_origin_gets_cors_and_its_preflights_allow_the_dashboards_calls() {
    let h = start(false);
    let r = call(
        "GET",
        &format!("{}/api/status", h.base),
        &[("Origin", DASHBOARD)],
        None,
    );
    assert_eq!(r.status, 200);
    assert_eq!(r.header("access-control-allow-origin"), Some(DASHBOARD));
    let r = call(
        "POST",
        &format!("{}/api/estop", h.base),
        &[("Origin", DASHBOARD)],
        None,
    );
    assert_eq!(r.status, 401);
    assert_eq!(r.header("access-control-allow-origin"), Some(DASHBOARD));
    let r = call(
        "OPTIONS",
        &format!("{}/api/mode", h.base),
        &[
            ("Origin", DASHBOARD),
            ("Access-Control-Request-Method", "POST"),
            (
                "Access-Control-Request-Headers",
                "authorization,content-type",
            ),
        ],
        None,
    );
    assert!(r.status == 200 || r.status == 204, "{}", r.status);
    assert_eq!(r.header("access-control-allow-origin"), Some(DASHBOARD));
    let methods = r
        .header("access-control-allow-methods")
        .unwrap()
        .to_ascii_uppercase();
    for m in ["GET", "POST", "PUT"] {
        assert!(methods.contains(m), "{methods}");
    }
    let allowed = r
        .header("access-control-allow-headers")
        .unwrap()
        .to_ascii_lowercase();
    assert!(
        allowed.contains("authorization") && allowed.contains("content-type"),
        "{allowed}"
    );
    // Another origin: refused before any route, and no CORS header for it.
    for method in ["GET", "POST", "OPTIONS"] {
        let r = call(
            method,
            &format!("{}/api/status", h.base),
            &[("Origin", "http://x.example")],
            None,
        );
        assert_eq!(r.status, 403, "{method}");
        assert!(r.json()["error"]
            .as_str()
            .unwrap()
            .contains("http://x.example"));
        assert_eq!(r.header("access-control-allow-origin"), None, "{method}");
    }
    // The page knows which origins it may send the token to.
    let r = call("GET", &format!("{}/api/origins", h.base), &[], None);
    assert_eq!(r.json()["allowed_origins"], serde_json::json!([DASHBOARD]));
    assert!(h.control.calls.lock().unwrap().is_empty());
}

#[test]
fn status_and_metrics_show_what_the_loop_published() {
    let mut h = start(false);
    publish(&mut h, 1.0, 50);
    let r = call("GET", &format!("{}/api/status", h.base), &[], None);
    assert_eq!(r.status, 200);
    let s = r.json();
    assert_eq!(s["role"], "master");
    assert_eq!(s["link"]["datagrams_sent"], 149);
    assert_eq!(s["estimator"]["k"], 0.25);
    assert!(s["estimator"]["lambda"].is_null());
    assert!((s["sample"]["t_s"].as_f64().unwrap() - 1.49).abs() < 1e-9);
    for key in teleop_api::status::STATUS_SECTIONS {
        assert!(!s[key].is_null(), "{key} missing: {s}");
    }
    let mut keys: Vec<&str> = s.as_object().unwrap().keys().map(String::as_str).collect();
    let mut want = teleop_api::status::STATUS_SECTIONS.to_vec();
    want.extend(["role", "passivity"]);
    keys.sort_unstable();
    want.sort_unstable();
    assert_eq!(keys, want, "the status document has exactly these sections");

    let r = call("GET", &format!("{}/metrics", h.base), &[], None);
    assert_eq!(r.status, 200);
    assert!(r
        .header("content-type")
        .unwrap()
        .starts_with("text/plain; version=0.0.4"));
    let samples = check_exposition(&r.body).unwrap_or_else(|e| panic!("{e}\n{}", r.body));
    // The master's families, and none that is the slave's alone; every sample says its role.
    for family in METRIC_FAMILIES {
        let present = samples
            .iter()
            .any(|s| s.name == family.name || s.name.starts_with(&format!("{}_", family.name)));
        assert_eq!(present, family.master, "{}:\n{}", family.name, r.body);
    }
    assert!(samples
        .iter()
        .all(|s| s.labels.first() == Some(&("role".to_owned(), "master".to_owned()))));
    let get = |name: &str| samples.iter().find(|s| s.name == name).unwrap().value;
    assert_eq!(get("teleop_datagrams_sent_total"), 149.0);
    assert_eq!(get("teleop_estimate_stiffness"), 0.25);
    assert_eq!(get("teleop_build_info"), 1.0);
    // 50 ticks = 49 periods of 10 ms, all within the 0.02 s bound.
    assert_eq!(get("teleop_loop_period_seconds_count"), 49.0);
    let within_20ms = samples
        .iter()
        .find(|s| {
            s.name == "teleop_loop_period_seconds_bucket"
                && s.labels.iter().any(|(k, v)| k == "le" && v == "0.02")
        })
        .unwrap();
    assert_eq!(within_20ms.value, 49.0);
    let hc = samples
        .iter()
        .find(|s| s.name == "teleop_mode" && s.labels.iter().any(|(_, v)| v == "hc"))
        .unwrap();
    assert_eq!(hc.value, 1.0);
}

#[test]
fn the_openapi_document_lists_every_route_of_the_router() {
    use utoipa::OpenApi;
    let routes = station::routes();
    let doc = station::ApiDoc::openapi();
    let missing = teleop_api::mismatches(&doc, routes.routes());
    assert!(missing.is_empty(), "{missing:#?}");
    // And the served document is that one.
    let h = start(false);
    let r = call("GET", &format!("{}/api/openapi.json", h.base), &[], None);
    assert_eq!(r.status, 200);
    let served = r.json();
    let paths = served["paths"].as_object().unwrap();
    for route in routes.routes() {
        let p = &paths[&route.openapi_path()];
        assert!(
            p.get(route.method.as_str().to_ascii_lowercase()).is_some(),
            "{} {} not in the served document",
            route.method,
            route.path
        );
    }
    assert_eq!(
        paths.len(),
        routes
            .routes()
            .iter()
            .map(|r| r.path)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    );
}

#[test]
fn history_windows_are_validated_and_hold_100_hz_samples() {
    let mut h = start(false);
    publish(&mut h, 0.0, 300);
    let r = call(
        "GET",
        &format!("{}/api/history?seconds=1", h.base),
        &[],
        None,
    );
    assert_eq!(r.status, 200, "{}", r.body);
    let v = r.json();
    assert_eq!(v["role"], "master");
    assert_eq!(v["period_s"], 0.01);
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 100);
    let t: Vec<f64> = samples.iter().map(|s| s["t_s"].as_f64().unwrap()).collect();
    assert!(t.windows(2).all(|w| w[0] < w[1]), "not oldest first");
    assert!((t[99] - 2.99).abs() < 1e-9);
    let r = call("GET", &format!("{}/api/history", h.base), &[], None);
    assert_eq!(
        r.json()["samples"].as_array().unwrap().len(),
        300,
        "default 10 s"
    );
    for bad in ["0", "61", "abc"] {
        let r = call(
            "GET",
            &format!("{}/api/history?seconds={bad}", h.base),
            &[],
            None,
        );
        assert_eq!(r.status, 400, "{bad}");
        let e = r.json()["error"].as_str().unwrap().to_owned();
        assert!(
            e.contains(&format!("seconds={bad}")) && e.contains("1 to 60"),
            "{e}"
        );
    }
}

#[test]
fn the_live_socket_delivers_snapshots_with_the_new_samples() {
    let mut h = start(false);
    publish(&mut h, 0.0, 10);
    let ws_url = format!("{}/api/live", h.base.replace("http://", "ws://"));
    let (mut socket, _) = tungstenite::connect(ws_url).unwrap();
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = socket.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut frames = 0;
    let mut seen_t = Vec::new();
    let mut next_t0 = 0.1;
    while frames < 5 && Instant::now() < deadline {
        publish(&mut h, next_t0, 5);
        next_t0 += 0.05;
        let msg = socket.read().unwrap();
        let tungstenite::Message::Text(text) = msg else {
            continue;
        };
        let frame: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(frame["type"], "snapshot");
        assert_eq!(frame["status"]["role"], "master");
        for s in frame["samples"].as_array().unwrap() {
            seen_t.push(s["t_s"].as_f64().unwrap());
        }
        frames += 1;
    }
    assert_eq!(frames, 5, "fewer than 5 frames within 20 s");
    assert!(!seen_t.is_empty(), "no samples in the frames");
    assert!(
        seen_t.windows(2).all(|w| w[0] < w[1]),
        "a sample repeated or out of order: {seen_t:?}"
    );
    assert!(
        seen_t.iter().all(|&t| t > 0.095),
        "samples from before the connection: {seen_t:?}"
    );
}

#[test]
fn the_dashboard_is_served_with_its_content_types() {
    let h = start(false);
    let r = call("GET", &format!("{}/", h.base), &[], None);
    assert_eq!(r.status, 200);
    assert!(r.header("content-type").unwrap().starts_with("text/html"));
    assert!(r.body.contains("<html"));
    for (file, ty) in [
        ("app.js", "text/javascript"),
        ("style.css", "text/css"),
        ("vendor/uPlot.iife.min.js", "text/javascript"),
        ("vendor/uPlot.min.css", "text/css"),
    ] {
        let r = call("GET", &format!("{}/dashboard/{file}", h.base), &[], None);
        assert_eq!(r.status, 200, "{file}");
        assert!(r.header("content-type").unwrap().starts_with(ty), "{file}");
    }
    let r = call(
        "GET",
        &format!("{}/dashboard/secret.txt", h.base),
        &[],
        None,
    );
    assert_eq!(r.status, 404);
    assert!(r.json()["error"].as_str().unwrap().contains("secret.txt"));
    let r = call("GET", &format!("{}/nothing/here", h.base), &[], None);
    assert_eq!(r.status, 404);
    assert!(r.json()["error"].as_str().is_some());
}

#[test]
fn every_error_is_json_a_refused_upgrade_and_a_405_included() {
    let h = start(false);
    // GET /api/live without an upgrade: the documented JSON 400, not axum's text.
    let r = call("GET", &format!("{}/api/live", h.base), &[], None);
    assert_eq!(r.status, 400, "{}", r.body);
    assert!(r
        .header("content-type")
        .unwrap()
        .starts_with("application/json"));
    assert!(
        r.json()["error"].as_str().unwrap().contains("WebSocket"),
        "{}",
        r.body
    );
    // An upgrade with a key that is not 16 bytes in base64: 400 JSON too.
    let upgrade = [
        ("Connection", "Upgrade"),
        ("Upgrade", "websocket"),
        ("Sec-WebSocket-Version", "13"),
        ("Sec-WebSocket-Key", "not-a-key"),
    ];
    let r = call("GET", &format!("{}/api/live", h.base), &upgrade, None);
    assert_eq!(r.status, 400, "{}", r.body);
    assert!(r.json()["error"]
        .as_str()
        .unwrap()
        .contains("Sec-WebSocket-Key"));
    // A method the path does not take: 405, JSON, with Allow.
    let r = call("PUT", &format!("{}/api/status", h.base), &[], Some("{}"));
    assert_eq!(r.status, 405, "{}", r.body);
    assert_eq!(r.header("allow"), Some("GET,HEAD"));
    assert!(r.json()["error"]
        .as_str()
        .unwrap()
        .contains("PUT /api/status"));
}

#[test]
fn each_role_serves_its_own_document_with_its_server_and_its_ranges() {
    let h = start(false);
    let r = call("GET", &format!("{}/api/openapi.json", h.base), &[], None);
    let doc = r.json();
    let host = h.base.strip_prefix("http://").unwrap();
    assert_eq!(doc, station::document(Role::Master, 60.0, Some(host)));
    assert_eq!(doc["info"]["title"], "teleop master-station API");
    assert_eq!(doc["servers"][0]["url"], h.base);
    let seconds = &doc["paths"]["/api/history"]["get"]["parameters"][0];
    assert_eq!(seconds["schema"]["minimum"], 1);
    assert_eq!(seconds["schema"]["maximum"], 60.0);
    let mode = &doc["components"]["schemas"]["ModeRequest"]["properties"]["mode"];
    assert_eq!(mode["$ref"], "#/components/schemas/ModeName");
    for op in [
        &doc["paths"]["/api/status"]["get"],
        &doc["paths"]["/api/mode"]["post"],
    ] {
        assert!(op["responses"]["403"].is_object() && op["responses"]["503"].is_object());
    }
    // The slave's: its title, and its mode command as the 409 it answers.
    let slave = station::document(Role::Slave, 30.0, None);
    assert_eq!(slave["info"]["title"], "teleop slave-station API");
    assert_eq!(slave["servers"][0]["url"], "/");
    let codes: Vec<&String> = slave["paths"]["/api/mode"]["post"]["responses"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    assert_eq!(codes, ["400", "401", "403", "409", "503"]);
    assert_eq!(
        slave["paths"]["/api/history"]["get"]["parameters"][0]["schema"]["maximum"],
        30.0
    );
    assert_ne!(slave, station::document(Role::Master, 30.0, None));
}
