//! The dashboard in a real browser: `teleop-lab demo` runs the live stack, Debian's headless
//! Chromium (driven over W3C WebDriver by chromedriver) opens the URL the demo lists in
//! endpoints.json, and the test checks what a user would see and do: snapshots from both
//! stations keep arriving, the charts are drawn with data (pixels of the series' colours on
//! their canvases), the mode button switches the master to kv (requested, then active), the
//! netem controls change the relay's delay, and the e-stop button latches both stations (each
//! card and status naming both latches by origin, the slave waiting for alignment) and reset
//! clears them.
//!
//! Without /usr/bin/chromium or /usr/bin/chromedriver the test fails when `CI` is set (.ci/run
//! installs them) and is skipped with a message otherwise. Every wait has a deadline; the
//! demo is stopped with SIGINT at the end and its children are killed if a failure leaves
//! them behind. No timing is asserted.

use serde_json::{json, Value};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleop_tests::{binary, Process};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
/// Building and starting the stack, with room for a slow machine.
const STARTUP: Duration = Duration::from_secs(120);
/// One step in the browser (a value to appear, a command to take effect).
const STEP: Duration = Duration::from_secs(30);
/// Everything after the page is opened.
const BROWSER_PART: Duration = Duration::from_secs(150);
/// The charts the page draws (the uPlot charts and the force–indentation scatter), each with
/// the colour of a series that must show on its canvas (app.js's `stroke`s).
const CHARTS: [(&str, [u8; 3]); 9] = [
    ("chart-force", RED),
    ("chart-position", RED),
    ("chart-scatter", BLUE),
    ("chart-eest", [0x94, 0x67, 0xbd]),
    ("chart-k", BLUE),
    ("chart-b", BLUE),
    ("chart-n", BLUE),
    ("chart-lambda", BLUE),
    ("chart-rtt", RED),
];
/// `#d62728`, the master's series.
const RED: [u8; 3] = [0xd6, 0x27, 0x28];
/// `#1f77b4`, the slave's series.
const BLUE: [u8; 3] = [0x1f, 0x77, 0xb4];

/// The browser and its driver, or `None` (after saying why) when the test cannot run here.
fn browser_or_skip() -> Option<(PathBuf, PathBuf)> {
    let missing: Vec<&str> = [CHROMIUM, CHROMEDRIVER]
        .into_iter()
        .filter(|p| !Path::new(p).is_file())
        .collect();
    if missing.is_empty() {
        return Some((CHROMIUM.into(), CHROMEDRIVER.into()));
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{} missing: .ci/run must install them (apt-get install -y chromium chromium-driver)",
        missing.join(" and ")
    );
    eprintln!(
        "skipped: install chromium chromium-driver (apt-get install -y chromium chromium-driver); {} missing",
        missing.join(" and ")
    );
    None
}

/// Polls `probe` every 200 ms until it gives a value or `within` (cut at `overall`) runs
/// out; then panics with `what` and the last thing `probe` saw.
fn wait_until<T>(
    what: &str,
    within: Duration,
    overall: Instant,
    mut probe: impl FnMut() -> Result<T, String>,
) -> T {
    let deadline = (Instant::now() + within).min(overall);
    let mut last;
    loop {
        match probe() {
            Ok(v) => return v,
            Err(seen) => last = seen,
        }
        assert!(
            Instant::now() < deadline,
            "timed out waiting for {what}; last seen: {last}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// A blocking HTTP client for loopback, with timeouts.
fn agent() -> ureq::Agent {
    ureq::AgentBuilder::new()
        .timeout_connect(Duration::from_secs(5))
        .timeout(Duration::from_secs(60))
        .build()
}

/// `method url` with an optional JSON body: the status and the parsed body (`Null` if it is
/// not JSON); a transport failure is an `Err` naming the URL.
fn http(
    agent: &ureq::Agent,
    method: &str,
    url: &str,
    body: Option<&Value>,
) -> Result<(u16, Value), String> {
    let req = agent.request(method, url);
    let res = match body {
        Some(b) => req
            .set("Content-Type", "application/json")
            .send_string(&b.to_string()),
        None => req.call(),
    };
    let resp = match res {
        Ok(r) => r,
        Err(ureq::Error::Status(_, r)) => r,
        Err(e) => return Err(format!("{method} {url}: {e}")),
    };
    let code = resp.status();
    let text = resp
        .into_string()
        .map_err(|e| format!("{method} {url}: reading the body: {e}"))?;
    Ok((code, serde_json::from_str(&text).unwrap_or(Value::Null)))
}

/// A free loopback port (for chromedriver, which takes a port number, not a listener).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port()
}

/// Kills every process whose command line contains `marker` (a unique temporary path),
/// except this one: what a killed chromedriver may leave of its browser.
fn kill_marked(marker: &str) {
    let me = std::process::id().to_string();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return;
    };
    for entry in dir.flatten() {
        let pid = entry.file_name().to_string_lossy().into_owned();
        if pid == me || !pid.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let cmdline = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        if String::from_utf8_lossy(&cmdline).contains(marker) {
            let _ = Command::new("kill").args(["-KILL", &pid]).status();
        }
    }
}

/// The key under which WebDriver returns an element reference.
const ELEMENT_KEY: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A headless Chromium session through chromedriver (W3C WebDriver over HTTP). Dropping it
/// ends the session, stops the driver and kills any browser process left behind.
struct Browser {
    agent: ureq::Agent,
    driver: Process,
    base: String,
    session: String,
    profile: tempfile::TempDir,
}

impl Browser {
    fn start(chromium: &Path, chromedriver: &Path, overall: Instant) -> Browser {
        let profile = tempfile::Builder::new()
            .prefix("teleop-dashboard-chromium-")
            .tempdir()
            .unwrap();
        let port = free_port();
        let driver = Process::start(
            chromedriver,
            &[&format!("--port={port}"), "--allowed-ips=127.0.0.1"],
            profile.path(),
        );
        let base = format!("http://127.0.0.1:{port}");
        let agent = agent();
        wait_until("chromedriver to be ready", STEP, overall, || {
            match http(&agent, "GET", &format!("{base}/status"), None)? {
                (200, v) if v["value"]["ready"] == true => Ok(()),
                (code, v) => Err(format!("HTTP {code}: {v}")),
            }
        });
        let user_data = format!(
            "--user-data-dir={}",
            profile.path().join("profile").display()
        );
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": chromium.to_str().unwrap(),
                "args": [
                    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
                    "--window-size=1400,2000", user_data,
                ],
            },
        }}});
        let (code, v) = http(&agent, "POST", &format!("{base}/session"), Some(&caps))
            .unwrap_or_else(|e| panic!("cannot start a browser session: {e}"));
        assert_eq!(code, 200, "new session: {v}");
        let session = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session id in {v}"))
            .to_owned();
        Browser {
            agent,
            driver,
            base,
            session,
            profile,
        }
    }

    /// One WebDriver command; its `value`, or a panic with the driver's error.
    fn cmd(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let url = format!("{}/session/{}{path}", self.base, self.session);
        let (code, v) = http(&self.agent, method, &url, body.as_ref())
            .unwrap_or_else(|e| panic!("webdriver: {e}"));
        assert_eq!(code, 200, "webdriver {method} {path}: {v}");
        v["value"].clone()
    }

    fn open(&self, url: &str) {
        self.cmd("POST", "/url", Some(json!({ "url": url })));
    }

    /// Runs `script` (a function body: `return …`) in the page.
    fn eval(&self, script: &str) -> Value {
        self.cmd(
            "POST",
            "/execute/sync",
            Some(json!({ "script": script, "args": [] })),
        )
    }

    fn element(&self, css: &str) -> String {
        let v = self.cmd(
            "POST",
            "/element",
            Some(json!({ "using": "css selector", "value": css })),
        );
        v[ELEMENT_KEY]
            .as_str()
            .unwrap_or_else(|| panic!("no element {css}: {v}"))
            .to_owned()
    }

    fn click(&self, css: &str) {
        let id = self.element(css);
        self.cmd("POST", &format!("/element/{id}/click"), Some(json!({})));
    }

    fn type_into(&self, css: &str, text: &str) {
        let id = self.element(css);
        self.cmd("POST", &format!("/element/{id}/clear"), Some(json!({})));
        self.cmd(
            "POST",
            &format!("/element/{id}/value"),
            Some(json!({ "text": text })),
        );
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let url = format!("{}/session/{}", self.base, self.session);
        let _ = http(&self.agent, "DELETE", &url, None);
        self.driver.kill();
        kill_marked(&self.profile.path().to_string_lossy());
    }
}

/// The running demo. Dropping it kills the demo and the children endpoints.json names.
struct Demo {
    process: Process,
    child_pids: Vec<u64>,
}

impl Drop for Demo {
    fn drop(&mut self) {
        self.process.kill();
        for pid in &self.child_pids {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            if ["slave-station", "master-station", "netem"].contains(&comm.trim()) {
                let _ = Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status();
            }
        }
    }
}

/// Starts `teleop-lab demo` and waits for endpoints.json with the dashboard URL in it.
fn start_demo(dir: &Path) -> (Demo, Value) {
    binary("slave-station", "slave-station");
    binary("master-station", "master-station");
    binary("teleop-netem-relay", "netem");
    let exe = binary("teleop-lab", "teleop-lab");
    let out = dir.join("out");
    let process = Process::start(
        &exe,
        &[
            "demo",
            "--duration-s",
            "600",
            "--delay-ms",
            "20",
            "--out",
            out.to_str().unwrap(),
        ],
        dir,
    );
    let mut demo = Demo {
        process,
        child_pids: Vec::new(),
    };
    let path = out.join("endpoints.json");
    let started = Instant::now() + STARTUP;
    let endpoints = wait_until("endpoints.json", STARTUP, started, || {
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{e}"))?;
        serde_json::from_str::<Value>(&text).map_err(|e| format!("{e}: {text}"))
    });
    demo.child_pids = ["slave", "netem", "master"]
        .iter()
        .filter_map(|w| endpoints[w]["pid"].as_u64())
        .collect();
    for key in [
        "dashboard",
        "master_http",
        "slave_http",
        "netem_http",
        "token",
    ] {
        assert!(
            endpoints[key].as_str().is_some_and(|s| !s.is_empty()),
            "endpoints.json has no {key} (do the children serve HTTP?): {endpoints}\ndemo stderr:\n{}",
            demo.process.stderr().join("\n")
        );
    }
    (demo, endpoints)
}

/// `GET base/api/status`, as JSON (an `Err` with what came back otherwise).
fn status(agent: &ureq::Agent, base: &str) -> Result<Value, String> {
    match http(agent, "GET", &format!("{base}/api/status"), None)? {
        (200, v) => Ok(v),
        (code, v) => Err(format!("HTTP {code}: {v}")),
    }
}

/// The number in `document.body.dataset.NAME`.
fn dataset_count(browser: &Browser, name: &str) -> u64 {
    let v = browser.eval(&format!("return document.body.dataset.{name} || '0';"));
    v.as_str()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("dataset.{name} = {v} is not a count"))
}

/// For each `[chart id, [r, g, b]]`: whether the page says it drew data, the canvas's
/// painted pixels and those near the colour (what a drawn series leaves; axes and grid are
/// grey).
const CANVAS_PROBE: &str = r#"
const out = {};
for (const [id, c] of arguments[0]) {
  const el = document.getElementById(id);
  const canvas = el && el.querySelector('canvas');
  if (!canvas || !canvas.width || !canvas.height) { out[id] = null; continue; }
  const d = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
  let painted = 0, coloured = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] > 0) painted++;
    if (d[i + 3] > 128 && Math.abs(d[i] - c[0]) < 40 && Math.abs(d[i + 1] - c[1]) < 40 &&
        Math.abs(d[i + 2] - c[2]) < 40) coloured++;
  }
  out[id] = { drawn: el.dataset.drawn === '1', painted, coloured };
}
return out;
"#;

#[test]
fn the_dashboard_shows_both_stations_live_and_its_buttons_reach_them() {
    let Some((chromium, chromedriver)) = browser_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let (mut demo, e) = start_demo(dir.path());
    println!(
        "the demo's stack was up after {:.1?} (builds included)",
        t0.elapsed()
    );
    let t1 = Instant::now();
    let url = e["dashboard"].as_str().unwrap();
    let master = e["master_http"].as_str().unwrap();
    let slave = e["slave_http"].as_str().unwrap();
    let netem = e["netem_http"].as_str().unwrap();
    assert!(
        url.starts_with(master) && url.contains(slave) && url.contains("#token="),
        "{url}"
    );
    let api = agent();
    let overall = Instant::now() + BROWSER_PART;
    let browser = Browser::start(&chromium, &chromedriver, overall);
    browser.open(url);

    // Snapshots keep arriving, from both stations.
    let first = wait_until(
        "the first snapshots",
        STEP,
        overall,
        || match dataset_count(&browser, "snapshots") {
            n if n >= 10 => Ok(n),
            n => Err(format!("{n} snapshots")),
        },
    );
    let later = wait_until("more snapshots", STEP, overall, || {
        match dataset_count(&browser, "snapshots") {
            n if n > first + 10 => Ok(n),
            n => Err(format!("{n} snapshots, {first} before")),
        }
    });
    let cards = wait_until("both station cards live", STEP, overall, || {
        let cards = browser.eval(
            "return Array.from(document.querySelectorAll('.station')).map(c => \
             ({role: c.dataset.role, state: c.dataset.state, snapshots: +c.dataset.snapshots}));",
        );
        let live = |role: &str| {
            cards.as_array().into_iter().flatten().any(|c| {
                c["role"] == role && c["state"] == "open" && c["snapshots"].as_u64() > Some(0)
            })
        };
        if live("master") && live("slave") {
            Ok(cards)
        } else {
            Err(cards.to_string())
        }
    });
    println!("snapshots: {first}, then {later}; cards: {cards}");

    // Every chart drawn with data: the page says so and its canvas has the series' colour.
    let charts: Vec<Value> = CHARTS.iter().map(|(id, rgb)| json!([id, rgb])).collect();
    let probe = wait_until("every chart drawn with data", STEP, overall, || {
        let p = browser.cmd(
            "POST",
            "/execute/sync",
            Some(json!({ "script": CANVAS_PROBE, "args": [charts] })),
        );
        let missing: Vec<&str> = CHARTS
            .iter()
            .map(|(id, _)| *id)
            .filter(|id| {
                let c = &p[*id];
                !(c["drawn"] == true && c["coloured"].as_u64() > Some(20))
            })
            .collect();
        if missing.is_empty() {
            Ok(p)
        } else {
            Err(format!("not drawn: {missing:?} in {p}"))
        }
    });
    let drawn = dataset_count(&browser, "charts");
    assert_eq!(drawn, CHARTS.len() as u64, "dataset.charts; {probe}");
    println!("charts: {probe}");

    // The mode button reaches the master: kv requested, then active, and the page shows it.
    let before = status(&api, master).unwrap();
    assert_ne!(
        before["mode"]["active"], "kv",
        "the demo starts in hc: {before}"
    );
    browser.click("#mode-kv");
    wait_until("the master to report kv requested", STEP, overall, || {
        let s = status(&api, master)?;
        if s["mode"]["requested"] == "kv" {
            Ok(())
        } else {
            Err(s["mode"].to_string())
        }
    });
    wait_until("the master to report kv active", STEP, overall, || {
        let s = status(&api, master)?;
        if s["mode"]["active"] == "kv" {
            Ok(())
        } else {
            Err(s["mode"].to_string())
        }
    });
    wait_until("the kv button shown active", STEP, overall, || {
        let cls = browser.eval("return document.getElementById('mode-kv').className;");
        if cls
            .as_str()
            .is_some_and(|c| c.split(' ').any(|w| w == "active"))
        {
            Ok(())
        } else {
            Err(cls.to_string())
        }
    });

    // The netem controls change the relay: 35 ms down, loss untouched.
    let imp = http(&api, "GET", &format!("{netem}/api/netem"), None).unwrap();
    assert_eq!(imp.0, 200, "{imp:?}");
    assert_ne!(imp.1["down"]["delay_ms"].as_f64(), Some(35.0), "{imp:?}");
    wait_until("the netem form filled", STEP, overall, || {
        let v = browser.eval("return document.querySelector('[name=\"down.delay_ms\"]').value;");
        if v.as_str().is_some_and(|s| !s.is_empty()) {
            Ok(())
        } else {
            Err(v.to_string())
        }
    });
    browser.type_into("[name=\"down.delay_ms\"]", "35");
    browser.click("#netem-apply");
    wait_until(
        "the relay's down delay at 35 ms",
        STEP,
        overall,
        || match http(&api, "GET", &format!("{netem}/api/netem"), None)? {
            (200, v) if v["down"]["delay_ms"].as_f64() == Some(35.0) => Ok(v),
            (code, v) => Err(format!("HTTP {code}: {v}")),
        },
    );
    let after = http(&api, "GET", &format!("{netem}/api/netem"), None).unwrap();
    assert_eq!(after.1["down"]["loss"], imp.1["down"]["loss"], "{after:?}");
    assert_eq!(
        after.1["up"]["delay_ms"], imp.1["up"]["delay_ms"],
        "{after:?}"
    );

    // E-stop latches both stations (and the page says so); reset clears both.
    browser.click("#estop");
    for base in [master, slave] {
        wait_until(
            &format!("{base} to latch the e-stop"),
            STEP,
            overall,
            || {
                let s = status(&api, base)?;
                if s["safety"]["estop_latched"] == true {
                    Ok(())
                } else {
                    Err(s["safety"].to_string())
                }
            },
        );
    }
    wait_until("the e-stop banner", STEP, overall, || {
        let v = browser.eval(
            "const b = document.getElementById('safety-banner'); return b.hidden ? '' : b.textContent;",
        );
        let text = v.as_str().unwrap_or_default();
        if text.contains("master") && text.contains("slave") {
            Ok(())
        } else {
            Err(v.to_string())
        }
    });
    // The button latched both stations' own e-stops: each status names both latches by
    // origin, each card says so, and the slave (holding) waits for alignment.
    for base in [master, slave] {
        wait_until(
            &format!("{base} to name both latches"),
            STEP,
            overall,
            || {
                let s = status(&api, base)?;
                let origins: Vec<&str> = s["safety"]["estop_latches"]
                    .as_array()
                    .map(|a| a.iter().filter_map(|l| l["origin"].as_str()).collect())
                    .unwrap_or_default();
                if origins == ["master", "slave"] {
                    Ok(())
                } else {
                    Err(s["safety"].to_string())
                }
            },
        );
    }
    for role in ["master", "slave"] {
        wait_until(
            &format!("the {role} card to show both latches and the alignment"),
            STEP,
            overall,
            || {
                let field = |name: &str| {
                    browser
                        .eval(&format!(
                            "const e = document.querySelector('article.station[data-role=\"{role}\"] [data-field=\"{name}\"]'); return e ? e.textContent : '';"
                        ))
                        .as_str()
                        .unwrap_or_default()
                        .to_string()
                };
                let (safety, engagement) = (field("safety"), field("engagement"));
                if safety.contains("LATCHED by master (operator), slave (operator)")
                    && engagement.starts_with("waiting for alignment")
                {
                    Ok(())
                } else {
                    Err(format!("{safety} | {engagement}"))
                }
            },
        );
    }
    let shown = browser.eval(
        "const b = document.getElementById('alignment-banner'); return b.hidden ? '' : b.textContent;",
    );
    assert!(
        shown
            .as_str()
            .unwrap_or_default()
            .contains("waiting for alignment"),
        "{shown}"
    );
    browser.click("#estop-reset");
    for base in [master, slave] {
        wait_until(
            &format!("{base} to clear the e-stop"),
            STEP,
            overall,
            || {
                let s = status(&api, base)?;
                if s["safety"]["estop_latched"] == false {
                    Ok(())
                } else {
                    Err(s["safety"].to_string())
                }
            },
        );
    }

    // Nothing went wrong on the way: no error shown on the page.
    let shown = browser.eval(
        "return Array.from(document.querySelectorAll('#errors li')).map(li => li.textContent);",
    );
    assert_eq!(
        shown.as_array().map(Vec::len),
        Some(0),
        "errors on the page: {shown}"
    );
    drop(browser);
    println!("the browser part took {:.1?}", t1.elapsed());

    // The demo stops cleanly on SIGINT.
    let sent = Command::new("kill")
        .args(["-INT", &demo.process.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let exit = demo.process.wait(STARTUP);
    assert!(
        exit.success(),
        "demo exited with {exit}:\n{}",
        demo.process.stderr().join("\n")
    );
}

/// A server that lets any page call it (CORS `*`, the `authorization` header allowed) and
/// records the method, path and headers of every request: what a crafted `?slave=` or
/// `?netem=` link would point the dashboard at to collect the token.
struct Collector {
    addr: std::net::SocketAddr,
    seen: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Collector {
    fn start() -> Collector {
        use std::io::{BufRead, BufReader, Read, Write};
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let log = std::sync::Arc::clone(&seen);
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let log = std::sync::Arc::clone(&log);
                std::thread::spawn(move || {
                    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
                    let mut reader = BufReader::new(&stream);
                    let mut head = String::new();
                    let mut length = 0usize;
                    loop {
                        let mut line = String::new();
                        if reader.read_line(&mut line).unwrap_or(0) == 0 || line == "\r\n" {
                            break;
                        }
                        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                            length = v.trim().parse().unwrap_or(0);
                        }
                        head.push_str(&line);
                    }
                    let mut body = vec![0u8; length];
                    let _ = reader.read_exact(&mut body);
                    log.lock().unwrap().push(head);
                    let _ = (&stream).write_all(
                        b"HTTP/1.1 200 OK\r\nAccess-Control-Allow-Origin: *\r\n\
                          Access-Control-Allow-Methods: GET, POST, PUT, OPTIONS\r\n\
                          Access-Control-Allow-Headers: authorization, content-type\r\n\
                          Content-Type: application/json\r\nContent-Length: 2\r\n\
                          Connection: close\r\n\r\n{}",
                    );
                });
            }
        });
        Collector { addr, seen }
    }

    fn requests(&self) -> Vec<String> {
        self.seen.lock().unwrap().clone()
    }
}

/// The texts of the page's error list.
fn page_errors(browser: &Browser) -> Vec<String> {
    let v = browser.eval(
        "return Array.from(document.querySelectorAll('#errors li')).map(li => li.textContent);",
    );
    v.as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| e.as_str().map(str::to_owned))
        .collect()
}

#[test]
fn the_dashboard_sends_the_token_to_no_origin_its_station_does_not_allow() {
    let Some((chromium, chromedriver)) = browser_or_skip() else {
        return;
    };
    const TOKEN: &str = "dashboard-token-that-must-not-leave-0042";
    let dir = tempfile::tempdir().unwrap();
    teleop_link::keygen(&dir.path().join("certs")).unwrap();
    std::fs::write(dir.path().join("api-token"), TOKEN).unwrap();
    let collector = Collector::start();
    // A master on its own (no slave answers at port 9): its page and its API are what count.
    let master = teleop_tests::start_master(
        dir.path(),
        "127.0.0.1:9",
        &[
            "--http",
            "127.0.0.1:0",
            "--api-token-file",
            "api-token",
            "--duration-s",
            "240",
        ],
    );
    let master_http = teleop_tests::http_addr(&master, STARTUP);
    let base = format!("http://{master_http}");
    let elsewhere = format!("http://{}", collector.addr);
    let url = format!("{base}/?slave={elsewhere}&netem={elsewhere}#token={TOKEN}");
    let api = agent();
    let overall = Instant::now() + BROWSER_PART;
    let browser = Browser::start(&chromium, &chromedriver, overall);
    browser.open(&url);
    wait_until(
        "the master's snapshots",
        STEP,
        overall,
        || match dataset_count(&browser, "snapshots") {
            n if n >= 5 => Ok(n),
            n => Err(format!("{n} snapshots")),
        },
    );

    // The e-stop reaches the master (same origin, with the token) …
    browser.click("#estop");
    wait_until("the master to latch the e-stop", STEP, overall, || {
        let s = status(&api, &base)?;
        if s["safety"]["estop_latched"] == true {
            Ok(())
        } else {
            Err(s["safety"].to_string())
        }
    });
    // The page has dealt with every station: its summary line names the outcomes.
    wait_until("the e-stop's outcome on the page", STEP, overall, || {
        let v = browser.eval("return document.getElementById('action-state').textContent;");
        match v.as_str() {
            Some(t) if t.starts_with("e-stop:") => Ok(()),
            _ => Err(v.to_string()),
        }
    });
    // The netem form's PUT, to the same other origin: applied, or refused on the page.
    browser.type_into("[name=\"down.delay_ms\"]", "35");
    browser.click("#netem-apply");
    wait_until(
        "the netem change's outcome on the page",
        STEP,
        overall,
        || {
            let applied =
                browser.eval("return document.getElementById('netem-state').textContent;");
            let refused = page_errors(&browser)
                .iter()
                .any(|e| e.contains("netem: PUT"));
            if refused || applied.as_str().is_some_and(|t| !t.is_empty()) {
                Ok(())
            } else {
                Err(applied.to_string())
            }
        },
    );
    // Nothing with the token, and no command at all, reached the other origin.
    let requests = collector.requests();
    println!(
        "{} requests reached {elsewhere}: {:?}",
        requests.len(),
        requests
            .iter()
            .map(|r| r.lines().next().unwrap_or_default())
            .collect::<Vec<_>>()
    );
    let leaked: Vec<&String> = requests.iter().filter(|r| r.contains(TOKEN)).collect();
    assert!(
        leaked.is_empty(),
        "the token went to {elsewhere}: {leaked:#?}"
    );
    for r in &requests {
        let method = r.split_whitespace().next().unwrap_or_default();
        assert!(
            method == "GET",
            "a command went to {elsewhere}: {}",
            r.lines().next().unwrap_or_default()
        );
    }
    // And the page says why.
    let shown = page_errors(&browser);
    let refused = |what: &str| {
        shown
            .iter()
            .any(|e| e.contains(what) && e.contains(&elsewhere) && e.contains("not sent"))
    };
    assert!(refused("POST") && refused("PUT"), "{shown:?}");
    println!("the page says: {shown:?}");
    drop(browser);
    drop(master);
}
