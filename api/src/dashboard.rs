//! The dashboard's files, embedded in the binary: `GET /` is `index.html`, and
//! `GET /dashboard/{file}` any of [`FILES`] (with its content type).

use axum::extract::Path;
use axum::http::header;
use axum::response::{IntoResponse, Response};

use crate::error::ApiError;

/// Every embedded file: its path under `dashboard/`, content type and bytes.
pub const FILES: &[(&str, &str, &[u8])] = &[
    (
        "index.html",
        "text/html; charset=utf-8",
        include_bytes!("../../dashboard/index.html"),
    ),
    (
        "app.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../dashboard/app.js"),
    ),
    (
        "style.css",
        "text/css; charset=utf-8",
        include_bytes!("../../dashboard/style.css"),
    ),
    (
        "vendor/uPlot.iife.min.js",
        "text/javascript; charset=utf-8",
        include_bytes!("../../dashboard/vendor/uPlot.iife.min.js"),
    ),
    (
        "vendor/uPlot.min.css",
        "text/css; charset=utf-8",
        include_bytes!("../../dashboard/vendor/uPlot.min.css"),
    ),
];

/// The file at `path` (relative to `dashboard/`), if embedded.
pub fn file(path: &str) -> Option<(&'static str, &'static [u8])> {
    FILES
        .iter()
        .find(|(p, _, _)| *p == path)
        .map(|(_, t, b)| (*t, *b))
}

fn respond(path: &str) -> Result<Response, ApiError> {
    let (content_type, bytes) = file(path).ok_or_else(|| {
        let names: Vec<&str> = FILES.iter().map(|f| f.0).collect();
        ApiError::NotFound(format!(
            "no dashboard file {path:?}: expected one of {}",
            names.join(", ")
        ))
    })?;
    Ok((
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        bytes,
    )
        .into_response())
}

/// The dashboard page.
#[utoipa::path(
    get,
    path = "/",
    tag = "dashboard",
    responses((status = 200, description = "The dashboard page", content_type = "text/html"))
)]
pub async fn index() -> Result<Response, ApiError> {
    respond("index.html")
}

/// One dashboard file (`app.js`, `style.css`, `vendor/uPlot.iife.min.js`, ...).
#[utoipa::path(
    get,
    path = "/dashboard/{file}",
    tag = "dashboard",
    params(("file" = String, Path, description = "A path under dashboard/, e.g. vendor/uPlot.min.css")),
    responses(
        (status = 200, description = "The file, with its content type"),
        (status = 404, description = "No such file", body = crate::error::ErrorBody)
    )
)]
pub async fn asset(Path(file): Path<String>) -> Result<Response, ApiError> {
    respond(&file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_is_embedded_with_a_content_type() {
        for (path, content_type, bytes) in FILES {
            assert!(!bytes.is_empty(), "{path} is empty");
            let ext = path.rsplit('.').next().unwrap();
            let expected = match ext {
                "html" => "text/html",
                "js" => "text/javascript",
                "css" => "text/css",
                other => panic!("unexpected extension {other}"),
            };
            assert!(content_type.starts_with(expected), "{path}: {content_type}");
        }
        assert!(file("index.html").is_some());
        assert!(file("../Cargo.toml").is_none());
    }
}
