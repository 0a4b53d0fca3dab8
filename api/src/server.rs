//! Binding and serving: the `--http ADDR|off` setting, and [`serve`], which binds, logs
//! `http api listening on ADDR` (the demo parses that line) and serves a router on the
//! current tokio runtime — or [`serve_in_thread`] on a thread and runtime of its own, at a
//! lower priority than the control loops.
//!
//! The accept loop is the crate's own, over hyper's HTTP/1 connection, so that nothing a
//! client does can exhaust the process (docs/API.md#limits): each connection takes a slot of
//! [`Slots`] (at the cap the longest-idle connection is closed to make room, and when every
//! slot is busy the newcomer gets a `503` and is closed), a request's head must arrive
//! within `header_read_timeout`, a connection that moves no byte for `idle_timeout` is
//! closed ([`ConnIo`]), and an accept error (the process out of descriptors) is waited out,
//! never fatal. Every request passes the [`Gate`] (Host and Origin checks, the WebSocket cap)
//! before the router, which is wrapped in the CORS layer of the configured origins.

use crate::access::Access;
use crate::conn_io::ConnIo;
use crate::cors::cors_layer;
use crate::gate::Gate;
use crate::limits::ServeOptions;
use crate::slots::Slots;
use axum::extract::DefaultBodyLimit;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::fmt;
use std::future::Future;
use std::net::SocketAddr;
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;
use tokio::sync::watch;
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

/// Time the connections get to finish after the shutdown future completed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(1);
/// How long a refused connection's `503` may take to write.
const REFUSAL_WRITE: Duration = Duration::from_secs(1);
/// Refusals being written at once; beyond, a refused connection is closed without a word.
const MAX_REFUSALS: usize = 16;
/// Request bodies above this are refused (the API's bodies are a few hundred bytes).
const MAX_BODY_BYTES: usize = 64 * 1024;
/// hyper's read buffer per connection (its minimum is 8 KiB): bounds a request head.
const MAX_BUF_BYTES: usize = 64 * 1024;
/// After an accept error (no descriptor left), the wait before accepting again.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(50);

/// Binds `addr`, logs `http api listening on ADDR` (and [`exposure_warning`]'s warning when
/// the address is not a loopback one) and serves `router` with `options` on a spawned task
/// until `shutdown` completes. Must be called inside a tokio runtime.
pub async fn serve(
    addr: SocketAddr,
    router: Router,
    options: &ServeOptions,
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
    let router = router
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .layer(cors_layer(&options.access.allowed_origins));
    let gate = Arc::new(Gate {
        router,
        access: Arc::new(Access::new(bound, options.access.clone())),
        slots: Slots::new(options.max_connections, options.max_live_clients),
        request_timeout: options.idle_timeout,
    });
    let task = tokio::spawn(accept_loop(listener, gate, options.clone(), shutdown));
    Ok(Server { addr: bound, task })
}

async fn accept_loop(
    listener: tokio::net::TcpListener,
    gate: Arc<Gate>,
    options: ServeOptions,
    shutdown: impl Future<Output = ()> + Send + 'static,
) {
    let (stop_tx, stop_rx) = watch::channel(false);
    let refusals = Arc::new(AtomicUsize::new(0));
    let mut last_warning: Option<Instant> = None;
    tokio::pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            () = &mut shutdown => break,
            r = listener.accept() => r,
        };
        match accepted {
            Ok((stream, peer)) => {
                let _ = stream.set_nodelay(true);
                match gate.slots.admit() {
                    Some(slot) => {
                        let io = ConnIo::new(stream, slot, options.idle_timeout);
                        tokio::spawn(serve_connection(
                            io,
                            peer,
                            Arc::clone(&gate),
                            options.header_read_timeout,
                            stop_rx.clone(),
                        ));
                    }
                    None => refuse_full(stream, gate.slots.max(), &refusals),
                }
            }
            Err(e) => {
                // Out of descriptors (EMFILE, ENFILE) or a connection reset before it was
                // taken: never fatal. Said at most once a second.
                if last_warning.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
                    warn!("http api: accept failed: {e}; accepting again in {ACCEPT_BACKOFF:?}");
                    last_warning = Some(Instant::now());
                }
                tokio::time::sleep(ACCEPT_BACKOFF).await;
            }
        }
    }
    drop(listener);
    drop(stop_rx);
    let _ = stop_tx.send(true);
    // The connections close on the signal (within SHUTDOWN_GRACE); wait for the last.
    stop_tx.closed().await;
}

/// Serves one connection until it ends, is evicted to make room, or the server stops.
async fn serve_connection(
    io: ConnIo,
    peer: SocketAddr,
    gate: Arc<Gate>,
    header_read_timeout: Duration,
    mut stop: watch::Receiver<bool>,
) {
    let slot = Arc::clone(io.slot().state());
    let service = {
        let slot = Arc::clone(&slot);
        hyper::service::service_fn(move |req| {
            let gate = Arc::clone(&gate);
            let slot = Arc::clone(&slot);
            async move { gate.handle(slot, peer, req).await }
        })
    };
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(header_read_timeout)
        .max_buf_size(MAX_BUF_BYTES)
        .keep_alive(true);
    let conn = http
        .serve_connection(TokioIo::new(io), service)
        .with_upgrades();
    tokio::pin!(conn);
    let stopping = async move {
        let _ = stop.wait_for(|s| *s).await;
    };
    tokio::select! {
        _ = conn.as_mut() => {}
        () = slot.evicted() => {}
        () = stopping => {
            conn.as_mut().graceful_shutdown();
            let _ = tokio::time::timeout(SHUTDOWN_GRACE, conn).await;
        }
    }
}

/// Answers a connection no slot is left for with a `503` and closes it, on a task of its
/// own (at most [`MAX_REFUSALS`] at once; beyond, the connection is just closed).
fn refuse_full(mut stream: tokio::net::TcpStream, max: usize, refusals: &Arc<AtomicUsize>) {
    if refusals.fetch_add(1, Ordering::AcqRel) >= MAX_REFUSALS {
        refusals.fetch_sub(1, Ordering::AcqRel);
        return;
    }
    let refusals = Arc::clone(refusals);
    tokio::spawn(async move {
        let body = serde_json::to_string(&crate::error::ErrorBody {
            error: format!(
                "all {max} connections ([http] max_connections) are busy with requests: retry \
                 in a moment"
            ),
        })
        .unwrap_or_default();
        let head = format!(
            "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\n\
             content-length: {}\r\nretry-after: 1\r\nconnection: close\r\n\r\n",
            body.len()
        );
        let write = async {
            stream.write_all(head.as_bytes()).await?;
            stream.write_all(body.as_bytes()).await?;
            stream.shutdown().await
        };
        let _ = tokio::time::timeout(REFUSAL_WRITE, write).await;
        refusals.fetch_sub(1, Ordering::AcqRel);
    });
}

/// A server on a thread and single-threaded runtime of its own, at nice
/// [`ServeOptions::nice`]; it stops when dropped or when its shutdown future completes.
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

/// Gives the calling thread the server's nice value (Linux); a failure is logged, not fatal.
fn lower_priority(nice: i8) {
    if nice == 0 {
        return;
    }
    #[cfg(unix)]
    if let Err(e) = teleop_deadline::set_current_thread_nice(nice) {
        warn!("http api: cannot lower the server thread's priority to nice {nice}: {e}");
    }
}

/// [`serve`] on a new thread named `name` with a single-threaded runtime of its own, at nice
/// `options.nice` (so that the API's work yields the CPU to the control loops): returns once
/// bound (or with the bind error). The server stops when `shutdown` completes or the
/// returned [`ThreadServer`] is dropped.
pub fn serve_in_thread(
    name: &str,
    addr: SocketAddr,
    router: Router,
    options: &ServeOptions,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<ThreadServer, ServeError> {
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<SocketAddr, ServeError>>();
    let options = options.clone();
    let thread = std::thread::Builder::new()
        .name(name.to_owned())
        .spawn(move || {
            lower_priority(options.nice);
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
                let stop = async move {
                    tokio::select! {
                        _ = stop_rx => {}
                        () = shutdown => {}
                    }
                };
                match serve(addr, router, &options, stop).await {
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
        let o = ServeOptions::default();
        let never = std::future::pending::<()>;
        let first = serve_in_thread(
            "t1",
            "127.0.0.1:0".parse().unwrap(),
            Router::new(),
            &o,
            never(),
        )
        .unwrap();
        let e = serve_in_thread("t2", first.addr, Router::new(), &o, never()).unwrap_err();
        assert!(e.to_string().contains(&first.addr.to_string()), "{e}");
    }
}
