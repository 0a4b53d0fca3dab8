//! The server's limits, served for real on 127.0.0.1:0 with small values so that each shows
//! within a second: the header-read timeout (an idle socket and a slowloris are closed), the
//! idle timeout, the connection cap (the longest-idle connection makes room; all busy: 503),
//! the WebSocket cap, `/api/history`'s window cap and per-client rate (429 with
//! `Retry-After`), and the server thread's nice value.
//!
//! Every wait is bounded; what is asserted is that a connection is closed or answered, never
//! how fast beyond a generous deadline.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::time::{Duration, Instant};
use teleop_api::history_limits::HistoryLimits;
use teleop_api::publish::Publisher;
use teleop_api::station::{self, StationControl, StationState};
use teleop_api::status::{Role, Status};
use teleop_api::{ApiError, ApiToken, ServeOptions, TokenSource};
use teleop_wire::Mode;

struct Accept;

impl StationControl for Accept {
    fn request_mode(&self, _: Mode) -> Result<String, ApiError> {
        Ok("queued".into())
    }
    fn estop(&self) -> Result<String, ApiError> {
        Ok("queued".into())
    }
    fn reset(&self) -> Result<String, ApiError> {
        Ok("queued".into())
    }
}

/// A station API with `options` and `history`, served on its own thread (as the stations do);
/// the publisher is kept so that the feed stays live.
struct Served {
    addr: SocketAddr,
    _server: teleop_api::ThreadServer,
    _publisher: Publisher,
}

fn serve(options: ServeOptions, history: HistoryLimits) -> Served {
    serve_named("limits-http", options, history)
}

fn serve_named(name: &str, options: ServeOptions, history: HistoryLimits) -> Served {
    let (mut publisher, feed) =
        Publisher::new(1000.0, Status::initial(Role::Slave, Mode::Hc, 200.0));
    publisher.publish(0, Status::initial(Role::Slave, Mode::Hc, 200.0));
    let mut state = StationState::new(
        feed,
        Arc::new(Accept),
        ApiToken::new("limits-api-test-token-0123456789", TokenSource::Env).unwrap(),
    );
    state.history = Arc::new(history);
    let server = teleop_api::serve_in_thread(
        name,
        "127.0.0.1:0".parse().unwrap(),
        station::router(state),
        &options,
        std::future::pending(),
    )
    .unwrap();
    Served {
        addr: server.addr,
        _server: server,
        _publisher: publisher,
    }
}

fn small(max_connections: usize, max_live_clients: usize) -> ServeOptions {
    ServeOptions {
        max_connections,
        max_live_clients,
        header_read_timeout: Duration::from_millis(300),
        idle_timeout: Duration::from_secs(10),
        ..ServeOptions::default()
    }
}

fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s
}

/// Whether the server closed `s` (EOF or reset) within 5 s of the call, reading and
/// discarding anything it sent first.
fn closed_by_server(s: &mut TcpStream) -> bool {
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut buf = [0u8; 4096];
    while Instant::now() < deadline {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => return true,
            Err(_) => return false, // the read timed out: still open
        }
    }
    false
}

/// The status line and body of one request written on `s` (`Connection: close`).
fn request(s: &mut TcpStream, addr: SocketAddr, head: &str) -> (u16, String, String) {
    write!(s, "{head}Host: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    let code = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no status in {text:?}"));
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    (code, head.to_ascii_lowercase(), body.to_owned())
}

fn get(addr: SocketAddr, path: &str) -> (u16, String, String) {
    request(
        &mut connect(addr),
        addr,
        &format!("GET {path} HTTP/1.1\r\n"),
    )
}

const UPGRADE: &str = "GET /api/live HTTP/1.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
    Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n";

/// A WebSocket upgrade on a new connection: the connection and the status of the answer.
fn upgrade(addr: SocketAddr) -> (TcpStream, u16) {
    let mut s = connect(addr);
    write!(s, "{UPGRADE}Host: {addr}\r\n\r\n").unwrap();
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") && s.read(&mut byte).unwrap() == 1 {
        head.push(byte[0]);
    }
    let text = String::from_utf8_lossy(&head).into_owned();
    let code = text.split_whitespace().nth(1).unwrap().parse().unwrap();
    (s, code)
}

#[test]
fn an_idle_socket_and_a_slowloris_are_closed_at_the_header_read_timeout() {
    let srv = serve(small(16, 2), HistoryLimits::default());
    let mut idle = connect(srv.addr);
    assert!(
        closed_by_server(&mut idle),
        "an idle connection stayed open"
    );
    // One byte of a request head every 100 ms: activity, but the head never completes.
    let mut slow = connect(srv.addr);
    let head = b"GET /api/status HTTP/1.1\r\nX-Padding: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n";
    let t0 = Instant::now();
    let mut refused = false;
    for b in head {
        if slow.write_all(&[*b]).is_err() {
            refused = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let closed = refused || closed_by_server(&mut slow);
    assert!(
        closed,
        "a slowloris kept its connection for {:?}",
        t0.elapsed()
    );
    // A kept-alive connection gets the same time for its next request, then is closed.
    let mut kept = connect(srv.addr);
    write!(
        kept,
        "GET /api/status HTTP/1.1\r\nHost: {}\r\n\r\n",
        srv.addr
    )
    .unwrap();
    let mut first = [0u8; 12];
    kept.read_exact(&mut first).unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    assert!(
        closed_by_server(&mut kept),
        "a kept-alive idle connection stayed open"
    );
}

#[test]
fn a_connection_that_moves_no_byte_is_closed_at_the_idle_timeout() {
    let options = ServeOptions {
        header_read_timeout: Duration::from_secs(60),
        idle_timeout: Duration::from_secs(1),
        ..small(16, 2)
    };
    let srv = serve(options, HistoryLimits::default());
    let mut s = connect(srv.addr);
    s.write_all(b"GET /api/sta").unwrap();
    assert!(closed_by_server(&mut s), "a stalled connection stayed open");
}

#[test]
fn at_the_cap_the_longest_idle_connection_makes_room_and_when_all_are_busy_the_answer_is_503() {
    let options = ServeOptions {
        header_read_timeout: Duration::from_secs(60),
        ..small(4, 2)
    };
    let srv = serve(options, HistoryLimits::default());
    let mut idle: Vec<TcpStream> = (0..12)
        .map(|_| {
            let s = connect(srv.addr);
            std::thread::sleep(Duration::from_millis(20));
            s
        })
        .collect();
    // A request still finds a connection, and answers.
    let (code, _, body) = get(srv.addr, "/api/status");
    assert_eq!(code, 200, "{body}");
    // The oldest were closed to make room; the newest three are still held.
    for (k, s) in idle.iter_mut().enumerate().take(8) {
        assert!(
            closed_by_server(s),
            "idle connection {k} (of the oldest) still open"
        );
    }
    for s in &mut idle[9..] {
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        assert!(
            !closed_by_server(s),
            "one of the newest idle connections was closed"
        );
    }
    drop(idle);

    // Busy: two WebSockets and two requests waiting for their bodies.
    let (_ws1, c1) = upgrade(srv.addr);
    let (_ws2, c2) = upgrade(srv.addr);
    assert_eq!((c1, c2), (101, 101));
    let waiting: Vec<TcpStream> = (0..2)
        .map(|_| {
            let mut s = connect(srv.addr);
            write!(
                s,
                "POST /api/mode HTTP/1.1\r\nHost: {}\r\nAuthorization: Bearer limits-api-test-token-0123456789\r\n\
                 Content-Length: 100\r\n\r\n{{",
                srv.addr
            )
            .unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(300));
    let mut s = connect(srv.addr);
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    assert!(text.starts_with("HTTP/1.1 503"), "{text}");
    assert!(
        text.to_ascii_lowercase().contains("retry-after: 1"),
        "{text}"
    );
    let body = text.split_once("\r\n\r\n").unwrap().1;
    let e: serde_json::Value = serde_json::from_str(body).unwrap();
    assert!(
        e["error"].as_str().unwrap().contains("max_connections"),
        "{e}"
    );
    drop(waiting);
}

#[test]
fn one_websocket_more_than_max_live_clients_is_refused_with_503() {
    let srv = serve(small(8, 1), HistoryLimits::default());
    let (first, code) = upgrade(srv.addr);
    assert_eq!(code, 101);
    let (_, code) = upgrade(srv.addr);
    assert_eq!(code, 503);
    drop(first);
    // Its slot is freed with its socket.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let (_, code) = upgrade(srv.addr);
        if code == 101 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the closed WebSocket's slot never came back"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn history_answers_are_capped_in_window_and_rate_per_client() {
    let srv = serve(small(8, 2), HistoryLimits::new(5.0, 0.5, 2));
    let (code, _, body) = get(srv.addr, "/api/history?seconds=10");
    assert_eq!(code, 400, "{body}");
    assert!(
        body.contains("history_max_s") && body.contains("1 to 5"),
        "{body}"
    );
    for _ in 0..2 {
        let (code, _, body) = get(srv.addr, "/api/history?seconds=5");
        assert_eq!(code, 200, "{body}");
    }
    let t0 = Instant::now();
    let (code, head, body) = get(srv.addr, "/api/history?seconds=5");
    let held = t0.elapsed();
    assert_eq!(code, 429, "{body}");
    // Held back (a flood then asks about once a second per connection).
    assert!(
        held >= Duration::from_millis(900),
        "answered after {held:?}"
    );
    assert!(head.contains("retry-after: 2"), "{head}");
    let e: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert!(
        e["error"]
            .as_str()
            .unwrap()
            .contains("history_per_client_per_s"),
        "{e}"
    );
    // Other routes are not rate limited.
    assert_eq!(get(srv.addr, "/api/status").0, 200);
}

/// The nice value of this process's thread named `name`, from /proc.
#[cfg(target_os = "linux")]
fn thread_nice(name: &str) -> Option<i64> {
    for task in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
        let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if comm.trim() == name {
            let stat = std::fs::read_to_string(task.path().join("stat")).ok()?;
            // Fields after the parenthesised name: state is field 3, nice field 19.
            let after = stat.rsplit_once(')')?.1;
            return after.split_whitespace().nth(16)?.parse().ok();
        }
    }
    None
}

#[cfg(target_os = "linux")]
#[test]
fn the_server_thread_runs_at_the_configured_nice_value() {
    let options = ServeOptions {
        nice: 13,
        ..small(8, 2)
    };
    let srv = serve_named("nice-13-http", options, HistoryLimits::default());
    assert_eq!(get(srv.addr, "/api/status").0, 200);
    assert_eq!(thread_nice("nice-13-http"), Some(13));
}
