//! An API's finished router, the same for a station and the netem relay: its documented
//! routes, the 404 that points at the OpenAPI document, the handlers' state, and CORS.

use crate::cors::cors_layer;
use crate::error::ApiError;
use crate::openapi::DocumentedRouter;
use axum::Router;

/// The router of `routes` with `state`, the [`not_found`] fallback and CORS, ready to
/// [`serve`](crate::serve).
pub fn finish<S: Clone + Send + Sync + 'static>(routes: DocumentedRouter<S>, state: S) -> Router {
    let (router, _) = routes.into_parts();
    router
        .fallback(not_found)
        .with_state(state)
        .layer(cors_layer())
}

/// 404 for a path no route serves, naming where the list is.
pub async fn not_found() -> ApiError {
    ApiError::NotFound("no such endpoint: see GET /api/openapi.json for the list".into())
}
