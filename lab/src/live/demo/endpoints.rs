//! `endpoints.json`: where everything of a running demo is, written once all three children
//! are up, so that a script (or a test) can reach the stations, the relay and their files.
//!
//! ```json
//! { "slave":  { "addr": "127.0.0.1:40001", "port": 40001, "pid": 1234, "log": "…/slave.log",
//!               "record": "…/slave.mcap" },
//!   "netem":  { "addr": "127.0.0.1:40002", "port": 40002, "pid": 1235, "log": "…/netem.log",
//!               "forward": "127.0.0.1:40001" },
//!   "master": { "connect": "127.0.0.1:40002", "pid": 1236, "log": "…/master.log",
//!               "record": "…/master.mcap" },
//!   "certs": "…/certs", "demo_pid": 1233,
//!   "master_http": "http://127.0.0.1:40003", "slave_http": "http://127.0.0.1:40004",
//!   "netem_http": "http://127.0.0.1:40005",
//!   "dashboard": "http://127.0.0.1:40003/?slave=http://127.0.0.1:40004&netem=http://127.0.0.1:40005#token=…",
//!   "token": "0123…cdef", "token_file": "…/api-token" }
//! ```
//!
//! `record` is null when the station cannot record (it has no `--record` option); the HTTP
//! fields are null when a child serves no HTTP API (see the demo's start-up notes). The file
//! holds the token, so it is written with mode 0600, like the token file.

use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// The slave station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlaveEndpoint {
    /// The QUIC address it listens on.
    pub addr: SocketAddr,
    /// Its port.
    pub port: u16,
    /// Its process id.
    pub pid: u32,
    /// Its log (stdout and stderr).
    pub log: PathBuf,
    /// Its MCAP recording, when it records.
    pub record: Option<PathBuf>,
}

/// The relay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetemEndpoint {
    /// The address the master connects to.
    pub addr: SocketAddr,
    /// Its port.
    pub port: u16,
    /// Its process id.
    pub pid: u32,
    /// Its log (stdout and stderr).
    pub log: PathBuf,
    /// Where it forwards to (the slave).
    pub forward: SocketAddr,
}

/// The master station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MasterEndpoint {
    /// The address it connects to (the relay).
    pub connect: SocketAddr,
    /// Its process id.
    pub pid: u32,
    /// Its log (stdout and stderr).
    pub log: PathBuf,
    /// Its MCAP recording, when it records.
    pub record: Option<PathBuf>,
}

/// All of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Endpoints {
    /// The slave station.
    pub slave: SlaveEndpoint,
    /// The relay.
    pub netem: NetemEndpoint,
    /// The master station.
    pub master: MasterEndpoint,
    /// The certificate folder both stations use.
    pub certs: PathBuf,
    /// The demo's own process id (SIGINT or SIGTERM to it stops everything cleanly).
    pub demo_pid: u32,
    /// The HTTP APIs, the dashboard and the token (top-level fields in the file).
    #[serde(flatten)]
    pub http: HttpEndpoints,
}

/// The HTTP side of a running stack.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HttpEndpoints {
    /// master-station's API and dashboard, `http://ip:port`.
    pub master_http: Option<String>,
    /// slave-station's API, `http://ip:port`.
    pub slave_http: Option<String>,
    /// The relay's API, `http://ip:port`.
    pub netem_http: Option<String>,
    /// The page that shows both stations: master's `/?slave=…&netem=…#token=…`.
    pub dashboard: Option<String>,
    /// The bearer token of every mutating endpoint.
    pub token: Option<String>,
    /// The file holding it (mode 0600).
    pub token_file: Option<PathBuf>,
}

impl Endpoints {
    /// Writes `path` (pretty JSON, then a newline, mode 0600: it holds the token), via a
    /// temporary file so a reader never sees half of it.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        write_json_as(path, &serde_json::to_value(self)?, Access::OwnerOnly)
    }
}

/// Who may read a file the demo writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Access {
    /// As the umask allows.
    Default,
    /// The owner only (mode 0600): files that hold the token.
    OwnerOnly,
}

/// Writes `value` to `path` as pretty JSON plus a newline, atomically (temporary + rename).
pub fn write_json(path: &Path, value: &serde_json::Value) -> anyhow::Result<()> {
    write_json_as(path, value, Access::Default)
}

fn write_json_as(path: &Path, value: &serde_json::Value, access: Access) -> anyhow::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("json.tmp");
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    // A fresh file, so the mode below is the one it gets (an old one may have been 0644).
    let _ = std::fs::remove_file(&tmp);
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    if access == Access::OwnerOnly {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = access;
    let cannot = || format!("cannot write {}", tmp.display());
    let mut file = options.open(&tmp).with_context(cannot)?;
    file.write_all(text.as_bytes()).with_context(cannot)?;
    drop(file);
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// The address in `listening on ADDR` (slave-station's stdout).
pub fn parse_listening(line: &str) -> Option<SocketAddr> {
    line.trim()
        .strip_prefix("listening on ")?
        .trim()
        .parse()
        .ok()
}

/// The `listen=ADDR` of the relay's `netem relay started` log line.
pub fn parse_netem_started(line: &str) -> Option<SocketAddr> {
    super::status::field(line, "listen")?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readiness_lines_give_addresses() {
        assert_eq!(
            parse_listening("listening on 127.0.0.1:50160"),
            Some("127.0.0.1:50160".parse().unwrap())
        );
        assert_eq!(
            parse_netem_started(
                "2026-12-12T06:59:20.655890Z  INFO teleop_netem_relay::relay: netem relay started listen=127.0.0.1:34705 forward=127.0.0.1:50160 via=127.0.0.1:42988 seed=1"
            ),
            Some("127.0.0.1:34705".parse().unwrap())
        );
        assert_eq!(parse_listening("listening on nowhere"), None);
    }

    #[test]
    fn endpoints_round_trip_through_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let e = Endpoints {
            slave: SlaveEndpoint {
                addr: "127.0.0.1:1".parse().unwrap(),
                port: 1,
                pid: 10,
                log: "s.log".into(),
                record: None,
            },
            netem: NetemEndpoint {
                addr: "127.0.0.1:2".parse().unwrap(),
                port: 2,
                pid: 11,
                log: "n.log".into(),
                forward: "127.0.0.1:1".parse().unwrap(),
            },
            master: MasterEndpoint {
                connect: "127.0.0.1:2".parse().unwrap(),
                pid: 12,
                log: "m.log".into(),
                record: Some("m.mcap".into()),
            },
            certs: "certs".into(),
            demo_pid: 9,
            http: HttpEndpoints {
                master_http: Some("http://127.0.0.1:3".into()),
                token: Some("ab".into()),
                ..HttpEndpoints::default()
            },
        };
        let path = dir.path().join("endpoints.json");
        // An old, world-readable one is replaced by a private one (issue 11: it was 0644).
        std::fs::write(&path, "{}").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        }
        e.write(&path).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o600, "endpoints.json mode {mode:o}");
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let back: Endpoints = serde_json::from_str(&text).unwrap();
        assert_eq!(back, e);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["master_http"], "http://127.0.0.1:3", "{v}");
        assert_eq!(v["token"], "ab", "{v}");
        assert!(v["slave_http"].is_null(), "{v}");
    }
}
