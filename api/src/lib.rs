//! # teleop-api — the HTTP API of the stations and the netem relay
//!
//! One job: everything HTTP, written once for `master-station`, `slave-station` and the
//! `netem` relay. The control loops never see it: the server runs on a thread of its own at a
//! lower priority, with bounded connections, timeouts and per-client rates
//! ([`limits`], docs/API.md#limits), and a station's loop publishes a
//! small snapshot at ≤ 100 Hz into a latest-value slot ([`latest`]) and a bounded history
//! ([`publish`]), and takes commands from the same bounded ring its console feeds
//! ([`station::StationControl`]). Nothing here can make a loop wait.
//!
//! | module | job |
//! |---|---|
//! | [`token`] | where the bearer token comes from; a type that never logs it |
//! | [`auth`] | the constant-time `Authorization: Bearer` check |
//! | [`access`] | who may call: the `Host` (DNS rebinding) and `Origin` checks, the allow-lists |
//! | [`cors`] | the CORS layer (configured origins only; `GET, POST, PUT`; `authorization, content-type`) |
//! | [`error`] | [`ApiError`]: a status and a `{"error": ...}` body |
//! | [`limits`] | [`ServeOptions`]: the connection caps, the timeouts, the server thread's nice |
//! | [`server`] | `--http ADDR|off`, bind, log `http api listening on ADDR`, the accept loop, the server thread |
//! | [`slots`] | the connection cap: evict the longest idle at the cap, else 503 |
//! | [`conn_io`] | a connection's socket: its slot, activity, the idle timeout |
//! | [`gate`] | what every request passes before the router: checks, WebSocket cap, deadline |
//! | [`rate`] | a token bucket per client address |
//! | [`history_limits`] | what `/api/history` may cost: window cap, per-client rate, one at a time |
//! | [`metrics`] | Prometheus text exposition: writer and checker |
//! | [`openapi`] | the route table kept equal to the OpenAPI document; the `bearer` scheme |
//! | [`router`] | an API's finished router: 404 fallback, state, CORS |
//! | [`status`] | the JSON shapes: status, sample, history, live frames, commands |
//! | [`history`] | the 60 s ring of 100 Hz samples |
//! | [`publish`] | the loop's side: decimation, histograms, loss, the latest snapshot |
//! | [`latest`] | the latest-value slot the loop writes with `try_lock`, never waiting |
//! | [`live`] | `GET /api/live`: the WebSocket of coalesced snapshots |
//! | [`dashboard`] | the embedded dashboard files |
//! | [`station`] | a station's router and handlers |
//! | [`http_section`] | a station's `[http]` section: listen address, token file, limits, allow-lists |
//! | [`launch`] | starting a station's API: the loop's side first, the server on the runtime |

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod access;
pub mod auth;
pub mod conn_io;
pub mod cors;
pub mod dashboard;
pub mod error;
pub mod gate;
pub mod history;
pub mod history_limits;
pub mod http_section;
pub mod latest;
pub mod launch;
pub mod limits;
pub mod live;
pub mod metrics;
pub mod openapi;
pub mod publish;
pub mod rate;
pub mod router;
pub mod server;
pub mod slots;
pub mod station;
pub mod status;
pub mod token;

pub use access::{AccessRules, AllowedHost, Origin};
pub use auth::{check_bearer, constant_time_eq};
pub use cors::cors_layer;
pub use error::{ApiError, ErrorBody};
pub use limits::ServeOptions;
pub use metrics::{check_exposition, Exposition, Histogram};
pub use openapi::{mismatches, BearerAuth, DocumentedRouter, RouteEntry};
pub use server::{
    exposure_warning, serve, serve_in_thread, HttpListen, ServeError, Server, ThreadServer,
};
pub use token::{ApiToken, TokenError, TokenSource, MIN_TOKEN_BITS, TOKEN_ENV};

/// The workspace's version, reported as `version` in every status (`teleop-build-info`).
pub const VERSION: &str = teleop_build_info::VERSION;

/// The git commit the binary was built from, in `teleop_build_info` (`teleop-build-info`:
/// `git rev-parse HEAD` at build time, or `unknown` without git).
pub const GIT_COMMIT: &str = teleop_build_info::GIT_COMMIT;
