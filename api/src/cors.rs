//! The CORS rules: only the origins of `[http] allowed_origins` get CORS headers (the origin
//! itself echoed in `Access-Control-Allow-Origin`, with `Vary: Origin`); their preflights
//! allow `GET, POST, PUT` with the `authorization` and `content-type` headers (the dashboard
//! served by the master calls the slave's and the netem relay's APIs cross-origin). Every
//! other origin is refused before the routes ([`crate::access`]); a page of the server's own
//! origin needs no CORS.

use crate::access::Origin;
use axum::http::{header, HeaderValue, Method};
use tower_http::cors::{AllowOrigin, CorsLayer};

/// The layer a served router is wrapped in, for `allowed` origins.
pub fn cors_layer(allowed: &[Origin]) -> CorsLayer {
    let origins: Vec<HeaderValue> = allowed
        .iter()
        .filter_map(|o| HeaderValue::from_str(&o.to_string()).ok())
        .collect();
    CorsLayer::new()
        .allow_origin(AllowOrigin::list(origins))
        .allow_methods([Method::GET, Method::POST, Method::PUT])
        .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
}
