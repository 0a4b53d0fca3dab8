//! Binding and serving: the `--http ADDR|off` setting, and [`serve`], which binds, logs
//! `http api listening on ADDR` (the demo parses that line) and serves a router on the
//! current tokio runtime — or [`serve_in_thread`] on a runtime of its own, for a program
//! without tokio.

use axum::Router;
use std::fmt;
use std::future::Future;
use std::net::SocketAddr;
use std::str::FromStr;
use tokio::task::JoinHandle;
use tracing::{info, warn};

/// The master station's default address.
pub const MASTER_DEFAULT: &str = "127.0.0.1:7080";
/// The slave station's default address.
pub const SLAVE_DEFAULT: &str = "127.0.0.1:7081";
/// The netem relay's default address.
pub const NETEM_DEFAULT: &str = "127.0.0.1:7082";

/// Where to serve the API: an `ip:port` (port 0: any free port) or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HttpListen {
    /// No HTTP server.
    Off,
    /// Bind here.
    At(SocketAddr),
}

/// A `--http` / `listen` value that is neither `off` nor `ip:port`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("HTTP listen address {0:?}: expected ip:port (e.g. 127.0.0.1:7080; port 0 = any free port) or \"off\"")]
pub struct ParseListenError(pub String);

impl FromStr for HttpListen {
    type Err = ParseListenError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("off") {
            return Ok(HttpListen::Off);
        }
        t.parse()
            .map(HttpListen::At)
            .map_err(|_| ParseListenError(s.to_owned()))
    }
}

impl fmt::Display for HttpListen {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HttpListen::Off => f.write_str("off"),
            HttpListen::At(a) => write!(f, "{a}"),
        }
    }
}

/// The server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Binding failed (address in use, not local, no permission).
    #[error("cannot bind the HTTP API to {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The thread or runtime of [`serve_in_thread`] could not start.
    #[error("cannot start the HTTP API thread: {0}")]
    Thread(std::io::Error),
}

/// A running server on the caller's runtime.
#[derive(Debug)]
pub struct Server {
    /// The address actually bound.
    pub addr: SocketAddr,
    /// The serving task; it ends when the shutdown future completes.
    pub task: JoinHandle<()>,
}

/// What to warn about an API bound to `addr`: nothing on a loopback address; on any other
/// (0.0.0.0 and [::] included), that it is reachable from other hosts without TLS.
pub fn exposure_warning(addr: SocketAddr) -> Option<String> {
    if addr.ip().to_canonical().is_loopback() {
        return None;
    }
    Some(format!(
        "THE HTTP API AT {addr} IS REACHABLE FROM OTHER HOSTS, WITHOUT TLS: anyone who can reach \
         it reads the status and metrics, and the bearer token of every command crosses the \
         network in clear text; bind 127.0.0.1 and reach it through an SSH tunnel or a TLS \
         reverse proxy (docs/DEPLOY.md)"
    ))
}

/// Binds `addr`, logs `http api listening on ADDR` (and [`exposure_warning`]'s warning when
/// the address is not a loopback one) and serves `router` on a spawned task until `shutdown`
/// completes. Must be called inside a tokio runtime.
pub async fn serve(
    addr: SocketAddr,
    router: Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<Server, ServeError> {
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| ServeError::Bind { addr, source })?;
    let bound = listener
        .local_addr()
        .map_err(|source| ServeError::Bind { addr, source })?;
    info!("http api listening on {bound}");
    if let Some(warning) = exposure_warning(bound) {
        warn!("{warning}");
    }
    let task = tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, router)
            .with_graceful_shutdown(shutdown)
            .await
        {
            warn!("http api stopped: {e}");
        }
    });
    Ok(Server { addr: bound, task })
}

/// A server on a thread and single-threaded runtime of its own; it stops when dropped.
#[derive(Debug)]
pub struct ThreadServer {
    /// The address actually bound.
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for ThreadServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// [`serve`] on a new thread named `name` with its own runtime, for programs without tokio:
/// returns once bound (or with the bind error).
pub fn serve_in_thread(
    name: &str,
    addr: SocketAddr,
    router: Router,
) -> Result<ThreadServer, ServeError> {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<SocketAddr, ServeError>>();
    let thread = std::thread::Builder::new()
        .name(name.to_owned())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    let _ = ready_tx.send(Err(ServeError::Thread(e)));
                    return;
                }
            };
            rt.block_on(async move {
                let shutdown = async move {
                    let _ = stop_rx.await;
                };
                match serve(addr, router, shutdown).await {
                    Ok(server) => {
                        let _ = ready_tx.send(Ok(server.addr));
                        let _ = server.task.await;
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                }
            });
        })
        .map_err(ServeError::Thread)?;
    let bound = ready_rx.recv().unwrap_or_else(|_| {
        Err(ServeError::Thread(std::io::Error::other(
            "the HTTP API thread ended before binding",
        )))
    })?;
    Ok(ThreadServer {
        addr: bound,
        stop: Some(stop_tx),
        thread: Some(thread),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_values_parse_or_are_named() {
        assert_eq!("off".parse::<HttpListen>(), Ok(HttpListen::Off));
        assert_eq!(
            "127.0.0.1:0".parse::<HttpListen>(),
            Ok(HttpListen::At("127.0.0.1:0".parse().unwrap()))
        );
        let e = "localhost".parse::<HttpListen>().unwrap_err().to_string();
        assert!(
            e.contains("\"localhost\"") && e.contains("expected ip:port"),
            "{e}"
        );
        for d in [MASTER_DEFAULT, SLAVE_DEFAULT, NETEM_DEFAULT] {
            assert!(matches!(d.parse::<HttpListen>(), Ok(HttpListen::At(_))));
        }
    }

    #[test]
    fn only_a_loopback_bind_goes_without_a_warning() {
        for quiet in [
            "127.0.0.1:7080",
            "127.1.2.3:1",
            "[::1]:7080",
            "[::ffff:127.0.0.1]:1",
        ] {
            assert_eq!(exposure_warning(quiet.parse().unwrap()), None, "{quiet}");
        }
        for loud in [
            "0.0.0.0:7080",
            "[::]:7081",
            "192.168.1.5:7082",
            "[fe80::1]:1",
        ] {
            let w = exposure_warning(loud.parse().unwrap()).unwrap_or_default();
            assert!(
                w.contains(loud) && w.contains("WITHOUT TLS") && w.contains("127.0.0.1"),
                "{loud}: {w}"
            );
        }
    }

    #[test]
    fn a_taken_port_is_an_error_naming_the_address() {
        let first = serve_in_thread("t1", "127.0.0.1:0".parse().unwrap(), Router::new()).unwrap();
        let e = serve_in_thread("t2", first.addr, Router::new()).unwrap_err();
        assert!(e.to_string().contains(&first.addr.to_string()), "{e}");
    }
}
