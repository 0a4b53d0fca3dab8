//! A station's HTTP API: the router, its handlers and their OpenAPI document.
//!
//! Reads come from the loop's [`Feed`]; the three commands go to the loop through
//! [`StationControl`] (the station pushes them into the ring its console feeds) after the
//! bearer check. Every route is added through [`routes`], and a test checks the list
//! against [`ApiDoc`].

use crate::access::Origin;
use crate::auth::check_bearer;
use crate::error::{ApiError, ErrorBody};
use crate::history_limits::HistoryLimits;
use crate::metrics::Exposition;
use crate::openapi::{BearerAuth, DocumentedRouter};
use crate::publish::Feed;
use crate::status::{
    CommandAccepted, Engagement, EstimatorStatus, HistoryResponse, LatchStatus, LinkStatus,
    LiveFrame, LoopStatus, ModeName, ModeRequest, ModeState, OriginsResponse, PassivityStatus,
    Role, SafetyStatus, Sample, SessionInfo, Status, WatchdogState,
};
use crate::token::ApiToken;
use axum::body::Bytes;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::{ConnectInfo, RawQuery, State, WebSocketUpgrade};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Json, Router};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use teleop_wire::Mode;
use utoipa::OpenApi;

/// What the API asks of the station's control loop. Each call only queues the command (the
/// loop applies it at its next tick, as it does a console command).
pub trait StationControl: Send + Sync + 'static {
    /// Switch the feedback mode; `Ok` with what happens next.
    fn request_mode(&self, mode: Mode) -> Result<String, ApiError>;
    /// Latch the e-stop.
    fn estop(&self) -> Result<String, ApiError>;
    /// Clear it.
    fn reset(&self) -> Result<String, ApiError>;
}

/// The handlers' shared state.
#[derive(Clone)]
pub struct StationState {
    /// The loop's published snapshots and history.
    pub feed: Feed,
    /// Where commands go.
    pub control: Arc<dyn StationControl>,
    /// The bearer token of the commands.
    pub token: Arc<ApiToken>,
    /// What `/api/history` may cost.
    pub history: Arc<HistoryLimits>,
    /// `[http] allowed_origins`, for `/api/origins`.
    pub allowed_origins: Arc<[Origin]>,
}

impl StationState {
    /// The state of `feed`, `control` and `token`, with the default history limits and no
    /// other origin allowed.
    pub fn new(feed: Feed, control: Arc<dyn StationControl>, token: ApiToken) -> Self {
        StationState {
            feed,
            control,
            token: Arc::new(token),
            history: Arc::new(HistoryLimits::default()),
            allowed_origins: Arc::from(Vec::new()),
        }
    }
}

/// The OpenAPI document of a station, as the route table test reads it; a station serves
/// [`document`], this made its role's.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "teleop station API",
        description = "Status, history, metrics, live snapshots and commands of a master- or slave-station. Mutating endpoints need `Authorization: Bearer <token>`."
    ),
    paths(
        get_status,
        get_history,
        post_mode,
        post_estop,
        post_estop_reset,
        get_metrics,
        get_openapi,
        get_origins,
        get_live,
        crate::dashboard::index,
        crate::dashboard::asset
    ),
    components(schemas(
        Status, SessionInfo, ModeState, LinkStatus, EstimatorStatus, SafetyStatus, LatchStatus,
        Engagement, LoopStatus, PassivityStatus,
        Sample, ModeName, Role, WatchdogState, HistoryResponse, LiveFrame, ModeRequest,
        CommandAccepted, OriginsResponse, ErrorBody
    )),
    modifiers(&BearerAuth)
)]
pub struct ApiDoc;

/// Every route of a station, recorded for the OpenAPI check.
pub fn routes() -> DocumentedRouter<StationState> {
    DocumentedRouter::new()
        .get("/api/status", get_status)
        .get("/api/history", get_history)
        .post("/api/mode", post_mode)
        .post("/api/estop", post_estop)
        .post("/api/estop/reset", post_estop_reset)
        .get("/metrics", get_metrics)
        .get("/api/openapi.json", get_openapi)
        .get("/api/origins", get_origins)
        .get("/api/live", get_live)
        .get("/", crate::dashboard::index)
        .get("/dashboard/{*file}", crate::dashboard::asset)
}

/// The station's router, ready to [`serve`](crate::serve) (which adds CORS).
pub fn router(state: StationState) -> Router {
    crate::router::finish(routes(), state)
}

/// The station's status.
#[utoipa::path(
    get,
    path = "/api/status",
    tag = "station",
    responses((status = 200, description = "The latest status (published at 100 Hz)", body = Status))
)]
pub async fn get_status(State(s): State<StationState>) -> Json<Status> {
    Json(s.feed.latest().status.clone())
}

/// Parses `seconds=N` (1 ≤ N ≤ `max_s`, default 10 or `max_s` if less) from a query string.
pub fn parse_seconds(query: Option<&str>, max_s: f64) -> Result<f64, ApiError> {
    let Some(raw) = query
        .into_iter()
        .flat_map(|q| q.split('&'))
        .find_map(|kv| kv.strip_prefix("seconds="))
    else {
        return Ok(10.0_f64.min(max_s));
    };
    match raw.parse::<f64>() {
        Ok(n) if (1.0..=max_s).contains(&n) => Ok(n),
        _ => Err(ApiError::BadRequest(format!(
            "seconds={raw}: expected a number of seconds from 1 to {max_s} ([http] history_max_s)"
        ))),
    }
}

/// Recent samples, decimated to 100 Hz.
#[utoipa::path(
    get,
    path = "/api/history",
    tag = "station",
    params(("seconds" = Option<f64>, Query, description = "How far back, 1 to [http] history_max_s (60 by default) s (default 10)")),
    responses(
        (status = 200, description = "Samples, oldest first", body = HistoryResponse),
        (status = 400, description = "seconds out of range", body = ErrorBody),
        (status = 429, description = "This client asked too often, or has a history request in flight: retry after Retry-After seconds", body = ErrorBody,
            headers(("Retry-After" = u64, description = "Whole seconds until a request would be taken")))
    )
)]
pub async fn get_history(
    State(s): State<StationState>,
    client: Option<Extension<ConnectInfo<SocketAddr>>>,
    RawQuery(query): RawQuery,
) -> Result<Response, ApiError> {
    let seconds = parse_seconds(query.as_deref(), s.history.max_s())?;
    let ip = client.map_or(IpAddr::V4(Ipv4Addr::UNSPECIFIED), |c| c.0 .0.ip());
    s.history.admit(ip)?;
    let body = s.history.answer(s.feed.role, &s.feed.history, seconds);
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

const MODE_NAMES: &str = "direct, spring, kv, hc, wave, auto";

/// Parses a `POST /api/mode` body: `{"mode": NAME}`.
pub fn parse_mode_body(body: &[u8]) -> Result<Mode, ApiError> {
    let value: serde_json::Value = serde_json::from_slice(body).map_err(|e| {
        ApiError::BadRequest(format!(
            "the body is not JSON ({e}): expected {{\"mode\": NAME}} with NAME one of {MODE_NAMES}"
        ))
    })?;
    let Some(name) = value.get("mode") else {
        return Err(ApiError::BadRequest(format!(
            "the body {value} has no \"mode\": expected {{\"mode\": NAME}} with NAME one of {MODE_NAMES}"
        )));
    };
    let Some(name) = name.as_str() else {
        return Err(ApiError::BadRequest(format!(
            "mode {name}: expected a string, one of {MODE_NAMES}"
        )));
    };
    name.parse::<Mode>()
        .map_err(|_| ApiError::BadRequest(format!("mode {name:?}: expected one of {MODE_NAMES}")))
}

fn accepted(command: &str, mode: Option<Mode>, detail: String) -> Json<CommandAccepted> {
    Json(CommandAccepted {
        command: command.into(),
        mode: mode.map(ModeName::from),
        detail,
    })
}

/// The answers every command can get (`POST /api/mode` adds 400 and 409).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)] // only its OpenAPI description is used
enum CommandResponses {
    #[response(status = 200, description = "Queued for the control loop")]
    Queued(CommandAccepted),
    #[response(status = 401, description = "Missing or wrong token")]
    Unauthorized(ErrorBody),
    #[response(status = 503, description = "The command queue is full")]
    Full(ErrorBody),
}

/// The bearer check, then the command `call` queues, answered as `command`.
fn command(
    s: &StationState,
    headers: &HeaderMap,
    command: &str,
    call: fn(&dyn StationControl) -> Result<String, ApiError>,
) -> Result<Json<CommandAccepted>, ApiError> {
    check_bearer(headers, &s.token)?;
    let detail = call(&*s.control)?;
    Ok(accepted(command, None, detail))
}

/// Switches the feedback mode (the master asks the slave; both change at an agreed sequence
/// point). On the slave: 409, the mode is the master's to choose.
#[utoipa::path(
    post,
    path = "/api/mode",
    tag = "commands",
    request_body = ModeRequest,
    security(("bearer" = [])),
    responses(
        CommandResponses,
        (status = 400, description = "Not {\"mode\": NAME} with a known NAME", body = ErrorBody),
        (status = 409, description = "The slave: ask the master", body = ErrorBody)
    )
)]
pub async fn post_mode(
    State(s): State<StationState>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<CommandAccepted>, ApiError> {
    check_bearer(&headers, &s.token)?;
    let mode = parse_mode_body(&body)?;
    let detail = s.control.request_mode(mode)?;
    Ok(accepted("mode", Some(mode), detail))
}

/// Latches the e-stop (from the master: on both stations; from the slave: the slave holds
/// and tells the master).
#[utoipa::path(
    post,
    path = "/api/estop",
    tag = "commands",
    security(("bearer" = [])),
    responses(CommandResponses)
)]
pub async fn post_estop(
    State(s): State<StationState>,
    headers: HeaderMap,
) -> Result<Json<CommandAccepted>, ApiError> {
    command(&s, &headers, "estop", |c| c.estop())
}

/// Clears the e-stop (from the master: on both stations; from the slave: the slave's own
/// latch only).
#[utoipa::path(
    post,
    path = "/api/estop/reset",
    tag = "commands",
    security(("bearer" = [])),
    responses(CommandResponses)
)]
pub async fn post_estop_reset(
    State(s): State<StationState>,
    headers: HeaderMap,
) -> Result<Json<CommandAccepted>, ApiError> {
    command(&s, &headers, "reset", |c| c.reset())
}

/// A metric family of a station and the roles that export it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricFamily {
    /// The family's name.
    pub name: &'static str,
    /// Exported by the master.
    pub master: bool,
    /// Exported by the slave.
    pub slave: bool,
}

const fn both(name: &'static str) -> MetricFamily {
    MetricFamily {
        name,
        master: true,
        slave: true,
    }
}

const fn master_only(name: &'static str) -> MetricFamily {
    MetricFamily {
        name,
        master: true,
        slave: false,
    }
}

const fn slave_only(name: &'static str) -> MetricFamily {
    MetricFamily {
        name,
        master: false,
        slave: true,
    }
}

/// Every family [`render_metrics`] writes, with the roles it writes it for: nothing a role
/// cannot measure (the RTT and one-way latency are the master's, take-overs the slave's).
pub const METRIC_FAMILIES: &[MetricFamily] = &[
    both("teleop_build_info"),
    both("teleop_loop_period_seconds"),
    master_only("teleop_rtt_seconds"),
    master_only("teleop_one_way_latency_seconds"),
    both("teleop_datagrams_sent_total"),
    both("teleop_datagrams_received_total"),
    both("teleop_datagrams_dropped_total"),
    both("teleop_datagrams_invalid_total"),
    both("teleop_handshakes_refused_total"),
    both("teleop_handshakes_retried_total"),
    slave_only("teleop_takeovers_total"),
    master_only("teleop_resource_errors_total"),
    both("teleop_watchdog_trips_total"),
    both("teleop_limits_hit_total"),
    both("teleop_loop_overruns_total"),
    both("teleop_loss_ratio"),
    both("teleop_estimate_lambda"),
    both("teleop_estimate_stiffness"),
    both("teleop_estimate_damping"),
    both("teleop_estimate_hc_exponent"),
    both("teleop_estimate_error_newtons"),
    both("teleop_estimate_confidence_ratio"),
    both("teleop_mode"),
    both("teleop_link_connected"),
    both("teleop_estop_latched"),
    both("teleop_loop_rate_hertz"),
    both("teleop_uptime_seconds"),
    master_only("teleop_passivity_energy_joules"),
    master_only("teleop_passivity_tank_joules"),
    master_only("teleop_passivity_deferred_ticks_total"),
];

/// The families `role` exports.
pub fn metric_names(role: Role) -> Vec<&'static str> {
    METRIC_FAMILIES
        .iter()
        .filter(|f| match role {
            Role::Master => f.master,
            Role::Slave => f.slave,
        })
        .map(|f| f.name)
        .collect()
}

/// `role` as the `role` label writes it.
pub fn role_label(role: Role) -> &'static str {
    match role {
        Role::Master => "master",
        Role::Slave => "slave",
    }
}

/// The Prometheus document of a snapshot: every sample labelled `role`, only the families
/// of [`METRIC_FAMILIES`] the role exports.
pub fn render_metrics(snapshot: &crate::publish::Snapshot) -> String {
    let s = &snapshot.status;
    let h = &snapshot.histograms;
    let master = s.role == Role::Master;
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let flag = |b: bool| if b { 1.0 } else { 0.0 };
    let active = s.mode.active;
    let modes: Vec<(&str, f64)> = Mode::ALL
        .iter()
        .map(|m| (m.name(), flag(ModeName::from(*m) == active)))
        .collect();
    let mode_labels: Vec<[(&str, &str); 1]> = modes.iter().map(|(n, _)| [("mode", *n)]).collect();
    let mode_samples: Vec<(&[(&str, &str)], f64)> = mode_labels
        .iter()
        .zip(&modes)
        .map(|(l, (_, v))| (&l[..], *v))
        .collect();
    let role = role_label(s.role);
    let mut out = Exposition::with_labels(&[("role", role)]);
    out.gauge_family(
        "teleop_build_info",
        "Always 1: the program's version and the git commit it was built from.",
        &[(
            &[("version", crate::VERSION), ("commit", crate::GIT_COMMIT)],
            1.0,
        )],
    )
    .histogram(
        "teleop_loop_period_seconds",
        "Control loop wake-up period, seconds.",
        &h.period_s,
    );
    if master {
        out.histogram(
            "teleop_rtt_seconds",
            "Heartbeat round-trip time, seconds.",
            &h.rtt_s,
        )
        .histogram(
            "teleop_one_way_latency_seconds",
            "One-way latency of received envelopes from the clock offset, seconds.",
            &h.one_way_s,
        );
    }
    out.counter(
        "teleop_datagrams_sent_total",
        "Envelopes sent to the peer.",
        s.link.datagrams_sent,
    )
    .counter(
        "teleop_datagrams_received_total",
        "Envelopes received and accepted.",
        s.link.datagrams_received,
    )
    .counter(
        "teleop_datagrams_dropped_total",
        "Envelopes dropped as stale or by a full exchange.",
        s.link.datagrams_dropped,
    )
    .counter(
        "teleop_datagrams_invalid_total",
        "Envelopes that failed to decode or validate.",
        s.link.invalid,
    );
    if master {
        out.counter(
            "teleop_handshakes_refused_total",
            "Connection attempts the slave's TLS refused.",
            s.link.handshakes_refused,
        )
        .counter(
            "teleop_handshakes_retried_total",
            "Failed connection attempts, retried with the backoff.",
            s.link.handshakes_retried,
        )
        .counter(
            "teleop_resource_errors_total",
            "Connection attempts that failed for want of file descriptors or buffers.",
            s.link.resource_errors,
        );
    } else {
        out.counter(
            "teleop_handshakes_refused_total",
            "Connection attempts refused: too many in flight, failed, timed out or turned away.",
            s.link.handshakes_refused,
        )
        .counter(
            "teleop_handshakes_retried_total",
            "QUIC Retries sent (address validation under load).",
            s.link.handshakes_retried,
        )
        .counter(
            "teleop_takeovers_total",
            "Sessions taken over by a new connection of the same master.",
            s.link.takeovers,
        );
    }
    let (direction, loss) = if master {
        ("up", s.link.loss_up)
    } else {
        ("down", s.link.loss_down)
    };
    out.counter(
        "teleop_watchdog_trips_total",
        "Watchdog trips.",
        s.safety.watchdog_trips,
    )
    .counter(
        "teleop_limits_hit_total",
        "Samples a safety limit acted on.",
        s.safety.limits_hit,
    )
    .counter(
        "teleop_loop_overruns_total",
        "Loop deadlines skipped.",
        s.loop_timing.overruns,
    )
    .gauge_family(
        "teleop_loss_ratio",
        "Fraction 0-1 of the peer's envelopes lost over the last second, from sequence gaps \
         (direction: down = master to slave, measured by the slave; up, by the master).",
        &[(&[("direction", direction)], nan(loss))],
    );
    // The estimator (on the master: as last received), NaN when unknown.
    let estimator: [(&str, &str, Option<f64>); 6] = [
        (
            "teleop_estimate_lambda",
            "Forgetting factor lambda of the estimator (on the master: as last received).",
            s.estimator.lambda,
        ),
        (
            "teleop_estimate_stiffness",
            "Estimated stiffness K, N/mm (Kelvin-Voigt) or N/mm^n (Hunt-Crossley).",
            s.estimator.k,
        ),
        (
            "teleop_estimate_damping",
            "Estimated damping B, N s/mm (Kelvin-Voigt) or N s/mm^(n+1) (Hunt-Crossley).",
            s.estimator.b,
        ),
        (
            "teleop_estimate_hc_exponent",
            "Hunt-Crossley exponent n (NaN for Kelvin-Voigt).",
            s.estimator.n,
        ),
        (
            "teleop_estimate_error_newtons",
            "Estimation error e_est, newtons.",
            s.estimator.e_est_n,
        ),
        (
            "teleop_estimate_confidence_ratio",
            "Model confidence, 0-1.",
            s.estimator.confidence,
        ),
    ];
    for (name, help, value) in estimator {
        out.gauge(name, help, nan(value));
    }
    out.gauge_family(
        "teleop_mode",
        "1 for the active feedback mode.",
        &mode_samples,
    )
    .gauge(
        "teleop_link_connected",
        "1 while the link is up.",
        flag(s.link.connected),
    )
    .gauge(
        "teleop_estop_latched",
        "1 while the e-stop is latched.",
        flag(s.safety.estop_latched),
    )
    .gauge(
        "teleop_loop_rate_hertz",
        "Measured loop rate, hertz.",
        s.loop_timing.rate_hz,
    )
    .gauge("teleop_uptime_seconds", "Seconds since start.", s.uptime_s);
    if let (true, Some(p)) = (master, &s.passivity) {
        out.gauge(
            "teleop_passivity_energy_joules",
            "Energy absorbed at the master's port (passivity observer), joules.",
            p.energy_j,
        )
        .gauge(
            "teleop_passivity_tank_joules",
            "The energy tank's level at the master's port (model changes are paid from it), joules.",
            p.tank_j,
        )
        .counter(
            "teleop_passivity_deferred_ticks_total",
            "Ticks on which the energy tank could not pay the whole change of the rendered model.",
            p.deferred_ticks,
        );
    }
    out.finish()
}

/// Prometheus metrics.
#[utoipa::path(
    get,
    path = "/metrics",
    tag = "station",
    responses((status = 200, description = "Prometheus text format 0.0.4", content_type = "text/plain", body = String))
)]
pub async fn get_metrics(State(s): State<StationState>) -> Response {
    crate::metrics::response(render_metrics(&s.feed.latest()))
}

/// This document.
#[utoipa::path(
    get,
    path = "/api/openapi.json",
    tag = "station",
    responses((status = 200, description = "The OpenAPI 3.1 document", content_type = "application/json"))
)]
pub async fn get_openapi(State(s): State<StationState>, headers: HeaderMap) -> Response {
    let doc = document(
        s.feed.role,
        s.history.max_s(),
        crate::openapi::host_of(&headers),
    );
    Json(doc).into_response()
}

/// The pattern of a `Sec-WebSocket-Key`: 16 bytes in base64 (RFC 6455 section 4.1).
pub const WEBSOCKET_KEY_PATTERN: &str = "^[A-Za-z0-9+/]{21}[AQgw]==$";

/// Whether `key` is a `Sec-WebSocket-Key`: [`WEBSOCKET_KEY_PATTERN`].
pub fn is_websocket_key(key: &[u8]) -> bool {
    let b64 = |c: &u8| c.is_ascii_alphanumeric() || *c == b'+' || *c == b'/';
    key.len() == 24
        && key[..21].iter().all(b64)
        && matches!(key[21], b'A' | b'Q' | b'g' | b'w')
        && &key[22..] == b"=="
}

/// The station's document as `role` serves it (`GET /api/openapi.json`): [`ApiDoc`] with the
/// role's title, `servers` (the `host` the client reached, [`crate::openapi::served`]),
/// `seconds` of `/api/history` bounded by `history_max_s`, the WebSocket upgrade's headers
/// on `/api/live` (a request without them is not this operation's: 426 or 400), and on the
/// slave `POST /api/mode` as it answers there: 409 (the mode is the master's to choose).
pub fn document(role: Role, history_max_s: f64, host: Option<&str>) -> serde_json::Value {
    use crate::openapi::{error_response, operation_mut, served};
    use serde_json::json;
    let title = match role {
        Role::Master => "teleop master-station API",
        Role::Slave => "teleop slave-station API",
    };
    let mut doc = served(&ApiDoc::openapi(), title, host);
    operation_mut(&mut doc, "get", "/api/history")["parameters"] = json!([{
        "name": "seconds",
        "in": "query",
        "required": false,
        "description": format!(
            "How far back, s: 1 to {history_max_s} ([http] history_max_s); default 10 \
             (or history_max_s if less)"
        ),
        "schema": {"type": "number", "minimum": 1, "maximum": history_max_s}
    }]);
    let header = |name: &str, description: &str, schema: serde_json::Value| {
        json!({"name": name, "in": "header", "required": true,
               "description": description, "schema": schema})
    };
    let live = operation_mut(&mut doc, "get", "/api/live");
    live["parameters"] = json!([
        header(
            "Connection",
            "Contains `upgrade` (any case)",
            json!({"type": "string", "pattern": "[Uu][Pp][Gg][Rr][Aa][Dd][Ee]"})
        ),
        header(
            "Upgrade",
            "`websocket` (any case)",
            json!({"type": "string", "pattern": "^[Ww][Ee][Bb][Ss][Oo][Cc][Kk][Ee][Tt]$"})
        ),
        header(
            "Sec-WebSocket-Version",
            "13 (RFC 6455)",
            json!({"type": "string", "enum": ["13"]})
        ),
        header(
            "Sec-WebSocket-Key",
            "16 random bytes in base64 (RFC 6455 section 4.1)",
            json!({"type": "string", "pattern": WEBSOCKET_KEY_PATTERN})
        ),
    ]);
    if role == Role::Slave {
        let mode = operation_mut(&mut doc, "post", "/api/mode");
        mode["description"] = json!(
            "On the slave the feedback mode is the master's to choose: a request with the \
             token and a valid body answers 409 (ask the master)."
        );
        // No 200; the 503 stays, the gate's (the command queue is never reached).
        let responses = &mut mode["responses"];
        if let Some(r) = responses.as_object_mut() {
            r.remove("200");
        }
        responses["409"] = error_response("The mode is the master's to choose: ask the master");
    }
    doc
}

/// The origins this station allows besides its own pages (`[http] allowed_origins`); its
/// dashboard sends the token to them and to the station itself only.
#[utoipa::path(
    get,
    path = "/api/origins",
    tag = "station",
    responses((status = 200, description = "The configured origins", body = OriginsResponse))
)]
pub async fn get_origins(State(s): State<StationState>) -> Json<OriginsResponse> {
    Json(OriginsResponse {
        allowed_origins: s.allowed_origins.iter().map(|o| o.to_string()).collect(),
    })
}

/// Live snapshots over a WebSocket: a JSON text frame `{"type":"snapshot","status":..,
/// "samples":[..]}` every 33 ms.
#[utoipa::path(
    get,
    path = "/api/live",
    tag = "station",
    responses(
        (status = 101, description = "WebSocket; every text frame is a LiveFrame (components/schemas/LiveFrame)"),
        (status = 400, description = "Not a WebSocket upgrade request: a header missing or wrong", body = ErrorBody),
        (status = 426, description = "The connection cannot be upgraded", body = ErrorBody)
    )
)]
pub async fn get_live(
    State(s): State<StationState>,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => return upgrade_refused(&rejection).into_response(),
    };
    let key = headers
        .get(header::SEC_WEBSOCKET_KEY)
        .map_or(&b""[..], |k| k.as_bytes());
    if !is_websocket_key(key) {
        return ApiError::BadRequest(format!(
            "GET /api/live: Sec-WebSocket-Key {:?} is not 16 bytes in base64 (RFC 6455)",
            String::from_utf8_lossy(key)
        ))
        .into_response();
    }
    let feed = s.feed.clone();
    ws.on_upgrade(move |socket| crate::live::run(socket, feed))
}

/// A refused WebSocket upgrade as the JSON error every other refusal is.
fn upgrade_refused(rejection: &WebSocketUpgradeRejection) -> ApiError {
    let why = format!(
        "GET /api/live is a WebSocket (Connection: Upgrade, Upgrade: websocket, \
         Sec-WebSocket-Version: 13, Sec-WebSocket-Key): {}",
        rejection.body_text()
    );
    match rejection.status() {
        StatusCode::UPGRADE_REQUIRED => ApiError::UpgradeRequired(why),
        StatusCode::METHOD_NOT_ALLOWED => ApiError::MethodNotAllowed(why),
        _ => ApiError::BadRequest(why),
    }
}
