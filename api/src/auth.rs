//! The bearer-token check of the mutating endpoints, in constant time.

use crate::error::ApiError;
use crate::token::ApiToken;
use axum::http::{header, HeaderMap};

/// Compares two byte strings in time that depends only on their lengths.
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let diff = a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y));
    // black_box keeps the optimiser from turning the fold into an early exit.
    std::hint::black_box(diff) == 0
}

/// `Ok` when `headers` carry `Authorization: Bearer <token>`; a 401 [`ApiError`] otherwise,
/// saying what was missing (never echoing what was sent).
pub fn check_bearer(headers: &HeaderMap, token: &ApiToken) -> Result<(), ApiError> {
    let Some(value) = headers.get(header::AUTHORIZATION) else {
        return Err(ApiError::Unauthorized(
            "missing Authorization header: expected `Authorization: Bearer <token>`".into(),
        ));
    };
    let value = value.as_bytes();
    let Some(given) = value
        .strip_prefix(b"Bearer ")
        .or_else(|| value.strip_prefix(b"bearer "))
    else {
        return Err(ApiError::Unauthorized(
            "the Authorization header is not a bearer token: expected `Bearer <token>`".into(),
        ));
    };
    if constant_time_eq(given.trim_ascii(), token.expose().as_bytes()) {
        Ok(())
    } else {
        Err(ApiError::Unauthorized("wrong API token".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::token::TokenSource;
    use axum::http::HeaderValue;

    fn headers(auth: Option<&str>) -> HeaderMap {
        let mut h = HeaderMap::new();
        if let Some(a) = auth {
            h.insert(header::AUTHORIZATION, HeaderValue::from_str(a).unwrap());
        }
        h
    }

    #[test]
    fn only_the_right_bearer_token_passes() {
        let t = ApiToken::new("abc123-long-enough-token", TokenSource::Env).unwrap();
        assert!(check_bearer(&headers(Some("Bearer abc123-long-enough-token")), &t).is_ok());
        for bad in [
            None,
            Some("Bearer abc124-long-enough-token"),
            Some("Bearer abc123-long-enough-toke"),
            Some("abc123-long-enough-token"),
            Some("Basic abc123-long-enough-token"),
        ] {
            let e = check_bearer(&headers(bad), &t).unwrap_err();
            assert_eq!(e.status(), 401, "{bad:?}");
            assert!(
                !e.to_string().contains("abc12"),
                "the message echoes a token: {e}"
            );
        }
    }

    #[test]
    fn constant_time_eq_compares_bytes() {
        assert!(constant_time_eq(b"", b""));
        assert!(constant_time_eq(b"xyz", b"xyz"));
        assert!(!constant_time_eq(b"xyz", b"xyy"));
        assert!(!constant_time_eq(b"xyz", b"xy"));
    }
}
