//! The relay's HTTP API: read and change the impairment live, read the counters.
//!
//! | route | what |
//! |---|---|
//! | `GET /api/status` | role, version, uptime, addresses, both directions' impairment |
//! | `GET /api/netem` | the impairment, `{"down": {...}, "up": {...}}` ([`PathImpairment`]) |
//! | `PUT /api/netem` | change it (bearer token; fields left out unchanged) |
//! | `GET /api/netem/stats` | the counters per direction ([`NetemStats`]) |
//! | `GET /metrics` | the same counters, Prometheus text 0.0.4 |
//! | `GET /api/openapi.json` | the OpenAPI document ([`ApiDoc`]) |
//!
//! The generic pieces (token, bearer check, the Host and Origin checks, CORS for the allowed
//! origins, the connection cap and timeouts, the 404 fallback, serving on a thread of its own,
//! the Prometheus writer, the route list kept equal to the OpenAPI document, the `bearer`
//! security scheme) are `teleop-api`'s.
//! The server runs on a small single-threaded tokio runtime of its own, at a lower priority
//! ([`teleop_api::serve_in_thread`]); the relay's receiver and timer threads never wait for
//! it (a change is published with one atomic store, see [`RelayControl::update_config`]).
//!
//! [`PathImpairment`]: crate::impairment::PathImpairment
//! [`RelayControl::update_config`]: crate::RelayControl::update_config

mod handlers;
mod metrics;

use std::net::SocketAddr;
use std::sync::Arc;

use axum::Router;
use teleop_api::{ApiToken, DocumentedRouter, ServeError, ServeOptions, ThreadServer};
use utoipa::OpenApi;

use crate::RelayControl;

pub use handlers::{document, ApiDoc, DirectionCounters, NetemStats, NetemStatus};

/// The handlers' shared state.
#[derive(Debug, Clone)]
pub struct NetemApi {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    control: RelayControl,
    token: ApiToken,
}

impl NetemApi {
    /// The API of the relay behind `control`; `token` guards `PUT /api/netem`.
    pub fn new(control: RelayControl, token: ApiToken) -> Self {
        Self {
            inner: Arc::new(Inner { control, token }),
        }
    }
}

/// Every route of the relay's API, recorded for the OpenAPI check.
pub fn routes() -> DocumentedRouter<NetemApi> {
    DocumentedRouter::new()
        .get("/api/status", handlers::get_status)
        .get("/api/netem", handlers::get_netem)
        .put("/api/netem", handlers::put_netem)
        .get("/api/netem/stats", handlers::get_stats)
        .get("/metrics", handlers::get_metrics)
        .get("/api/openapi.json", handlers::get_openapi)
}

/// The relay's router (the server adds CORS).
pub fn router(api: NetemApi) -> Router {
    teleop_api::router::finish(routes(), api)
}

/// The OpenAPI document of the relay's API.
pub fn openapi() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}

/// Serve the API at `addr` (port 0: any free port) with the default limits and no other
/// origin allowed: [`serve_with`].
pub fn serve(addr: SocketAddr, api: NetemApi) -> Result<ThreadServer, ServeError> {
    serve_with(addr, api, &ServeOptions::default())
}

/// Serve the API at `addr` (port 0: any free port) with `options` on a thread `netem-http`
/// with its own runtime; logs `http api listening on ADDR`. Stops when the returned server
/// is dropped.
pub fn serve_with(
    addr: SocketAddr,
    api: NetemApi,
    options: &ServeOptions,
) -> Result<ThreadServer, ServeError> {
    teleop_api::serve_in_thread(
        "netem-http",
        addr,
        router(api),
        options,
        std::future::pending(),
    )
}
