//! Starting a station's HTTP API, the same for `master-station` and `slave-station`: with
//! `listen` an address, the loop's side is made before the control loop starts ([`plan`])
//! and the server once the station's tokio runtime exists ([`Pending::start`]); with `off`,
//! neither.

use crate::http_section::{HttpSection, ListenKeyError, StationDefaults};
use crate::publish::Feed;
use crate::server::{serve, HttpListen, ServeError, Server};
use crate::station::{router, StationControl, StationState};
use crate::token::{ApiToken, TokenError};
use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A station's API server still to start: where, what it serves, where its commands go,
/// and the token file.
pub struct Pending {
    addr: SocketAddr,
    feed: Feed,
    control: Arc<dyn StationControl>,
    token_file: Option<PathBuf>,
}

/// With `[http] listen` an address: the loop's side `new` makes and the server still to
/// start (serving the feed `new` returns, its commands to `control`); with `off`: neither.
/// The error names the key.
pub fn plan<S: StationDefaults, L>(
    http: &HttpSection<S>,
    control: Arc<dyn StationControl>,
    new: impl FnOnce() -> (L, Feed),
) -> Result<(Option<L>, Option<Pending>), ListenKeyError> {
    Ok(match http.listen()? {
        HttpListen::At(addr) => {
            let (loop_side, feed) = new();
            let pending = Pending {
                addr,
                feed,
                control,
                token_file: http.token_file.clone(),
            };
            (Some(loop_side), Some(pending))
        }
        HttpListen::Off => (None, None),
    })
}

/// The station's API could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// No usable token.
    #[error(transparent)]
    Token(#[from] TokenError),
    /// The server could not bind.
    #[error(transparent)]
    Serve(#[from] ServeError),
}

impl Pending {
    /// Resolves the token (`token_flag`, else `$TELEOP_API_TOKEN`, else `[http] token_file`,
    /// else generated and printed once on stdout), binds and serves the station's API on
    /// `runtime` until `shutdown`. The error names the address on a failed bind.
    pub fn start(
        self,
        runtime: &tokio::runtime::Runtime,
        token_flag: Option<&Path>,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> Result<Server, StartError> {
        let token = ApiToken::resolve_from_env(token_flag, self.token_file.as_deref())?;
        let state = StationState {
            feed: self.feed,
            control: self.control,
            token: Arc::new(token.clone()),
        };
        let server = runtime.block_on(serve(self.addr, router(state), shutdown))?;
        token.announce_if_generated();
        Ok(server)
    }
}
