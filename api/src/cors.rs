//! The CORS rules: any origin may read; preflights allow `GET, POST, PUT` with the
//! `authorization` and `content-type` headers (the dashboard served by the master calls the
//! slave's and the netem relay's APIs cross-origin).

use axum::http::{header, Method};
use tower_http::cors::{AllowOrigin, CorsLayer};

/// The layer every router of the crate is wrapped in.
pub fn cors_layer() -> CorsLayer {
    CorsLayer::new()
        .allow_origin(AllowOrigin::any())
        .allow_methods([Method::GET, Method::POST, Method::PUT])
        .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
}
