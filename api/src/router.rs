//! An API's finished router, the same for a station and the netem relay: its documented
//! routes, the 404 that points at the OpenAPI document, the 405 (with axum's `Allow` header)
//! as the same JSON error, and the handlers' state. The server
//! ([`crate::serve`]) adds the CORS layer of the configured origins and the checks every
//! request passes first.

use crate::error::ApiError;
use crate::openapi::DocumentedRouter;
use axum::Router;

/// The router of `routes` with `state` and the [`not_found`] fallback, ready to
/// [`serve`](crate::serve).
pub fn finish<S: Clone + Send + Sync + 'static>(routes: DocumentedRouter<S>, state: S) -> Router {
    let (router, _) = routes.into_parts();
    router
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .with_state(state)
}

/// 404 for a path no route serves, naming where the list is.
pub async fn not_found() -> ApiError {
    ApiError::NotFound("no such endpoint: see GET /api/openapi.json for the list".into())
}

/// 405 for a method the path does not take, as every error: `{"error": ...}` (axum adds the
/// `Allow` header).
pub async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> ApiError {
    ApiError::MethodNotAllowed(format!(
        "{method} {}: not a method of this path (see the Allow header, or GET \
         /api/openapi.json)",
        uri.path()
    ))
}
