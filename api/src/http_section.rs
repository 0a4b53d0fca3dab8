//! The `[http]` section of a station's TOML file, the same for `master-station` and
//! `slave-station` but for the default address: `HttpSection<Master>` serves on
//! [`MASTER_DEFAULT`], `HttpSection<Slave>` on [`SLAVE_DEFAULT`]. Besides the address and the
//! token file it holds the server's limits ([`ServeOptions`]), who may call it
//! ([`AccessRules`]) and what `/api/history` may cost ([`HistoryLimits`]), each validated
//! with an error naming the key (docs/API.md#limits).

use crate::access::{AccessRules, AllowedHost, Origin};
use crate::history::SPAN_S;
use crate::history_limits::{self, HistoryLimits};
use crate::limits::{self, ServeOptions};
use crate::server::{HttpListen, ParseListenError, MASTER_DEFAULT, SLAVE_DEFAULT};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::path::PathBuf;
use std::time::Duration;

/// Which station a section belongs to: where it serves by default.
pub trait StationDefaults {
    /// The default `listen`.
    const LISTEN: &'static str;
    /// The station's name, for the server thread's (`master-http`, `slave-http`).
    const NAME: &'static str;
}

/// The master station ([`MASTER_DEFAULT`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Master;

impl StationDefaults for Master {
    const LISTEN: &'static str = MASTER_DEFAULT;
    const NAME: &'static str = "master";
}

/// The slave station ([`SLAVE_DEFAULT`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Slave;

impl StationDefaults for Slave {
    const LISTEN: &'static str = SLAVE_DEFAULT;
    const NAME: &'static str = "slave";
}

/// `[http]`: the HTTP API (docs/API.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HttpSection<S: StationDefaults> {
    /// `ip:port` to serve on (port 0: any free port), or `off`.
    pub listen: String,
    /// A file holding the bearer token of the mutating endpoints (absent: `$TELEOP_API_TOKEN`,
    /// else one generated at start-up and printed once on stdout).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub token_file: Option<PathBuf>,
    /// Origins of pages (besides the station's own) that may call the API; they get CORS
    /// headers, and the station's dashboard sends the token to them (and itself) only.
    pub allowed_origins: Vec<Origin>,
    /// Names the API answers to besides the station's own addresses (`Host`).
    pub allowed_hosts: Vec<AllowedHost>,
    /// Connections held at once (see [`ServeOptions::max_connections`]).
    pub max_connections: usize,
    /// WebSocket clients at once.
    pub max_live_clients: usize,
    /// Seconds for a request's head to arrive.
    pub header_read_timeout_s: f64,
    /// Seconds a connection may move no byte (and a request may take).
    pub idle_timeout_s: f64,
    /// The API thread's nice value, 0–19.
    pub nice: i8,
    /// The longest window `/api/history` serves, s.
    pub history_max_s: f64,
    /// `/api/history` requests per second per client address, after the burst.
    pub history_per_client_per_s: f64,
    /// `/api/history` requests a client address may make at once.
    pub history_burst: u32,
    #[serde(skip)]
    station: PhantomData<S>,
}

impl<S: StationDefaults> Default for HttpSection<S> {
    fn default() -> Self {
        HttpSection {
            listen: S::LISTEN.into(),
            token_file: None,
            allowed_origins: Vec::new(),
            allowed_hosts: Vec::new(),
            max_connections: limits::MAX_CONNECTIONS,
            max_live_clients: limits::MAX_LIVE_CLIENTS,
            header_read_timeout_s: limits::HEADER_READ_TIMEOUT_S,
            idle_timeout_s: limits::IDLE_TIMEOUT_S,
            nice: limits::NICE,
            history_max_s: SPAN_S,
            history_per_client_per_s: history_limits::PER_CLIENT_PER_S,
            history_burst: history_limits::BURST,
            station: PhantomData,
        }
    }
}

/// A `[http] listen` value that is neither `off` nor `ip:port`; the message names the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("[http] listen: {0}")]
pub struct ListenKeyError(pub ParseListenError);

/// A bad `[http]` value: the key, the value and what was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HttpKeyError {
    /// `listen`.
    #[error(transparent)]
    Listen(#[from] ListenKeyError),
    /// Another key.
    #[error("[http] {key} = {value}: expected {expected}")]
    Value {
        /// The key.
        key: &'static str,
        /// The value given.
        value: String,
        /// What it must be.
        expected: String,
    },
}

/// `Ok` when `ok`, else the error naming `key`, `value` and `expected`.
fn check(
    ok: bool,
    key: &'static str,
    value: impl std::fmt::Display,
    expected: impl Into<String>,
) -> Result<(), HttpKeyError> {
    if ok {
        Ok(())
    } else {
        Err(HttpKeyError::Value {
            key,
            value: value.to_string(),
            expected: expected.into(),
        })
    }
}

/// The most connections `max_connections` may allow.
pub const MAX_CONNECTIONS_LIMIT: usize = 10_000;

impl<S: StationDefaults> HttpSection<S> {
    /// `listen`, parsed; the error names the key.
    pub fn listen(&self) -> Result<HttpListen, ListenKeyError> {
        self.listen.parse().map_err(ListenKeyError)
    }

    /// Checks every key; the error names the first bad one.
    pub fn validate(&self) -> Result<(), HttpKeyError> {
        self.listen()?;
        check(
            (2..=MAX_CONNECTIONS_LIMIT).contains(&self.max_connections),
            "max_connections",
            self.max_connections,
            format!("2 to {MAX_CONNECTIONS_LIMIT} connections"),
        )?;
        check(
            self.max_live_clients < self.max_connections,
            "max_live_clients",
            self.max_live_clients,
            format!(
                "fewer than max_connections ({}), so that commands always find a connection",
                self.max_connections
            ),
        )?;
        let secs = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
        check(
            secs(self.header_read_timeout_s, 0.1, 300.0),
            "header_read_timeout_s",
            self.header_read_timeout_s,
            "seconds from 0.1 to 300",
        )?;
        check(
            secs(self.idle_timeout_s, 1.0, 3_600.0),
            "idle_timeout_s",
            self.idle_timeout_s,
            "seconds from 1 to 3600",
        )?;
        check(
            (0..=19).contains(&self.nice),
            "nice",
            self.nice,
            "a nice value from 0 (ordinary) to 19 (the lowest priority)",
        )?;
        check(
            secs(self.history_max_s, 1.0, SPAN_S),
            "history_max_s",
            self.history_max_s,
            format!("seconds from 1 to {SPAN_S} (the history kept)"),
        )?;
        check(
            secs(self.history_per_client_per_s, 0.01, 1_000.0),
            "history_per_client_per_s",
            self.history_per_client_per_s,
            "requests per second from 0.01 to 1000",
        )?;
        check(
            (1..=1_000).contains(&self.history_burst),
            "history_burst",
            self.history_burst,
            "1 to 1000 requests",
        )?;
        Ok(())
    }

    /// The server's limits and allow-lists (call [`HttpSection::validate`] first).
    pub fn serve_options(&self) -> ServeOptions {
        ServeOptions {
            max_connections: self.max_connections,
            max_live_clients: self.max_live_clients,
            header_read_timeout: Duration::from_secs_f64(self.header_read_timeout_s),
            idle_timeout: Duration::from_secs_f64(self.idle_timeout_s),
            access: AccessRules {
                allowed_origins: self.allowed_origins.clone(),
                allowed_hosts: self.allowed_hosts.clone(),
            },
            nice: self.nice,
        }
    }

    /// The limits of `/api/history`.
    pub fn history_limits(&self) -> HistoryLimits {
        HistoryLimits::new(
            self.history_max_s,
            self.history_per_client_per_s,
            self.history_burst,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_station_keeps_its_default_address_when_the_section_names_only_the_token_file() {
        let m: HttpSection<Master> = serde_json::from_str(r#"{"token_file": "t"}"#).unwrap();
        assert_eq!(m.listen, MASTER_DEFAULT);
        assert_eq!(m.token_file, Some(PathBuf::from("t")));
        let s: HttpSection<Slave> = serde_json::from_str("{}").unwrap();
        assert_eq!(s, HttpSection::default());
        assert_eq!(s.listen, SLAVE_DEFAULT);
        let bad = HttpSection::<Master> {
            listen: "7080".into(),
            ..HttpSection::default()
        };
        let e = bad.listen().unwrap_err().to_string();
        assert!(
            e.starts_with("[http] listen: ") && e.contains("\"7080\""),
            "{e}"
        );
        let e = serde_json::from_str::<HttpSection<Slave>>(r#"{"station": 1}"#).unwrap_err();
        assert!(e.to_string().contains("station"), "{e}");
    }

    #[test]
    fn the_defaults_are_valid_and_each_bad_value_is_named() {
        let d = HttpSection::<Master>::default();
        d.validate().unwrap();
        assert_eq!(d.serve_options(), ServeOptions::default());
        let cases: Vec<(&str, HttpSection<Master>)> = vec![
            (
                "max_connections = 1",
                HttpSection {
                    max_connections: 1,
                    ..d.clone()
                },
            ),
            (
                "max_connections = 20000",
                HttpSection {
                    max_connections: 20_000,
                    ..d.clone()
                },
            ),
            (
                "max_live_clients = 64",
                HttpSection {
                    max_live_clients: 64,
                    ..d.clone()
                },
            ),
            (
                "header_read_timeout_s = 0",
                HttpSection {
                    header_read_timeout_s: 0.0,
                    ..d.clone()
                },
            ),
            (
                "idle_timeout_s = NaN",
                HttpSection {
                    idle_timeout_s: f64::NAN,
                    ..d.clone()
                },
            ),
            (
                "nice = 20",
                HttpSection {
                    nice: 20,
                    ..d.clone()
                },
            ),
            (
                "nice = -5",
                HttpSection {
                    nice: -5,
                    ..d.clone()
                },
            ),
            (
                "history_max_s = 61",
                HttpSection {
                    history_max_s: 61.0,
                    ..d.clone()
                },
            ),
            (
                "history_per_client_per_s = 0",
                HttpSection {
                    history_per_client_per_s: 0.0,
                    ..d.clone()
                },
            ),
            (
                "history_burst = 0",
                HttpSection {
                    history_burst: 0,
                    ..d.clone()
                },
            ),
        ];
        for (named, section) in cases {
            let e = section.validate().unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("[http] {named}: expected ")),
                "{named}: {e}"
            );
        }
        let e = serde_json::from_str::<HttpSection<Slave>>(
            r#"{"allowed_origins": ["127.0.0.1:7080"]}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("\"127.0.0.1:7080\"") && e.contains("expected http://"),
            "{e}"
        );
        let s: HttpSection<Slave> = serde_json::from_str(
            r#"{"allowed_origins": ["http://127.0.0.1:7080/"], "allowed_hosts": ["teleop.lab"]}"#,
        )
        .unwrap();
        let o = s.serve_options();
        assert_eq!(
            o.access.allowed_origins[0].to_string(),
            "http://127.0.0.1:7080"
        );
        assert_eq!(o.access.allowed_hosts[0].to_string(), "teleop.lab");
    }
}
