//! What every request passes before the router: it counts as in flight on its connection
//! (so that the connection is not evicted under it), the `Host` and `Origin` checks
//! ([`crate::access`]), the WebSocket cap, the client's address for the routes
//! ([`axum::extract::ConnectInfo`]), a deadline on the answer, and the hold-back of a
//! rate-limited answer ([`HoldBack`]).

use crate::access::Access;
use crate::error::{ApiError, HoldBack};
use crate::slots::{LiveSlot, SlotState, Slots};
use axum::body::Body;
use axum::extract::ConnectInfo;
use axum::http::{header, Request, Response, StatusCode};
use axum::response::IntoResponse;
use axum::Router;
use hyper::body::Incoming;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tower_service::Service;

/// The checks and the router of one server.
#[derive(Debug, Clone)]
pub struct Gate {
    /// The routes (CORS included).
    pub router: Router,
    /// The `Host` and `Origin` rules.
    pub access: Arc<Access>,
    /// The connections held.
    pub slots: Arc<Slots>,
    /// How long a request's handler may take.
    pub request_timeout: Duration,
}

fn is_websocket_upgrade<B>(req: &Request<B>) -> bool {
    req.headers()
        .get(header::UPGRADE)
        .is_some_and(|v| v.as_bytes().eq_ignore_ascii_case(b"websocket"))
}

impl Gate {
    /// Answers `req`, which arrived from `peer` on the connection of `slot`.
    pub async fn handle(
        &self,
        slot: Arc<SlotState>,
        peer: SocketAddr,
        req: Request<Incoming>,
    ) -> Result<Response<Body>, Infallible> {
        let in_flight = slot.begin_request();
        if let Err(e) = self.access.check(req.headers()) {
            return Ok(e.into_response());
        }
        let websocket = is_websocket_upgrade(&req);
        if websocket && self.slots.take_live(&slot) == LiveSlot::Full {
            return Ok(ApiError::Unavailable(format!(
                "{} WebSocket clients are connected, the most [http] max_live_clients allows: \
                 retry later",
                self.slots.max_live()
            ))
            .into_response());
        }
        let mut req = req.map(Body::new);
        req.extensions_mut().insert(ConnectInfo(peer));
        let mut router = self.router.clone();
        let answer = tokio::time::timeout(self.request_timeout, router.call(req)).await;
        let response = match answer {
            Ok(Ok(r)) => r,
            Ok(Err(never)) => match never {},
            Err(_) => ApiError::Unavailable(format!(
                "the request was not answered within {:?} ([http] idle_timeout_s)",
                self.request_timeout
            ))
            .into_response(),
        };
        if websocket && response.status() != StatusCode::SWITCHING_PROTOCOLS {
            self.slots.release_live(&slot);
        }
        if let Some(&HoldBack(hold)) = response.extensions().get::<HoldBack>() {
            // Held back with the connection idle: it may be closed to make room meanwhile.
            drop(in_flight);
            tokio::time::sleep(hold).await;
        }
        Ok(response)
    }
}
