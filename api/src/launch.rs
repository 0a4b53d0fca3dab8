//! Starting a station's HTTP API, the same for `master-station` and `slave-station`: with
//! `listen` an address, the loop's side is made before the control loop starts ([`plan`])
//! and the server afterwards ([`Pending::start`]) on a thread of its own (`master-http`,
//! `slave-http`) at the `[http] nice` priority, so that the API's work yields the CPU to the
//! loops; with `off`, neither.

use crate::access::Origin;
use crate::history_limits::HistoryLimits;
use crate::http_section::{HttpKeyError, HttpSection, StationDefaults};
use crate::limits::ServeOptions;
use crate::publish::Feed;
use crate::server::{serve_in_thread, HttpListen, ServeError, ThreadServer};
use crate::station::{router, StationControl, StationState};
use crate::token::{ApiToken, TokenError};
use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A station's API server still to start: where, what it serves, where its commands go,
/// the token file and the limits.
pub struct Pending {
    thread_name: String,
    addr: SocketAddr,
    feed: Feed,
    control: Arc<dyn StationControl>,
    token_file: Option<PathBuf>,
    options: ServeOptions,
    history: HistoryLimits,
    allowed_origins: Vec<Origin>,
}

/// With `[http] listen` an address: the loop's side `new` makes and the server still to
/// start (serving the feed `new` returns, its commands to `control`); with `off`: neither.
/// The section is validated first; the error names the key.
pub fn plan<S: StationDefaults, L>(
    http: &HttpSection<S>,
    control: Arc<dyn StationControl>,
    new: impl FnOnce() -> (L, Feed),
) -> Result<(Option<L>, Option<Pending>), HttpKeyError> {
    http.validate()?;
    Ok(match http.listen()? {
        HttpListen::At(addr) => {
            let (loop_side, feed) = new();
            let pending = Pending {
                thread_name: format!("{}-http", S::NAME),
                addr,
                feed,
                control,
                token_file: http.token_file.clone(),
                options: http.serve_options(),
                history: http.history_limits(),
                allowed_origins: http.allowed_origins.clone(),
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
    /// else generated and printed once on stdout), binds and serves the station's API on its
    /// own thread until `shutdown` (or the drop of the returned server). The error names the
    /// address on a failed bind.
    pub fn start(
        self,
        token_flag: Option<&Path>,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> Result<ThreadServer, StartError> {
        let token = ApiToken::resolve_from_env(token_flag, self.token_file.as_deref())?;
        let state = StationState {
            feed: self.feed,
            control: self.control,
            token: Arc::new(token.clone()),
            history: Arc::new(self.history),
            allowed_origins: Arc::from(self.allowed_origins),
        };
        let server = serve_in_thread(
            &self.thread_name,
            self.addr,
            router(state),
            &self.options,
            shutdown,
        )?;
        token.announce_if_generated();
        Ok(server)
    }
}
