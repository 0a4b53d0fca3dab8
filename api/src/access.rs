//! Who may call the API: the `Host` and `Origin` checks every request passes before any route
//! (the WebSocket upgrade and the 404 included).
//!
//! - **Host** (against DNS rebinding: a page on `evil.example` whose name is made to resolve
//!   to 127.0.0.1 reaches the API with `Host: evil.example:PORT`): the request must name one of
//!   the server's own addresses — the address it is bound to, `localhost` when that is a
//!   loopback address, any IP literal when it is bound to all addresses (rebinding needs a
//!   name) — at the bound port, or one of `[http] allowed_hosts`.
//! - **Origin** (against a cross-origin page reading telemetry or posting commands): a request
//!   without `Origin` is not from a cross-origin page (curl, scripts, Prometheus, a
//!   same-origin `GET`) and passes; one with an `Origin` passes when that origin is the
//!   server's own (its host and port those of the request's `Host`, already checked) or one of
//!   `[http] allowed_origins`. Those configured origins, and only they, get CORS headers
//!   ([`crate::cors`]).
//!
//! A refusal is `403 {"error": "..."}` naming the refused value and where the allow-list is.

use crate::error::ApiError;
use axum::http::{header, HeaderMap};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::str::FromStr;

/// A web origin as browsers send it in `Origin`: `scheme://host[:port]`, lower case, the
/// scheme's default port left out (`http://127.0.0.1:7080`, `https://lab.example`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Origin {
    https: bool,
    host: String,
    port: u16,
}

/// A value that is not an origin; the message names it and what was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("origin {0:?}: expected http://HOST[:PORT] or https://HOST[:PORT] (no path), e.g. http://127.0.0.1:7080")]
pub struct OriginError(pub String);

impl Origin {
    /// The port, the scheme's default if the origin names none.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The host, lower case (an IPv6 address in brackets).
    pub fn host(&self) -> &str {
        &self.host
    }

    fn default_port(https: bool) -> u16 {
        if https {
            443
        } else {
            80
        }
    }
}

impl FromStr for Origin {
    type Err = OriginError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || OriginError(s.to_owned());
        let lower = s.trim().to_ascii_lowercase();
        let (https, rest) = if let Some(r) = lower.strip_prefix("http://") {
            (false, r)
        } else if let Some(r) = lower.strip_prefix("https://") {
            (true, r)
        } else {
            return Err(bad());
        };
        let authority = rest.strip_suffix('/').unwrap_or(rest);
        let (host, port) = split_authority(authority).ok_or_else(bad)?;
        Ok(Origin {
            https,
            host: host.to_owned(),
            port: port.unwrap_or(Origin::default_port(https)),
        })
    }
}

impl TryFrom<String> for Origin {
    type Error = OriginError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Origin> for String {
    fn from(o: Origin) -> String {
        o.to_string()
    }
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let scheme = if self.https { "https" } else { "http" };
        if self.port == Origin::default_port(self.https) {
            write!(f, "{scheme}://{}", self.host)
        } else {
            write!(f, "{scheme}://{}:{}", self.host, self.port)
        }
    }
}

/// A `Host` the server answers to besides its own addresses: a name (or address), with a
/// port or, without one, at any port (`teleop-master.lab`, `proxy.lab:8443`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct AllowedHost {
    host: String,
    port: Option<u16>,
}

/// A value that is not a host; the message names it and what was expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("host {0:?}: expected a name or address with an optional :PORT (no scheme, no path), e.g. teleop-master.lab or proxy.lab:8443")]
pub struct HostError(pub String);

impl FromStr for AllowedHost {
    type Err = HostError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        let (host, port) = split_authority(&lower).ok_or_else(|| HostError(s.to_owned()))?;
        Ok(AllowedHost {
            host: host.to_owned(),
            port,
        })
    }
}

impl TryFrom<String> for AllowedHost {
    type Error = HostError;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<AllowedHost> for String {
    fn from(h: AllowedHost) -> String {
        h.to_string()
    }
}

impl fmt::Display for AllowedHost {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.port {
            Some(p) => write!(f, "{}:{p}", self.host),
            None => f.write_str(&self.host),
        }
    }
}

/// `host[:port]` (lower case already) split into a well-formed host — an IPv4 address or a
/// DNS name, or an IPv6 address in brackets — and the port, if any; `None` if malformed.
fn split_authority(a: &str) -> Option<(&str, Option<u16>)> {
    let (host, port) = if a.starts_with('[') {
        let end = a.find(']')?;
        let (h, rest) = a.split_at(end + 1);
        h[1..h.len() - 1].parse::<std::net::Ipv6Addr>().ok()?;
        match rest {
            "" => (h, None),
            r => (h, Some(r.strip_prefix(':')?)),
        }
    } else {
        match a.rsplit_once(':') {
            Some((h, p)) => (h, Some(p)),
            None => (a, None),
        }
    };
    let name_ok = host.starts_with('[')
        || (!host.is_empty()
            && host.len() <= 253
            && host
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'-'));
    if !name_ok {
        return None;
    }
    let port = match port {
        Some(p) => Some(p.parse::<u16>().ok().filter(|&p| p > 0)?),
        None => None,
    };
    Some((host, port))
}

/// The allow-lists of `[http]` (docs/API.md#who-may-call).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AccessRules {
    /// Origins of pages that may call the API besides its own (they get CORS headers); the
    /// dashboard this server serves sends the token to them and to itself only.
    pub allowed_origins: Vec<Origin>,
    /// Names the server answers to besides its own addresses.
    pub allowed_hosts: Vec<AllowedHost>,
}

/// The rules bound to the address the server listens on.
#[derive(Debug, Clone)]
pub struct Access {
    local: SocketAddr,
    rules: AccessRules,
}

impl Access {
    /// The rules of a server bound to `local`.
    pub fn new(local: SocketAddr, rules: AccessRules) -> Self {
        Access { local, rules }
    }

    /// The configured origins.
    pub fn allowed_origins(&self) -> &[Origin] {
        &self.rules.allowed_origins
    }

    /// The server's own addresses, as a refusal lists them.
    fn own_hosts(&self) -> String {
        let port = self.local.port();
        let ip = self.local.ip();
        if ip.is_unspecified() {
            format!("any IP address at port {port}")
        } else if ip.is_loopback() {
            format!("{}, localhost:{port}", self.local)
        } else {
            self.local.to_string()
        }
    }

    /// Whether `host` (an authority from `Host`, lower case) at `port` is one of the
    /// server's own addresses.
    fn is_own_host(&self, host: &str, port: u16) -> bool {
        if port != self.local.port() {
            return false;
        }
        let bound = self.local.ip();
        let ip = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host)
            .parse::<IpAddr>();
        match ip {
            Ok(ip) => bound.is_unspecified() || ip == bound,
            Err(_) => host == "localhost" && (bound.is_loopback() || bound.is_unspecified()),
        }
    }

    /// `Ok` when the request may go on to the routes; the 403 saying why otherwise.
    pub fn check(&self, headers: &HeaderMap) -> Result<(), ApiError> {
        let (host, host_port) = self.check_host(headers)?;
        let Some(origin) = headers.get(header::ORIGIN) else {
            return Ok(());
        };
        let raw = String::from_utf8_lossy(origin.as_bytes());
        let listed = if self.rules.allowed_origins.is_empty() {
            "none configured".to_owned()
        } else {
            self.rules
                .allowed_origins
                .iter()
                .map(|o| o.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let refuse = || {
            ApiError::Forbidden(format!(
                "Origin {raw:?} may not call this API: expected a page of this server \
                 ({}) or one of [http] allowed_origins ({listed})",
                self.own_hosts()
            ))
        };
        let origin: Origin = raw.parse().map_err(|_| refuse())?;
        if self.rules.allowed_origins.contains(&origin) {
            return Ok(());
        }
        // Same origin: the page was served under the very Host this request names.
        let port = host_port.unwrap_or(Origin::default_port(origin.https));
        if origin.host == host && origin.port == port {
            return Ok(());
        }
        Err(refuse())
    }

    /// The request's `Host` when it names this server: the host (lower case) and the port it
    /// gave; the 403 otherwise.
    fn check_host(&self, headers: &HeaderMap) -> Result<(String, Option<u16>), ApiError> {
        let raw = headers
            .get(header::HOST)
            .map(|h| String::from_utf8_lossy(h.as_bytes()).into_owned());
        let refuse = |what: String| {
            ApiError::Forbidden(format!(
                "{what} is not this server's address ({}) nor one of [http] allowed_hosts: \
                 refused (DNS rebinding)",
                self.own_hosts()
            ))
        };
        let Some(raw) = raw else {
            return Err(refuse("a request without a Host header".into()));
        };
        let lower = raw.trim().to_ascii_lowercase();
        let Some((host, port)) = split_authority(&lower) else {
            return Err(refuse(format!("Host {raw:?}")));
        };
        let effective = port.unwrap_or(80);
        let allowed = self.is_own_host(host, effective)
            || self
                .rules
                .allowed_hosts
                .iter()
                .any(|a| a.host == host && a.port.is_none_or(|p| p == effective));
        if allowed {
            Ok((host.to_owned(), port))
        } else {
            Err(refuse(format!("Host {raw:?}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(pairs: &[(&'static str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_str(v).unwrap());
        }
        h
    }

    fn loopback(rules: AccessRules) -> Access {
        Access::new("127.0.0.1:7081".parse().unwrap(), rules)
    }

    #[test]
    fn origins_are_normalised_as_browsers_send_them() {
        let o: Origin = "HTTP://127.0.0.1:7080/".parse().unwrap();
        assert_eq!(o.to_string(), "http://127.0.0.1:7080");
        assert_eq!(
            "http://lab.example:80"
                .parse::<Origin>()
                .unwrap()
                .to_string(),
            "http://lab.example"
        );
        assert_eq!(
            "https://[::1]:443".parse::<Origin>().unwrap().to_string(),
            "https://[::1]"
        );
        assert_eq!("https://lab.example".parse::<Origin>().unwrap().port(), 443);
        for bad in [
            "127.0.0.1:7080",
            "http://",
            "http://a/b",
            "ftp://a",
            "http://a:0",
            "http://a:99999",
            "http://[::1",
            "null",
            "http://a b",
        ] {
            let e = bad.parse::<Origin>().unwrap_err().to_string();
            assert!(
                e.contains(&format!("{bad:?}")) && e.contains("expected http://"),
                "{e}"
            );
        }
        let h: AllowedHost = "Proxy.Lab:8443".parse().unwrap();
        assert_eq!(h.to_string(), "proxy.lab:8443");
        assert!("http://proxy.lab".parse::<AllowedHost>().is_err());
    }

    #[test]
    fn the_host_must_name_this_server() {
        let a = loopback(AccessRules::default());
        for ok in ["127.0.0.1:7081", "localhost:7081", "LOCALHOST:7081"] {
            assert!(a.check(&headers(&[("host", ok)])).is_ok(), "{ok}");
        }
        for bad in [
            "evil.example:7081",
            "127.0.0.1:7080",
            "127.0.0.2:7081",
            "127.0.0.1",
            "[::1]:7081",
            "a b",
        ] {
            let e = a.check(&headers(&[("host", bad)])).unwrap_err();
            assert_eq!(e.status(), 403, "{bad}");
            let m = e.to_string();
            assert!(
                m.contains(&format!("{bad:?}")) && m.contains("allowed_hosts"),
                "{m}"
            );
        }
        let e = a.check(&HeaderMap::new()).unwrap_err().to_string();
        assert!(e.contains("without a Host"), "{e}");
        // Bound to every address: any IP literal at the port, still no foreign name.
        let all = Access::new("0.0.0.0:7081".parse().unwrap(), AccessRules::default());
        assert!(all.check(&headers(&[("host", "10.1.2.3:7081")])).is_ok());
        assert!(all
            .check(&headers(&[("host", "evil.example:7081")]))
            .is_err());
        // A configured name, with or without a port.
        let named = loopback(AccessRules {
            allowed_hosts: vec![
                "teleop.lab".parse().unwrap(),
                "proxy.lab:8443".parse().unwrap(),
            ],
            ..AccessRules::default()
        });
        for ok in ["teleop.lab:7081", "teleop.lab", "proxy.lab:8443"] {
            assert!(named.check(&headers(&[("host", ok)])).is_ok(), "{ok}");
        }
        assert!(named
            .check(&headers(&[("host", "proxy.lab:7081")]))
            .is_err());
    }

    #[test]
    fn an_origin_must_be_this_servers_page_or_configured() {
        let a = loopback(AccessRules {
            allowed_origins: vec!["http://127.0.0.1:7080".parse().unwrap()],
            ..AccessRules::default()
        });
        let host = ("host", "127.0.0.1:7081");
        assert!(
            a.check(&headers(&[host])).is_ok(),
            "no Origin: not a cross-origin page"
        );
        for ok in [
            "http://127.0.0.1:7081",
            "http://127.0.0.1:7080",
            "HTTP://127.0.0.1:7080",
        ] {
            assert!(a.check(&headers(&[host, ("origin", ok)])).is_ok(), "{ok}");
        }
        for bad in [
            "http://evil.example",
            "http://127.0.0.1:7082",
            "null",
            "http://localhost:7081",
            "https://127.0.0.1:7080",
        ] {
            let e = a.check(&headers(&[host, ("origin", bad)])).unwrap_err();
            assert_eq!(e.status(), 403);
            let m = e.to_string();
            assert!(
                m.contains(&format!("{bad:?}")) && m.contains("http://127.0.0.1:7080"),
                "{m}"
            );
        }
        // The page served under localhost calls under localhost: same origin.
        let h = [
            ("host", "localhost:7081"),
            ("origin", "http://localhost:7081"),
        ];
        assert!(a.check(&headers(&h)).is_ok());
        let none = loopback(AccessRules::default());
        let e = none
            .check(&headers(&[host, ("origin", "http://x.example")]))
            .unwrap_err();
        assert!(e.to_string().contains("none configured"), "{e}");
    }
}
