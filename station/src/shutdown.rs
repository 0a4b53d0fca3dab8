//! One stop flag for a whole station: set by Ctrl-C, SIGTERM or the end of `--duration-s`,
//! read by the loop thread (an atomic load per tick) and awaited by the network tasks.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tracing::info;

/// A cheap-to-clone stop flag.
#[derive(Debug, Clone)]
pub struct Shutdown {
    flag: Arc<AtomicBool>,
    tx: Arc<watch::Sender<bool>>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Shutdown::new()
    }
}

impl Shutdown {
    /// A flag not yet set.
    pub fn new() -> Self {
        Shutdown {
            flag: Arc::new(AtomicBool::new(false)),
            tx: Arc::new(watch::Sender::new(false)),
        }
    }

    /// Sets the flag and wakes every waiter. Idempotent.
    pub fn trigger(&self) {
        self.flag.store(true, Ordering::Relaxed);
        self.tx.send_replace(true);
    }

    /// Whether the flag is set (non-blocking; for loop threads).
    pub fn is_triggered(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Runs `body` on a named thread (a station's control loop). When it returns — done, or
    /// with an error, which is logged — the flag is set, so the whole station stops with it.
    pub fn spawn_loop<F>(
        &self,
        name: &str,
        body: F,
    ) -> std::io::Result<std::thread::JoinHandle<anyhow::Result<()>>>
    where
        F: FnOnce() -> anyhow::Result<()> + Send + 'static,
    {
        let shutdown = self.clone();
        let label = name.to_string();
        std::thread::Builder::new()
            .name(label.clone())
            .spawn(move || {
                let result = body();
                if let Err(e) = &result {
                    tracing::warn!("{label} stopped: {e:#}");
                }
                shutdown.trigger();
                result
            })
    }

    /// Waits until the flag is set.
    pub async fn wait(&self) {
        let mut rx = self.tx.subscribe();
        // Err only if the sender were dropped, which `self` prevents.
        let _ = rx.wait_for(|stopped| *stopped).await;
    }

    /// Sets the loop's flag from the signal handler itself on SIGINT and SIGTERM, so the loop
    /// thread sees a stop on its next tick without waiting for a runtime thread to be
    /// scheduled (the master's stop ramp starts within a tick of the signal, however loaded
    /// the machine). The waiters are still woken by [`Shutdown::on_signal_or_after`].
    pub fn set_on_signals(&self) -> std::io::Result<()> {
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, Arc::clone(&self.flag))?;
        }
        Ok(())
    }

    /// Waits for Ctrl-C, SIGTERM, `run_for` (if given) or another trigger, whichever comes
    /// first, logs which, and sets the flag.
    pub async fn on_signal_or_after(&self, run_for: Option<Duration>) {
        let duration = async {
            match run_for {
                Some(d) => tokio::time::sleep(d).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            r = tokio::signal::ctrl_c() => match r {
                Ok(()) => info!("interrupted (Ctrl-C): stopping"),
                Err(e) => info!("cannot watch for Ctrl-C ({e}): stopping"),
            },
            () = terminated() => info!("terminated (SIGTERM): stopping"),
            () = duration => info!(
                duration_s = run_for.map_or(0.0, |d| d.as_secs_f64()),
                "run duration reached: stopping"
            ),
            () = self.wait() => {}
        }
        self.trigger();
    }
}

#[cfg(unix)]
async fn terminated() {
    use tokio::signal::unix::{signal, SignalKind};
    match signal(SignalKind::terminate()) {
        Ok(mut s) => {
            s.recv().await;
        }
        Err(_) => std::future::pending().await,
    }
}

#[cfg(not(unix))]
async fn terminated() {
    std::future::pending().await
}
