//! The `[http]` section of a station's TOML file, the same for `master-station` and
//! `slave-station` but for the default address: `HttpSection<Master>` serves on
//! [`MASTER_DEFAULT`], `HttpSection<Slave>` on [`SLAVE_DEFAULT`].

use crate::server::{HttpListen, ParseListenError, MASTER_DEFAULT, SLAVE_DEFAULT};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::path::PathBuf;

/// Which station a section belongs to: where it serves by default.
pub trait StationDefaults {
    /// The default `listen`.
    const LISTEN: &'static str;
}

/// The master station ([`MASTER_DEFAULT`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Master;

impl StationDefaults for Master {
    const LISTEN: &'static str = MASTER_DEFAULT;
}

/// The slave station ([`SLAVE_DEFAULT`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Slave;

impl StationDefaults for Slave {
    const LISTEN: &'static str = SLAVE_DEFAULT;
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
    #[serde(skip)]
    station: PhantomData<S>,
}

impl<S: StationDefaults> Default for HttpSection<S> {
    fn default() -> Self {
        HttpSection {
            listen: S::LISTEN.into(),
            token_file: None,
            station: PhantomData,
        }
    }
}

/// A `[http] listen` value that is neither `off` nor `ip:port`; the message names the key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("[http] listen: {0}")]
pub struct ListenKeyError(pub ParseListenError);

impl<S: StationDefaults> HttpSection<S> {
    /// `listen`, parsed; the error names the key.
    pub fn listen(&self) -> Result<HttpListen, ListenKeyError> {
        self.listen.parse().map_err(ListenKeyError)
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
}
