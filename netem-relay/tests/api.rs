//! The relay's HTTP API against a real relay and server on 127.0.0.1:0: reading and changing
//! the impairment live (and the change reaching the packets), the token, bad values, the
//! counters, `/metrics`, CORS and the OpenAPI document.
//!
//! Delays are compared against the configured values with a generous tolerance (the median of
//! a bounded number of packets; a packet is never early, so the lower bounds are firm); no
//! wall-clock performance is asserted. Every loop is bounded in count and time.

use std::net::{SocketAddr, UdpSocket};
use std::thread;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use teleop_api::{ApiToken, ThreadServer, TokenSource};
use teleop_netem::{LinkConfig, PathConfig};
use teleop_netem_relay::http::{self, NetemApi};
use teleop_netem_relay::{ClientPolicy, Relay, RelayConfig, RelayHandle};

const TOKEN: &str = "test-token-0123456789abcdef";
/// Longest any test waits for a condition.
const PATIENCE: Duration = Duration::from_secs(5);
/// The origin of the page the rig's API allows (the master's dashboard).
const DASHBOARD: &str = "http://127.0.0.1:7080";

/// A client socket, the relay, a server socket, and the relay's API.
struct Rig {
    relay: RelayHandle,
    http: ThreadServer,
    client: UdpSocket,
    server: UdpSocket,
    /// Send times in the payloads count from here.
    epoch: Instant,
}

impl Rig {
    fn start(path: PathConfig) -> Self {
        let server = UdpSocket::bind("127.0.0.1:0").unwrap();
        server
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        let relay = Relay::start(RelayConfig {
            listen: "127.0.0.1:0".parse().unwrap(),
            forward: server.local_addr().unwrap(),
            client: ClientPolicy::FirstSender,
            path,
            seed: 5,
        })
        .unwrap();
        let token = ApiToken::new(TOKEN, TokenSource::Env).unwrap();
        let options = teleop_api::ServeOptions {
            access: teleop_api::AccessRules {
                allowed_origins: vec![DASHBOARD.parse().unwrap()],
                ..Default::default()
            },
            ..Default::default()
        };
        let http = http::serve_with(
            "127.0.0.1:0".parse().unwrap(),
            NetemApi::new(relay.control(), token),
            &options,
        )
        .unwrap();
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client.connect(relay.local_addr()).unwrap();
        client
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        Self {
            relay,
            http,
            client,
            server,
            epoch: Instant::now(),
        }
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.http.addr)
    }

    /// `(status, body)` of a request from the dashboard's origin; `token` goes in
    /// `Authorization: Bearer`.
    fn call(&self, method: &str, path: &str, token: Option<&str>, body: Option<&str>) -> Reply {
        let mut req = ureq::request(method, &self.url(path))
            .timeout(PATIENCE)
            .set("Origin", DASHBOARD);
        if let Some(token) = token {
            req = req.set("Authorization", &format!("Bearer {token}"));
        }
        let result = match body {
            Some(body) => req
                .set("Content-Type", "application/json")
                .send_string(body),
            None => req.call(),
        };
        let response = match result {
            Ok(response) => response,
            Err(ureq::Error::Status(_, response)) => response,
            Err(err) => panic!("{method} {path}: {err}"),
        };
        let status = response.status();
        let cors = response
            .header("access-control-allow-origin")
            .map(str::to_owned);
        let content_type = response.header("content-type").map(str::to_owned);
        let body = response.into_string().unwrap();
        Reply {
            status,
            body,
            cors,
            content_type,
        }
    }

    fn get_json(&self, path: &str) -> Value {
        let reply = self.call("GET", path, None, None);
        assert_eq!(reply.status, 200, "GET {path}: {}", reply.body);
        reply.json()
    }

    fn put_netem(&self, body: &str) -> Reply {
        self.call("PUT", "/api/netem", Some(TOKEN), Some(body))
    }

    fn now_us(&self) -> u64 {
        self.epoch.elapsed().as_micros() as u64
    }

    /// One-way delays of `n` packets sent client → server, 5 ms apart, in ms.
    fn down_delays_ms(&self, n: u32) -> Vec<f64> {
        let mut delays = Vec::new();
        for i in 0..n {
            self.client
                .send(&stamped(u64::from(i), self.now_us()))
                .unwrap();
            thread::sleep(Duration::from_millis(5));
            self.drain_server(&mut delays);
        }
        let deadline = Instant::now() + PATIENCE;
        while delays.len() < n as usize && Instant::now() < deadline {
            self.drain_server(&mut delays);
        }
        assert_eq!(delays.len(), n as usize, "packets lost on an unlossy path");
        delays
    }

    /// Whatever the server has received, as one-way delays in ms.
    fn drain_server(&self, delays: &mut Vec<f64>) {
        let mut buf = [0u8; 64];
        while let Ok(n) = self.server.recv(&mut buf) {
            let now = self.now_us();
            let (_, sent) = unstamp(&buf[..n]);
            delays.push((now - sent) as f64 / 1000.0);
        }
    }

    /// Datagrams the client receives within `wait`.
    fn client_receives(&self, wait: Duration) -> usize {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 64];
        let mut n = 0;
        while Instant::now() < deadline {
            if self.client.recv(&mut buf).is_ok() {
                n += 1;
            }
        }
        n
    }

    /// Datagrams the server receives within `wait`.
    fn server_receives(&self, wait: Duration) -> usize {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 64];
        let mut n = 0;
        while Instant::now() < deadline {
            if self.server.recv(&mut buf).is_ok() {
                n += 1;
            }
        }
        n
    }
}

struct Reply {
    status: u16,
    body: String,
    cors: Option<String>,
    content_type: Option<String>,
}

impl Reply {
    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|err| panic!("{err}: {}", self.body))
    }

    fn error(&self) -> String {
        self.json()["error"]
            .as_str()
            .unwrap_or_else(|| panic!("no error message in {}", self.body))
            .to_owned()
    }
}

fn stamped(seq: u64, sent_us: u64) -> Vec<u8> {
    let mut p = seq.to_le_bytes().to_vec();
    p.extend_from_slice(&sent_us.to_le_bytes());
    p
}

fn unstamp(p: &[u8]) -> (u64, u64) {
    (
        u64::from_le_bytes(p[..8].try_into().unwrap()),
        u64::from_le_bytes(p[8..16].try_into().unwrap()),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Poll `cond` until it holds; panics with `what` after [`PATIENCE`].
fn wait_for(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + PATIENCE;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn get_round_trips_through_put_unchanged() {
    let rig = Rig::start(PathConfig {
        down: LinkConfig {
            jitter_ms: 1.5,
            loss: teleop_netem::Loss::random(0.01),
            rate_kbit: Some(5_000.0),
            ..LinkConfig::with_delay_ms(12.0)
        },
        up: LinkConfig {
            loss: teleop_netem::Loss::GilbertElliott(teleop_netem::GilbertElliott::simple(
                0.02, 0.3,
            )),
            ..LinkConfig::with_delay_ms(7.0)
        },
    });
    let before = rig.get_json("/api/netem");
    assert_eq!(before["down"]["delay_ms"], 12.0);
    assert_eq!(before["down"]["loss"], 0.01);
    assert_eq!(before["up"]["gemodel"]["r"], 0.3);
    let config_before = rig.relay.config();

    let reply = rig.put_netem(&before.to_string());
    assert_eq!(reply.status, 200, "{}", reply.body);
    assert_eq!(reply.json(), before);
    assert_eq!(rig.get_json("/api/netem"), before);
    assert_eq!(rig.relay.config(), config_before);
    // Nothing changed, so nothing was re-applied.
    let stats = rig.get_json("/api/netem/stats");
    assert_eq!(stats["down"]["config_changes"], 0);
    assert_eq!(stats["up"]["config_changes"], 0);

    // The status carries the same impairment and the addresses.
    let status = rig.get_json("/api/status");
    assert_eq!(status["role"], "netem");
    assert_eq!(status["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(status["down"], before["down"]);
    assert_eq!(status["up"], before["up"]);
    assert_eq!(status["listen"], rig.relay.local_addr().to_string());
    assert_eq!(
        status["forward"],
        rig.server.local_addr().unwrap().to_string()
    );
    assert!(status["uptime_s"].as_f64().unwrap() >= 0.0);
}

#[test]
fn put_needs_the_token_and_refuses_bad_values_naming_them() {
    let rig = Rig::start(PathConfig::default());
    let body = r#"{"down":{"delay_ms":80}}"#;
    for token in [None, Some("wrong-token"), Some("")] {
        let reply = rig.call("PUT", "/api/netem", token, Some(body));
        assert_eq!(reply.status, 401, "{token:?}: {}", reply.body);
        let error = reply.error();
        assert!(!error.contains(TOKEN), "{error}");
    }

    let reply = rig.put_netem(r#"{"down":{"loss":1.5}}"#);
    assert_eq!(reply.status, 400, "{}", reply.body);
    let error = reply.error();
    assert!(error.contains("loss"), "{error}");
    assert!(error.contains("1.5"), "{error}");
    assert!(error.contains("[0, 1]"), "{error}");

    for (bad, needle) in [
        (r#"{"up":{"delay_ms":-1}}"#, "up.delay_ms"),
        // Issue 11: a rate that wedged the queue, and its kin; a delay beyond a minute.
        (r#"{"down":{"rate_kbit":1e-300}}"#, "[1, 100000000] kbit/s"),
        (r#"{"down":{"rate_kbit":0}}"#, "down.rate_kbit"),
        (r#"{"up":{"rate_kbit":-2}}"#, "up.rate_kbit"),
        (r#"{"up":{"rate_kbit":NaN}}"#, "not JSON"),
        (r#"{"down":{"delay_ms":60001}}"#, "[0, 60000] ms"),
        (r#"{"down":{"queue_limit":100001}}"#, "down.queue_limit"),
        (r#"{"down":{"bogus":1}}"#, "bogus"),
        (r#"{"down":{"delay_ms":"80"}}"#, "down.delay_ms"),
        ("{", "not JSON"),
    ] {
        let reply = rig.put_netem(bad);
        assert_eq!(reply.status, 400, "{bad}: {}", reply.body);
        assert!(reply.error().contains(needle), "{bad}: {}", reply.body);
    }
    // None of it changed anything.
    assert_eq!(rig.relay.config(), PathConfig::default());
    assert_eq!(
        rig.get_json("/api/netem/stats")["down"]["config_changes"],
        0
    );
}

#[test]
fn a_delay_change_moves_the_one_way_delay_of_later_packets() {
    const OLD_MS: f64 = 20.0;
    const NEW_MS: f64 = 80.0;
    const N: u32 = 15;
    let rig = Rig::start(PathConfig::symmetric(LinkConfig::with_delay_ms(OLD_MS)));

    let before = rig.down_delays_ms(N);
    assert!(before.iter().all(|&d| d >= OLD_MS), "early: {before:?}");
    let median_before = median(before);
    assert!(
        median_before < (OLD_MS + NEW_MS) / 2.0,
        "median {median_before} ms"
    );

    let reply = rig.put_netem(&json!({"down": {"delay_ms": NEW_MS}}).to_string());
    assert_eq!(reply.status, 200, "{}", reply.body);
    let new = reply.json();
    assert_eq!(new["down"]["delay_ms"], NEW_MS);
    assert_eq!(
        new["up"]["delay_ms"], OLD_MS,
        "the up direction was left out"
    );

    let after = rig.down_delays_ms(N);
    assert!(after.iter().all(|&d| d >= NEW_MS), "early: {after:?}");
    let median_after = median(after);
    assert!(
        median_after < NEW_MS + (NEW_MS - OLD_MS),
        "median {median_after} ms for {NEW_MS} ms configured"
    );
    let stats = rig.get_json("/api/netem/stats");
    assert_eq!(stats["down"]["config_changes"], 1);
    assert_eq!(stats["up"]["config_changes"], 0);
    assert_eq!(stats["down"]["sent"], 2 * N);
}

#[test]
fn full_upstream_loss_stops_upstream_while_downstream_continues() {
    const N: u32 = 40;
    let rig = Rig::start(PathConfig::default());
    // The relay learns the client from its first packet; the server learns the relay's side.
    rig.client.send(b"hello").unwrap();
    let mut buf = [0u8; 64];
    let deadline = Instant::now() + PATIENCE;
    let relay_side = loop {
        if let Ok((_, from)) = rig.server.recv_from(&mut buf) {
            break from;
        }
        assert!(Instant::now() < deadline, "the first packet never arrived");
    };
    // Before the change, the server's packets reach the client.
    rig.server.send_to(b"before", relay_side).unwrap();
    assert_eq!(rig.client_receives(Duration::from_millis(200)), 1);
    let stats_before = rig.get_json("/api/netem/stats");

    let reply = rig.put_netem(r#"{"up":{"loss":1.0}}"#);
    assert_eq!(reply.status, 200, "{}", reply.body);
    assert_eq!(reply.json()["up"]["loss"], 1.0);
    assert_eq!(reply.json()["down"]["loss"], 0.0);

    for i in 0..N {
        rig.client.send(&stamped(u64::from(i), 0)).unwrap();
        rig.server
            .send_to(&stamped(u64::from(i), 0), relay_side)
            .unwrap();
        thread::sleep(Duration::from_millis(1));
    }
    wait_for("the relay to take in every packet", || {
        let s = rig.relay.stats();
        s.up.model.received == u64::from(N) + 1 && s.down.model.received == u64::from(N) + 1
    });
    assert_eq!(rig.server_receives(Duration::from_millis(300)), N as usize);
    assert_eq!(rig.client_receives(Duration::from_millis(100)), 0);

    let stats = rig.get_json("/api/netem/stats");
    let count = |s: &Value, dir: &str, key: &str| s[dir][key].as_u64().unwrap();
    let up_dropped =
        count(&stats, "up", "dropped_loss") - count(&stats_before, "up", "dropped_loss");
    assert_eq!(up_dropped, u64::from(N));
    assert_eq!(count(&stats, "up", "sent"), 1);
    assert_eq!(count(&stats, "down", "sent"), u64::from(N) + 1);
    assert_eq!(count(&stats, "down", "dropped_loss"), 0);
    assert!(count(&stats, "down", "received") > count(&stats_before, "down", "received"));
    assert_eq!(
        stats["client"],
        rig.client.local_addr().unwrap().to_string()
    );
}

#[test]
fn stats_and_metrics_count_the_traffic() {
    const N: u32 = 25;
    let rig = Rig::start(PathConfig::default());
    let before = rig.get_json("/api/netem/stats");
    assert_eq!(before["down"]["received"], 0);
    for i in 0..N {
        rig.client.send(&stamped(u64::from(i), 0)).unwrap();
    }
    wait_for("every packet forwarded", || {
        rig.relay.stats().down.sent == u64::from(N)
    });
    let stats = rig.get_json("/api/netem/stats");
    for key in ["received", "sent", "delivered"] {
        assert_eq!(stats["down"][key], N, "{key}: {stats}");
    }
    assert_eq!(stats["down"]["in_queue"], 0);
    assert_eq!(stats["up"]["received"], 0);

    let reply = rig.call("GET", "/metrics", None, None);
    assert_eq!(reply.status, 200);
    assert!(
        reply
            .content_type
            .as_deref()
            .is_some_and(|t| t.starts_with("text/plain")),
        "{:?}",
        reply.content_type
    );
    let samples = teleop_api::check_exposition(&reply.body).unwrap();
    let value = |name: &str, direction: &str| {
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
            .unwrap_or_else(|| panic!("no {name}{{direction=\"{direction}\"}}"))
            .value
    };
    assert_eq!(value("netem_received_total", "down"), f64::from(N));
    assert_eq!(value("netem_sent_total", "down"), f64::from(N));
    assert_eq!(value("netem_received_total", "up"), 0.0);
    assert_eq!(value("netem_dropped_loss_total", "down"), 0.0);
    assert_eq!(value("netem_delay_seconds", "down"), 0.0);
    assert_eq!(value("netem_foreign_dropped_total", "down"), 0.0);

    // A sender that is not the client: dropped, counted in the stats and the metrics.
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    for _ in 0..7 {
        stranger.send_to(&[0], rig.relay.local_addr()).unwrap();
    }
    wait_for("the stranger's datagrams counted", || {
        rig.relay.stats().down.foreign == 7
    });
    assert_eq!(rig.get_json("/api/netem/stats")["down"]["foreign"], 7);
    let text = rig.call("GET", "/metrics", None, None).body;
    let samples = teleop_api::check_exposition(&text).unwrap();
    assert!(samples
        .iter()
        .any(|s| s.name == "netem_foreign_dropped_total"
            && s.labels
                == vec![
                    ("role".to_owned(), "netem".to_owned()),
                    ("direction".to_owned(), "down".to_owned())
                ]
            && s.value == 7.0));
    assert_eq!(rig.relay.stats().down.model.received, u64::from(N));

    // A change shows in the metrics too.
    assert_eq!(rig.put_netem(r#"{"up":{"delay_ms":33}}"#).status, 200);
    let text = rig.call("GET", "/metrics", None, None).body;
    let samples = teleop_api::check_exposition(&text).unwrap();
    assert!(samples.iter().any(|s| s.name == "netem_delay_seconds"
        && s.labels
            == vec![
                ("role".to_owned(), "netem".to_owned()),
                ("direction".to_owned(), "up".to_owned())
            ]
        && (s.value - 0.033).abs() < 1e-12));
}

#[test]
fn the_openapi_document_lists_every_route_and_every_route_answers() {
    let rig = Rig::start(PathConfig::default());
    let routes = http::routes();
    let doc = http::openapi();
    let mismatches = teleop_api::mismatches(&doc, routes.routes());
    assert!(mismatches.is_empty(), "{mismatches:#?}");

    // The served document is that document, completed: its server is the address asked.
    let served = rig.get_json("/api/openapi.json");
    let host = rig.http.addr.to_string();
    assert_eq!(served, http::document(Some(&host)));
    assert_eq!(served["servers"][0]["url"], format!("http://{host}"));
    assert_eq!(served["info"]["title"], "teleop netem relay API");
    let patch = &served["components"]["schemas"]["LinkImpairmentPatch"];
    assert_eq!(patch["properties"]["queue_limit"]["minimum"], 1);
    assert!(
        patch["properties"]["delay_ms"].get("oneOf").is_none(),
        "{patch}"
    );
    assert_eq!(
        served["components"]["schemas"]["PathImpairmentPatch"]["properties"]["down"]["$ref"],
        "#/components/schemas/LinkImpairmentPatch"
    );
    assert!(served["components"]["securitySchemes"]["bearer"].is_object());

    // Every route is there (none answers 404 or 405), and every answer allows the dashboard's
    // origin.
    for route in routes.routes() {
        let method = route.method.as_str();
        let reply = rig.call(
            method,
            route.path,
            None,
            Some("{}").filter(|_| method == "PUT"),
        );
        let expected = if method == "PUT" { 401 } else { 200 };
        assert_eq!(
            reply.status, expected,
            "{method} {}: {}",
            route.path, reply.body
        );
        assert_eq!(
            reply.cors.as_deref(),
            Some(DASHBOARD),
            "{method} {}",
            route.path
        );
    }
    let reply = rig.call("GET", "/api/nothing-here", None, None);
    assert_eq!(reply.status, 404);
    assert!(reply.error().contains("openapi.json"));
}

#[test]
fn cors_preflight_allows_the_dashboards_put() {
    let rig = Rig::start(PathConfig::default());
    let response = ureq::request("OPTIONS", &rig.url("/api/netem"))
        .set("Origin", DASHBOARD)
        .set("Access-Control-Request-Method", "PUT")
        .set(
            "Access-Control-Request-Headers",
            "authorization, content-type",
        )
        .timeout(PATIENCE)
        .call()
        .unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(
        response.header("access-control-allow-origin"),
        Some(DASHBOARD)
    );
    let methods = response
        .header("access-control-allow-methods")
        .unwrap()
        .to_ascii_uppercase();
    assert!(methods.contains("PUT"), "{methods}");
    let headers = response
        .header("access-control-allow-headers")
        .unwrap()
        .to_ascii_lowercase();
    assert!(
        headers.contains("authorization") && headers.contains("content-type"),
        "{headers}"
    );
    // A page of another origin is refused, preflight and PUT alike, without CORS.
    for method in ["OPTIONS", "PUT", "GET"] {
        let r = ureq::request(method, &rig.url("/api/netem"))
            .set("Origin", "http://evil.example")
            .set("Access-Control-Request-Method", "PUT")
            .set("Authorization", &format!("Bearer {TOKEN}"))
            .timeout(PATIENCE)
            .send_string("{\"down\": {\"delay_ms\": 1}}");
        let Err(ureq::Error::Status(403, r)) = r else {
            panic!("{method} from evil.example: {r:?}");
        };
        assert_eq!(r.header("access-control-allow-origin"), None);
        assert!(r.into_string().unwrap().contains("http://evil.example"));
    }
    assert_ne!(rig.get_json("/api/netem")["down"]["delay_ms"], 1.0);
}

#[test]
fn the_api_stops_with_its_server_and_frees_the_port() {
    let rig = Rig::start(PathConfig::default());
    let addr: SocketAddr = rig.http.addr;
    assert_eq!(rig.call("GET", "/api/status", None, None).status, 200);
    let Rig { http, relay, .. } = rig;
    drop(http);
    std::net::TcpListener::bind(addr).expect("the API's port is free again");
    relay.stop().unwrap();
}

#[test]
fn concurrent_changes_to_different_fields_are_all_kept() {
    const ROUNDS: u32 = 20;
    let rig = Rig::start(PathConfig::default());
    thread::scope(|s| {
        let rig = &rig;
        s.spawn(move || {
            for i in 1..=ROUNDS {
                let reply = rig.put_netem(&json!({"down": {"delay_ms": i}}).to_string());
                assert_eq!(reply.status, 200, "{}", reply.body);
            }
        });
        s.spawn(move || {
            for i in 1..=ROUNDS {
                let reply = rig.put_netem(&json!({"up": {"jitter_ms": i}}).to_string());
                assert_eq!(reply.status, 200, "{}", reply.body);
            }
        });
    });
    let config = rig.get_json("/api/netem");
    assert_eq!(config["down"]["delay_ms"], f64::from(ROUNDS));
    assert_eq!(config["up"]["jitter_ms"], f64::from(ROUNDS));
    assert_eq!(config["down"]["jitter_ms"], 0.0);
    assert_eq!(config["up"]["delay_ms"], 0.0);
    let stats = rig.get_json("/api/netem/stats");
    assert_eq!(stats["down"]["config_changes"], ROUNDS);
    assert_eq!(stats["up"]["config_changes"], ROUNDS);
}
