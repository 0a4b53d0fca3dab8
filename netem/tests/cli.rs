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
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "Examples:",
        "--down-delay-ms",
        "--up-gemodel",
        "SIGTERM",
        "one-way",
    ] {
        assert!(help.contains(needle), "--help lacks {needle:?}");
    }
}

#[test]
fn address_in_use_exits_1() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let out = Command::new(NETEM)
        .args(["--listen", &taken.local_addr().unwrap().to_string()])
        .args(["--forward", "127.0.0.1:9"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot listen"));
}

/// Kills the child if a test fails half-way.
struct Reaper(Child);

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
    let deadline = Instant::now() + Duration::from_secs(5);
    let exit = loop {
        if let Some(exit) = child.0.try_wait().unwrap() {
            break exit;
        }
        assert!(Instant::now() < deadline, "netem did not exit on SIGTERM");
        thread::sleep(Duration::from_millis(10));
    };
    assert!(exit.success(), "{exit:?}");

    let mut stdout = String::new();
    child
        .0
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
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
