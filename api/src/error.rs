//! The API's error type: each variant an HTTP status, answered as `{"error": "..."}`.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use std::time::Duration;
use utoipa::ToSchema;

/// Why a request failed; the message is what the client reads.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ApiError {
    /// 400: the body, query or path names a bad value (the message says which and what was
    /// expected).
    #[error("{0}")]
    BadRequest(String),
    /// 401: no `Authorization: Bearer` header, or the wrong token.
    #[error("{0}")]
    Unauthorized(String),
    /// 403: the request came from a page or through a name this server does not serve: its
    /// `Origin` is neither the server's own nor one of `[http] allowed_origins`, or its
    /// `Host` is neither one of the server's addresses nor one of `[http] allowed_hosts`
    /// (DNS rebinding).
    #[error("{0}")]
    Forbidden(String),
    /// 404: no such resource.
    #[error("{0}")]
    NotFound(String),
    /// 405: the path exists, the method does not (the `Allow` header lists those that do).
    #[error("{0}")]
    MethodNotAllowed(String),
    /// 409: the request conflicts with how the station works (e.g. the slave's mode is the
    /// master's to choose).
    #[error("{0}")]
    Conflict(String),
    /// 429: this client asked too often (`/api/history`'s per-client rate); it may ask again
    /// after `retry_after` (the `Retry-After` header, whole seconds rounded up). The server
    /// holds the answer back by up to [`HoldBack::MAX`] ([`HoldBack`]).
    #[error("{message}")]
    TooManyRequests {
        /// What was refused and the limit.
        message: String,
        /// Until a request would be taken.
        retry_after: Duration,
    },
    /// 426: `GET /api/live` without a WebSocket upgrade the server can take.
    #[error("{0}")]
    UpgradeRequired(String),
    /// 503: the server cannot take the request now (the loop's command queue is full, every
    /// connection or WebSocket slot is busy); retrying later may succeed.
    #[error("{0}")]
    Unavailable(String),
}

impl ApiError {
    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) => StatusCode::FORBIDDEN,
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::MethodNotAllowed(_) => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::Conflict(_) => StatusCode::CONFLICT,
            ApiError::TooManyRequests { .. } => StatusCode::TOO_MANY_REQUESTS,
            ApiError::UpgradeRequired(_) => StatusCode::UPGRADE_REQUIRED,
            ApiError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
        }
    }

    /// 503 for a command the control loop's full command queue could not take.
    pub fn queue_full() -> Self {
        ApiError::Unavailable("the control loop's command queue is full: retry in a moment".into())
    }
}

/// On a response: the server sends it only after this long, with the connection counted idle
/// meanwhile (so it can still be closed to make room, [`crate::slots`]). A client that ignores
/// `Retry-After` and asks again at once then asks about once a second per connection instead
/// of as fast as it can, and its refusals cost the server next to nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HoldBack(pub Duration);

impl HoldBack {
    /// The longest hold.
    pub const MAX: Duration = Duration::from_secs(1);
}

/// The JSON body of every error response.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, serde::Deserialize, ToSchema)]
pub struct ErrorBody {
    /// What went wrong, naming the bad value and what was expected.
    pub error: String,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        let mut response = (
            status,
            Json(ErrorBody {
                error: self.to_string(),
            }),
        )
            .into_response();
        if let ApiError::TooManyRequests { retry_after, .. } = self {
            let whole_s = retry_after.as_secs_f64().ceil().max(1.0) as u64;
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(whole_s));
            response
                .extensions_mut()
                .insert(HoldBack(retry_after.min(HoldBack::MAX)));
        }
        response
    }
}
