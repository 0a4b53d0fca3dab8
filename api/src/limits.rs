//! What a server takes on at most, and how long it waits: the limits that keep an idle-socket
//! or request flood from exhausting the process (docs/API.md#limits). The stations read them
//! from `[http]` ([`crate::http_section`]); the netem relay uses the defaults.

use crate::access::AccessRules;
use std::time::Duration;

/// Connections served at once by default.
pub const MAX_CONNECTIONS: usize = 64;
/// WebSocket clients (`/api/live`) at once by default.
pub const MAX_LIVE_CLIENTS: usize = 8;
/// Default time for a request's head to arrive, s.
pub const HEADER_READ_TIMEOUT_S: f64 = 5.0;
/// Default time a connection may make no progress, s.
pub const IDLE_TIMEOUT_S: f64 = 30.0;
/// The server thread's default nice value.
pub const NICE: i8 = 10;

/// A server's limits and who may call it.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeOptions {
    /// Connections held at once. When a new one arrives at the cap, the connection idle the
    /// longest (no request in flight, not a WebSocket) is closed to make room; when there is
    /// none, the new one is answered `503` and closed. Bounds the descriptors the API holds.
    pub max_connections: usize,
    /// WebSocket clients at once (less than `max_connections`, so that commands always find
    /// a slot); one more upgrade is answered `503`.
    pub max_live_clients: usize,
    /// From when the server starts waiting for a request (a new connection, or the next
    /// request on a kept-alive one) until its whole head has arrived; then the connection is
    /// closed. Bounds idle and slowly-sending (slowloris) connections.
    pub header_read_timeout: Duration,
    /// A connection (a WebSocket too) that moves no byte either way for this long is closed,
    /// and a request not answered within it gets `503`.
    pub idle_timeout: Duration,
    /// The `Host` and `Origin` allow-lists.
    pub access: AccessRules,
    /// The nice value (0–19) of the thread the server runs on ([`crate::serve_in_thread`]):
    /// under CPU contention the control loops run first.
    pub nice: i8,
}

impl Default for ServeOptions {
    fn default() -> Self {
        ServeOptions {
            max_connections: MAX_CONNECTIONS,
            max_live_clients: MAX_LIVE_CLIENTS,
            header_read_timeout: Duration::from_secs_f64(HEADER_READ_TIMEOUT_S),
            idle_timeout: Duration::from_secs_f64(IDLE_TIMEOUT_S),
            access: AccessRules::default(),
            nice: NICE,
        }
    }
}
