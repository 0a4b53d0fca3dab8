//! The `netem` binary: exit codes, help, relaying, and the final counters on SIGTERM.

use std::io::{BufRead, BufReader, Read};
use std::net::{SocketAddr, UdpSocket};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

const NETEM: &str = env!("CARGO_BIN_EXE_netem");

#[test]
fn bad_option_exits_2_naming_option_and_value() {
    let out = Command::new(NETEM)
        .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
        .args(["--up-loss", "1.5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--up-loss"), "{stderr}");
    assert!(stderr.contains("1.5"), "{stderr}");
}

#[test]
fn help_teaches_with_examples() {
    let out = Command::new(NETEM).arg("--help").output().unwrap();
    assert!(out.status.success());
    // Words only: clap wraps the text to the terminal's width.
    let help = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    for needle in [
        "Examples:",
        "--down-delay-ms",
        "--up-gemodel",
        "SIGTERM",
        "one-way",
        "--http <ADDR|off>",
        "127.0.0.1:7082",
        "PUT /api/netem",
        "GET /api/netem/stats",
        "--api-token-file",
        "TELEOP_API_TOKEN",
        "api token: <token>",
        "packets already held keep their release times",
    ] {
        assert!(help.contains(needle), "--help lacks {needle:?}");
    }
}

#[test]
fn address_in_use_exits_1() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let out = Command::new(NETEM)
        .args(["--listen", &taken.local_addr().unwrap().to_string()])
        .args(["--forward", "127.0.0.1:9", "--http", "127.0.0.1:0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot listen"));
}

/// Kills the child if a test fails half-way.
struct Reaper(Child);

impl Reaper {
    /// Its exit status, polled until `within` passes (then the test fails with `what`).
    fn wait_within(&mut self, within: Duration, what: &str) -> std::process::ExitStatus {
        let deadline = Instant::now() + within;
        loop {
            if let Some(exit) = self.0.try_wait().unwrap() {
                return exit;
            }
            assert!(Instant::now() < deadline, "{what}");
            thread::sleep(Duration::from_millis(10));
        }
    }
}

/// All of a child's piped stdout or stderr.
fn read_all(pipe: Option<impl Read>) -> String {
    let mut text = String::new();
    pipe.expect("piped").read_to_string(&mut text).unwrap();
    text
}

impl Drop for Reaper {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn relays_and_prints_final_counters_on_sigterm() {
    let server = UdpSocket::bind("127.0.0.1:0").unwrap();
    server
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let mut child = Reaper(
        Command::new(NETEM)
            .args(["--listen", "127.0.0.1:0"])
            .args(["--forward", &server.local_addr().unwrap().to_string()])
            .args(["--delay-ms", "5", "--seed", "42", "--stats-every-s", "0.05"])
            // Plain UDP: no QUIC handshake to learn the client from.
            .args(["--http", "off", "--client", "first-sender"])
            .env("RUST_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );

    // The start-up log line names the listen address; the signal handlers are in place by then.
    let (tx, rx) = mpsc::channel();
    let stderr = child.0.stderr.take().unwrap();
    let stderr_reader = thread::spawn(move || {
        let mut lines = Vec::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(addr) = line
                .split_whitespace()
                .find_map(|word| word.strip_prefix("listen="))
            {
                let _ = tx.send(addr.parse::<SocketAddr>().unwrap());
            }
            lines.push(line);
        }
        lines
    });
    let listen = rx
        .recv_timeout(Duration::from_secs(10))
        .expect("start-up line");

    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let sent = Instant::now();
    client.send_to(b"hello", listen).unwrap();
    let mut buf = [0u8; 16];
    let (n, relay_addr) = server.recv_from(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"hello");
    server.send_to(b"world", relay_addr).unwrap();
    let n = client.recv(&mut buf).unwrap();
    assert_eq!(&buf[..n], b"world");
    assert!(sent.elapsed() >= Duration::from_millis(10));
    thread::sleep(Duration::from_millis(120)); // at least one periodic counter line

    let status = Command::new("kill")
        .args(["-TERM", &child.0.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait_within(Duration::from_secs(5), "netem did not exit on SIGTERM");
    assert!(exit.success(), "{exit:?}");

    let stdout = read_all(child.0.stdout.take());
    let stats: serde_json::Value = serde_json::from_str(&stdout).expect("JSON on stdout");
    assert_eq!(stats["seed"], 42);
    assert_eq!(stats["down"]["received"], 1);
    assert_eq!(stats["down"]["sent"], 1);
    assert_eq!(stats["up"]["delivered"], 1);
    assert_eq!(
        stats["client"],
        client.local_addr().unwrap().to_string().as_str()
    );
    let lines = stderr_reader.join().unwrap();
    assert!(
        lines.iter().any(|l| l.starts_with("netem: t=")),
        "no periodic counters in {lines:?}"
    );
}

#[test]
fn a_bad_http_address_exits_2_naming_it() {
    let out = Command::new(NETEM)
        .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
        .args(["--http", "localhost"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--http"), "{stderr}");
    assert!(stderr.contains("localhost"), "{stderr}");
}

#[test]
fn a_taken_http_port_exits_1_naming_the_address() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let out = Command::new(NETEM)
        .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
        .args(["--http", &addr])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&addr), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        !stdout.contains("api token"),
        "a token for a server that never ran: {stdout}"
    );
}

/// A running `netem` whose stdout and stderr lines arrive on channels.
struct Running {
    child: Reaper,
    stdout: mpsc::Receiver<String>,
    stderr: mpsc::Receiver<String>,
    stdout_seen: Vec<String>,
    stderr_seen: Vec<String>,
}

impl Running {
    fn spawn(command: &mut Command) -> Self {
        let mut child = Reaper(
            command
                .env("RUST_LOG", "info")
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        );
        let lines = |pipe: Box<dyn Read + Send>| {
            let (tx, rx) = mpsc::channel();
            thread::spawn(move || {
                for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
            rx
        };
        let stdout = lines(Box::new(child.0.stdout.take().unwrap()));
        let stderr = lines(Box::new(child.0.stderr.take().unwrap()));
        Self {
            child,
            stdout,
            stderr,
            stdout_seen: Vec::new(),
            stderr_seen: Vec::new(),
        }
    }

    /// The first stderr line (from now) that `pick` maps to a value.
    fn stderr_value<T>(&mut self, mut pick: impl FnMut(&str) -> Option<T>) -> T {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .stderr
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("not seen on stderr: {:#?}", self.stderr_seen));
            let value = pick(&line);
            self.stderr_seen.push(line);
            if let Some(value) = value {
                return value;
            }
        }
    }

    /// The next stdout line.
    fn stdout_line(&mut self) -> String {
        let line = self
            .stdout
            .recv_timeout(Duration::from_secs(10))
            .expect("a line on stdout");
        self.stdout_seen.push(line.clone());
        line
    }

    /// SIGTERM, wait for exit 0, and collect what is left of both outputs.
    fn terminate(mut self) -> (Vec<String>, Vec<String>) {
        let status = Command::new("kill")
            .args(["-TERM", &self.child.0.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let deadline = Instant::now() + Duration::from_secs(5);
        let exit = loop {
            if let Some(exit) = self.child.0.try_wait().unwrap() {
                break exit;
            }
            assert!(Instant::now() < deadline, "netem did not exit on SIGTERM");
            thread::sleep(Duration::from_millis(10));
        };
        assert!(exit.success(), "{exit:?}");
        // The pipes close at exit, so these end.
        self.stdout_seen.extend(self.stdout.iter());
        self.stderr_seen.extend(self.stderr.iter());
        (self.stdout_seen, self.stderr_seen)
    }
}

fn http_addr(line: &str) -> Option<SocketAddr> {
    line.split("http api listening on ")
        .nth(1)
        .map(|rest| rest.trim().parse().unwrap())
}

/// `(status, body)` of a PUT /api/netem with `token`.
fn put_netem(http: SocketAddr, token: &str, body: &str) -> (u16, String) {
    let result = ureq::put(&format!("http://{http}/api/netem"))
        .set("Authorization", &format!("Bearer {token}"))
        .timeout(Duration::from_secs(5))
        .send_string(body);
    match result {
        Ok(r) | Err(ureq::Error::Status(_, r)) => (r.status(), r.into_string().unwrap()),
        Err(err) => panic!("PUT /api/netem: {err}"),
    }
}

#[test]
fn http_api_with_a_generated_token_printed_once_and_never_logged() {
    let mut netem = Running::spawn(
        Command::new(NETEM)
            .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
            .args(["--delay-ms", "5", "--http", "127.0.0.1:0"])
            .env_remove("TELEOP_API_TOKEN"),
    );
    let http = netem.stderr_value(http_addr);
    let line = netem.stdout_line();
    let token = line
        .strip_prefix("api token: ")
        .unwrap_or_else(|| panic!("first stdout line {line:?}"))
        .to_owned();
    assert_eq!(token.len(), 32, "{token}");
    assert!(token.bytes().all(|b| b.is_ascii_hexdigit()), "{token}");

    let (status, body) = put_netem(http, &token, r#"{"up": {"delay_ms": 42}}"#);
    assert_eq!(status, 200, "{body}");
    let new: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(new["up"]["delay_ms"], 42.0);
    assert_eq!(new["down"]["delay_ms"], 5.0);
    let (status, _) = put_netem(http, "0123456789abcdef0123456789abcdef", "{}");
    assert_eq!(status, 401);
    // The change is logged (without the token).
    netem.stderr_value(|l| l.contains("netem impairment changed").then_some(()));

    let (stdout, stderr) = netem.terminate();
    let printed = stdout.iter().filter(|l| l.contains(&token)).count();
    assert_eq!(printed, 1, "{stdout:#?}");
    assert!(
        stderr.iter().all(|l| !l.contains(&token)),
        "the token is in a log line: {stderr:#?}"
    );
    // The final counters still follow as JSON.
    let json_start = stdout
        .iter()
        .position(|l| l == "{")
        .expect("final counters");
    let counters: serde_json::Value =
        serde_json::from_str(&stdout[json_start..].join("\n")).unwrap();
    assert!(counters["down"]["received"].is_u64(), "{counters}");
}

#[test]
fn a_token_file_wins_over_the_environment_and_is_not_printed() {
    let dir = std::env::temp_dir().join(format!("netem-token-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("token");
    std::fs::write(&file, "  from-the-file-0123456789\n").unwrap();
    let mut netem = Running::spawn(
        Command::new(NETEM)
            .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
            .args(["--http", "127.0.0.1:0", "--api-token-file"])
            .arg(&file)
            .env("TELEOP_API_TOKEN", "from-the-environment"),
    );
    let http = netem.stderr_value(http_addr);
    let (status, body) = put_netem(http, "from-the-environment", r#"{"down": {"loss": 0.5}}"#);
    assert_eq!(status, 401, "{body}");
    let (status, body) = put_netem(
        http,
        "from-the-file-0123456789",
        r#"{"down": {"loss": 0.5}}"#,
    );
    assert_eq!(status, 200, "{body}");
    let (stdout, stderr) = netem.terminate();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        stdout.iter().all(|l| !l.contains("api token")),
        "a supplied token was printed: {stdout:#?}"
    );
    assert!(stderr.iter().all(|l| !l.contains("from-the-file")));
}

#[test]
fn an_unreadable_token_file_exits_1_naming_it() {
    let missing = std::env::temp_dir().join("netem-no-such-token-file");
    let out = Command::new(NETEM)
        .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
        .args(["--http", "127.0.0.1:0", "--api-token-file"])
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("netem-no-such-token-file"), "{stderr}");
}

#[test]
fn duration_s_stops_the_relay_with_its_counters_and_config_sets_the_impairment() {
    let dir = std::env::temp_dir().join(format!("netem-cli-duration-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("wan.toml");
    std::fs::write(&config, "[down]\ndelay_ms = 7\n[up]\nloss = 0.25\n").unwrap();
    let started = Instant::now();
    let mut child = Reaper(
        Command::new(NETEM)
            .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
            .args(["--http", "off", "--duration-s", "0.5", "--seed", "3"])
            .arg("--config")
            .arg(&config)
            .env("RUST_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Bounded: it ends by itself (no signal is sent), or the test fails after 20 s.
    let exit = child.wait_within(
        Duration::from_secs(20),
        "netem did not stop after --duration-s",
    );
    assert!(exit.success(), "{exit:?}");
    assert!(
        started.elapsed() >= Duration::from_millis(500),
        "stopped early"
    );
    let stdout = read_all(child.0.stdout.take());
    let stats: serde_json::Value = serde_json::from_str(&stdout).expect("the final counters");
    assert_eq!(stats["seed"], 3, "{stats}");
    let stderr = read_all(child.0.stderr.take());
    // The file's impairment is the one the relay started with (its start-up log line).
    assert!(stderr.contains("\"delay_ms\":7.0"), "{stderr}");
    assert!(stderr.contains("0.25"), "{stderr}");
    std::fs::remove_dir_all(&dir).unwrap();

    let out = Command::new(NETEM)
        .args(["--listen", "127.0.0.1:0", "--forward", "127.0.0.1:9"])
        .args(["--duration-s", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration-s"));
}
