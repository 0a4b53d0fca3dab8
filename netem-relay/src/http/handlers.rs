//! The relay API's handlers, their JSON shapes and their OpenAPI document.

use axum::body::Bytes;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::Json;
use serde::{Deserialize, Serialize};
use teleop_api::{check_bearer, ApiError, BearerAuth, ErrorBody};
use utoipa::{OpenApi, ToSchema};

use crate::cli::JitterDist;
use crate::http::NetemApi;
use crate::impairment::{
    GeModel, LinkImpairment, LinkImpairmentPatch, PathImpairment, PathImpairmentPatch,
};
use crate::{DirectionStats, RelayStats};

/// The OpenAPI document of the relay's API.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "teleop netem relay API",
        description = "Read and change the relay's impairment live, per direction (down = master → slave, up = slave → master), and read its counters. `PUT /api/netem` needs `Authorization: Bearer <token>`."
    ),
    paths(get_status, get_netem, put_netem, get_stats, get_metrics, get_openapi),
    components(schemas(
        NetemStatus, PathImpairment, LinkImpairment, GeModel, JitterDist, PathImpairmentPatch,
        LinkImpairmentPatch, NetemStats, DirectionCounters, ErrorBody
    )),
    modifiers(&BearerAuth)
)]
pub struct ApiDoc;

/// `GET /api/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct NetemStatus {
    /// Always `"netem"`.
    #[schema(example = "netem")]
    pub role: String,
    /// The relay's version.
    pub version: String,
    /// Seconds since the relay started.
    pub uptime_s: f64,
    /// Where the client (the master) sends, `ip:port`.
    pub listen: String,
    /// The server (the slave) the relay forwards to, `ip:port`.
    pub forward: String,
    /// The client's address once known (the first peer to complete a QUIC handshake through
    /// the relay, or the `--client` given), or null.
    pub client: Option<String>,
    /// The seed of the impairment draws.
    pub seed: u64,
    /// Master → slave impairment.
    pub down: LinkImpairment,
    /// Slave → master impairment.
    pub up: LinkImpairment,
}

/// `GET /api/netem/stats`: counters since the start, per direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct NetemStats {
    /// Seconds since the relay started.
    pub elapsed_s: f64,
    /// The seed of the impairment draws.
    pub seed: u64,
    /// The client's address once known (the first peer to complete a QUIC handshake
    /// through the relay, or the `--client` given), or null.
    pub client: Option<String>,
    /// Master → slave.
    pub down: DirectionCounters,
    /// Slave → master.
    pub up: DirectionCounters,
}

/// One direction's counters, under the names the relay's stdout summary and the demo's
/// `summary.json` use. Every packet received ends up sent, dropped (loss or queue), still
/// queued, or failed to send: `received + duplicated = delivered + dropped_loss +
/// dropped_queue + in_queue`, and `delivered = sent + send_errors + unreachable + no_peer`
/// (up to a batch being sent).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct DirectionCounters {
    /// Datagrams that entered the impairment model.
    pub received: u64,
    /// Datagrams sent on to their destination.
    pub sent: u64,
    /// Copies the model released (forwarded, or failed to send).
    pub delivered: u64,
    /// Dropped by the loss model (`loss` or `gemodel`).
    pub dropped_loss: u64,
    /// Dropped because `queue_limit` packets were held.
    pub dropped_queue: u64,
    /// Extra copies made (`duplicate`).
    pub duplicated: u64,
    /// Copies that took the reorder path (`reorder`).
    pub reordered: u64,
    /// Packets held now, waiting for their release time.
    pub in_queue: u64,
    /// Sends that failed (other than `unreachable`).
    pub send_errors: u64,
    /// ICMP port-unreachable reports from this direction's destination.
    pub unreachable: u64,
    /// Up-direction packets released with no client to deliver them to.
    pub no_peer: u64,
    /// Datagrams from senders other than the client, dropped at the listen socket before
    /// the model (down only).
    pub foreign: u64,
    /// Failed receives on this direction's inbound socket.
    pub recv_errors: u64,
    /// Largest lateness of a release against its schedule, µs.
    pub late_max_us: u64,
    /// Releases more than 200 µs late.
    pub late_over_200us: u64,
    /// Changes of this direction's impairment since the start.
    pub config_changes: u64,
}

impl DirectionCounters {
    /// The API's view of a direction's [`DirectionStats`].
    pub fn new(d: &DirectionStats, config_changes: u64) -> Self {
        Self {
            received: d.model.received,
            sent: d.sent,
            delivered: d.model.delivered,
            dropped_loss: d.model.dropped_loss,
            dropped_queue: d.model.dropped_queue,
            duplicated: d.model.duplicated,
            reordered: d.model.reordered,
            in_queue: d.model.in_queue,
            send_errors: d.send_errors,
            unreachable: d.unreachable,
            no_peer: d.no_peer,
            foreign: d.foreign,
            recv_errors: d.recv_errors,
            late_max_us: d.late_max_us,
            late_over_200us: d.late_over_200us,
            config_changes,
        }
    }
}

impl NetemStats {
    /// The API's view of the relay's counters.
    pub fn new(stats: &RelayStats, (down_changes, up_changes): (u64, u64)) -> Self {
        Self {
            elapsed_s: stats.elapsed_s,
            seed: stats.seed,
            client: stats.client.map(|c| c.to_string()),
            down: DirectionCounters::new(&stats.down, down_changes),
            up: DirectionCounters::new(&stats.up, up_changes),
        }
    }
}

/// The relay's status and impairment.
#[utoipa::path(
    get,
    path = "/api/status",
    tag = "netem",
    responses((status = 200, description = "Role, version, uptime, addresses and both directions' impairment", body = NetemStatus))
)]
pub async fn get_status(State(api): State<NetemApi>) -> Json<NetemStatus> {
    let control = &api.inner.control;
    let impairment = PathImpairment::from(&control.config());
    let stats = control.stats();
    Json(NetemStatus {
        role: "netem".to_owned(),
        version: env!("CARGO_PKG_VERSION").to_owned(),
        uptime_s: stats.elapsed_s,
        listen: control.local_addr().to_string(),
        forward: control.forward_addr().to_string(),
        client: stats.client.map(|c| c.to_string()),
        seed: stats.seed,
        down: impairment.down,
        up: impairment.up,
    })
}

/// The impairment of both directions: what packets arriving from now on get.
#[utoipa::path(
    get,
    path = "/api/netem",
    tag = "netem",
    responses((status = 200, description = "The impairment per direction; PUT accepts this document as it is", body = PathImpairment))
)]
pub async fn get_netem(State(api): State<NetemApi>) -> Json<PathImpairment> {
    Json(PathImpairment::from(&api.inner.control.config()))
}

/// Change the impairment live. Every field is optional; fields and directions left out stay
/// as they are. The change applies to packets arriving after it; packets already held keep
/// their release times.
#[utoipa::path(
    put,
    path = "/api/netem",
    tag = "netem",
    request_body(content = PathImpairmentPatch, description = "The fields to change, e.g. {\"down\": {\"delay_ms\": 80}}", content_type = "application/json"),
    security(("bearer" = [])),
    responses(
        (status = 200, description = "The impairment now in force, in full", body = PathImpairment),
        (status = 400, description = "A bad body or value (the message names it and the range expected)", body = ErrorBody),
        (status = 401, description = "No or wrong bearer token", body = ErrorBody)
    )
)]
pub async fn put_netem(
    State(api): State<NetemApi>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<PathImpairment>, ApiError> {
    check_bearer(&headers, &api.inner.token)?;
    let patch = PathImpairmentPatch::from_json(&body)
        .map_err(|err| ApiError::BadRequest(err.to_string()))?;
    let new = api
        .inner
        .control
        .update_config(|current| patch.apply(current))
        .map_err(|err| ApiError::BadRequest(err.to_string()))?;
    Ok(Json(PathImpairment::from(&new)))
}

/// The counters per direction.
#[utoipa::path(
    get,
    path = "/api/netem/stats",
    tag = "netem",
    responses((status = 200, description = "Counters since the start, per direction", body = NetemStats))
)]
pub async fn get_stats(State(api): State<NetemApi>) -> Json<NetemStats> {
    let control = &api.inner.control;
    Json(NetemStats::new(&control.stats(), control.config_changes()))
}

/// The counters and the impairment as Prometheus metrics.
#[utoipa::path(
    get,
    path = "/metrics",
    tag = "netem",
    responses((status = 200, description = "Prometheus text format 0.0.4", content_type = "text/plain", body = String))
)]
pub async fn get_metrics(State(api): State<NetemApi>) -> Response {
    let control = &api.inner.control;
    let text = crate::http::metrics::render(
        &control.stats(),
        control.config_changes(),
        &control.config(),
    );
    teleop_api::metrics::response(text)
}

/// This document.
#[utoipa::path(
    get,
    path = "/api/openapi.json",
    tag = "netem",
    responses((status = 200, description = "The OpenAPI 3.1 document", content_type = "application/json"))
)]
pub async fn get_openapi(headers: HeaderMap) -> Json<serde_json::Value> {
    Json(document(teleop_api::openapi::host_of(&headers)))
}

/// The relay's document as it serves it: [`ApiDoc`] with `servers` (the `host` the client
/// reached, [`teleop_api::openapi::served`]) and the one rule of a patch that no field's
/// schema can say: `loss` > 0 and a `gemodel` together are two loss models (400).
pub fn document(host: Option<&str>) -> serde_json::Value {
    let mut doc = teleop_api::openapi::served(&ApiDoc::openapi(), "teleop netem relay API", host);
    doc["components"]["schemas"]["LinkImpairmentPatch"]["not"] = serde_json::json!({
        "description": "One loss model per direction: not `loss` > 0 and a `gemodel` at once",
        "type": "object",
        "required": ["loss", "gemodel"],
        "properties": {
            "loss": {"type": "number", "exclusiveMinimum": 0},
            "gemodel": {"type": "object"}
        }
    });
    doc
}
