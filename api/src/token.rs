//! The API token: where it comes from (a file, the environment, the TOML's `token_file`, or
//! generated) and a type that never shows it in a log.
//!
//! Order: `--api-token-file PATH` (the file's content, trimmed), else the environment
//! variable [`TOKEN_ENV`], else the configuration's `token_file`, else 32 random hex
//! characters from the OS, which the caller prints once on stdout with
//! [`ApiToken::announce_if_generated`] (never through `tracing`).
//!
//! A token must carry at least [`MIN_TOKEN_BITS`] (128) bits, as 16 random bytes do: a token
//! of hex digits only needs at least 32 of them (4 bits each), any other at least 22
//! characters (base64's 6 bits each). A shorter one is refused, naming where it came from.

use std::fmt;
use std::path::{Path, PathBuf};

/// The environment variable holding the token.
pub const TOKEN_ENV: &str = "TELEOP_API_TOKEN";

/// The least entropy a token must be able to carry, bits (16 random bytes).
pub const MIN_TOKEN_BITS: usize = 128;

/// The shortest token of hex digits only: [`MIN_TOKEN_BITS`] at 4 bits a character.
pub const MIN_HEX_TOKEN_CHARS: usize = MIN_TOKEN_BITS / 4;

/// The shortest other token: [`MIN_TOKEN_BITS`] at base64's 6 bits a character, rounded up.
pub const MIN_TOKEN_CHARS: usize = MIN_TOKEN_BITS.div_ceil(6);

/// Where the token came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenSource {
    /// A file (`--api-token-file` or the configuration's `token_file`).
    File(PathBuf),
    /// The environment variable [`TOKEN_ENV`].
    Env,
    /// Generated at start-up from OS randomness.
    Generated,
}

/// Why no token could be had.
#[derive(Debug, thiserror::Error)]
pub enum TokenError {
    /// The token file could not be read.
    #[error("cannot read the API token file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The token (file or environment) is empty or has characters that cannot go in a header.
    #[error("the API token from {origin} is unusable: expected 1 to 256 visible ASCII characters without spaces")]
    Invalid {
        /// Where it came from.
        origin: String,
    },
    /// The token is too short to carry [`MIN_TOKEN_BITS`] bits.
    #[error(
        "the API token from {origin} is too short ({chars} characters): a token must carry at \
         least 128 bits, that is at least 32 hex characters or 22 base64 characters (16 random \
         bytes; e.g. `openssl rand -hex 16`)"
    )]
    TooShort {
        /// Where it came from.
        origin: String,
        /// How many characters it has.
        chars: usize,
    },
    /// The OS gave no randomness.
    #[error("cannot generate an API token: no OS randomness ({0})")]
    Random(String),
}

/// The bearer token of the mutating endpoints. `Debug` and `Display` never show it.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiToken {
    secret: String,
    source: TokenSource,
}

impl fmt::Debug for ApiToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ApiToken(<redacted>, from {:?})", self.source)
    }
}

impl fmt::Display for ApiToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("<redacted>")
    }
}

fn valid(secret: &str) -> bool {
    (1..=256).contains(&secret.len()) && secret.bytes().all(|b| b.is_ascii_graphic())
}

/// Whether `secret` is long enough to carry [`MIN_TOKEN_BITS`]: [`MIN_HEX_TOKEN_CHARS`] if it
/// is all hex digits, else [`MIN_TOKEN_CHARS`].
fn long_enough(secret: &str) -> bool {
    let least = if secret.bytes().all(|b| b.is_ascii_hexdigit()) {
        MIN_HEX_TOKEN_CHARS
    } else {
        MIN_TOKEN_CHARS
    };
    secret.len() >= least
}

impl ApiToken {
    /// A token from a known string (trimmed); an error if empty, not header-safe or too
    /// short to carry [`MIN_TOKEN_BITS`] bits.
    pub fn new(secret: &str, source: TokenSource) -> Result<Self, TokenError> {
        let secret = secret.trim();
        let origin = || match &source {
            TokenSource::File(p) => p.display().to_string(),
            TokenSource::Env => format!("${TOKEN_ENV}"),
            TokenSource::Generated => "the generator".into(),
        };
        if !valid(secret) {
            return Err(TokenError::Invalid { origin: origin() });
        }
        if !long_enough(secret) {
            return Err(TokenError::TooShort {
                origin: origin(),
                chars: secret.len(),
            });
        }
        Ok(ApiToken {
            secret: secret.to_owned(),
            source,
        })
    }

    /// 32 hex characters (16 bytes) of OS randomness.
    pub fn generate() -> Result<Self, TokenError> {
        let mut bytes = [0u8; 16];
        getrandom::fill(&mut bytes).map_err(|e| TokenError::Random(e.to_string()))?;
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        ApiToken::new(&hex, TokenSource::Generated)
    }

    /// Reads a token file (content trimmed).
    pub fn from_file(path: &Path) -> Result<Self, TokenError> {
        let text = std::fs::read_to_string(path).map_err(|source| TokenError::Read {
            path: path.to_owned(),
            source,
        })?;
        ApiToken::new(&text, TokenSource::File(path.to_owned()))
    }

    /// The token by the documented order: `flag_file`, else `$TELEOP_API_TOKEN` (`env`),
    /// else `config_file`, else generated. `env` is passed in (normally
    /// `std::env::var(TOKEN_ENV).ok()`) so tests need not touch the process environment.
    pub fn resolve(
        flag_file: Option<&Path>,
        env: Option<&str>,
        config_file: Option<&Path>,
    ) -> Result<Self, TokenError> {
        if let Some(path) = flag_file {
            return ApiToken::from_file(path);
        }
        if let Some(value) = env {
            return ApiToken::new(value, TokenSource::Env);
        }
        if let Some(path) = config_file {
            return ApiToken::from_file(path);
        }
        ApiToken::generate()
    }

    /// [`ApiToken::resolve`] with the process environment.
    pub fn resolve_from_env(
        flag_file: Option<&Path>,
        config_file: Option<&Path>,
    ) -> Result<Self, TokenError> {
        let env = std::env::var(TOKEN_ENV).ok();
        ApiToken::resolve(flag_file, env.as_deref(), config_file)
    }

    /// Where it came from.
    pub fn source(&self) -> &TokenSource {
        &self.source
    }

    /// The secret itself: for the auth check and for printing a generated token once.
    pub fn expose(&self) -> &str {
        &self.secret
    }

    /// Prints `api token: <token>` on stdout (println, never a log line) if the token was
    /// generated; a token the operator supplied is not printed. Call once, at start-up.
    pub fn announce_if_generated(&self) {
        if self.source == TokenSource::Generated {
            use std::io::Write;
            let mut out = std::io::stdout().lock();
            // A closed stdout must not stop the station; the token is then unknown to all.
            let _ = writeln!(out, "api token: {}", self.secret);
            let _ = out.flush();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_tokens_are_32_hex_chars_and_differ() {
        let a = ApiToken::generate().unwrap();
        let b = ApiToken::generate().unwrap();
        assert_eq!(a.expose().len(), 32);
        assert!(a.expose().bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a.expose(), b.expose());
        assert_eq!(a.source(), &TokenSource::Generated);
    }

    #[test]
    fn the_order_is_flag_env_config_generated() {
        let dir = tempfile::tempdir().unwrap();
        let flag = dir.path().join("flag");
        let conf = dir.path().join("conf");
        std::fs::write(&flag, "from-flag-0123456789abcdef\n").unwrap();
        std::fs::write(&conf, "  from-config-0123456789abcdef  ").unwrap();
        let env = Some("from-env-0123456789abcdef");
        let t = ApiToken::resolve(Some(&flag), env, Some(&conf)).unwrap();
        assert_eq!(t.expose(), "from-flag-0123456789abcdef");
        let t = ApiToken::resolve(None, env, Some(&conf)).unwrap();
        assert_eq!(
            (t.expose(), t.source()),
            ("from-env-0123456789abcdef", &TokenSource::Env)
        );
        let t = ApiToken::resolve(None, None, Some(&conf)).unwrap();
        assert_eq!(t.expose(), "from-config-0123456789abcdef");
        let t = ApiToken::resolve(None, None, None).unwrap();
        assert_eq!(t.source(), &TokenSource::Generated);
    }

    #[test]
    fn bad_tokens_are_refused_naming_where_they_came_from() {
        let dir = tempfile::tempdir().unwrap();
        let empty = dir.path().join("empty");
        std::fs::write(&empty, "\n").unwrap();
        let e = ApiToken::resolve(Some(&empty), None, None).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = ApiToken::resolve(None, Some("two words"), None).unwrap_err();
        assert!(e.to_string().contains(TOKEN_ENV), "{e}");
        let missing = dir.path().join("missing");
        let e = ApiToken::resolve(Some(&missing), None, None).unwrap_err();
        assert!(e.to_string().contains("missing"), "{e}");
    }

    #[test]
    fn a_token_must_carry_128_bits() {
        // Issue 11: a one-character token was accepted.
        for short in [
            "x",
            "0123456789abcdef0123456789abcde",
            "short-but-not-hex-012",
        ] {
            let e = ApiToken::new(short, TokenSource::Env).unwrap_err();
            let msg = e.to_string();
            assert!(
                matches!(e, TokenError::TooShort { chars, .. } if chars == short.len()),
                "{short}: {msg}"
            );
            assert!(
                msg.contains("128 bits") && msg.contains(TOKEN_ENV) && msg.contains("32 hex"),
                "{msg}"
            );
        }
        for enough in [
            "0123456789abcdef0123456789abcdef",
            "ABCDEFabcdef0123456789ABCDEFabcd",
            "q83vEjRWeJq83vEjRWeJqw",
            "not-hex-but-twenty-two",
        ] {
            assert!(ApiToken::new(enough, TokenSource::Env).is_ok(), "{enough}");
        }
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("short");
        std::fs::write(&file, "abc123\n").unwrap();
        let e = ApiToken::from_file(&file).unwrap_err().to_string();
        assert!(e.contains("short") && e.contains("6 characters"), "{e}");
    }

    #[test]
    fn debug_and_display_hide_the_secret() {
        let t = ApiToken::new("s3cret-value-0123456789abcdef", TokenSource::Env).unwrap();
        assert!(!format!("{t:?}").contains("s3cret"));
        assert!(!format!("{t}").contains("s3cret"));
    }
}
