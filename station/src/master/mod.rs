//! The `master-station` program around the sans-IO core: the I/O half.
//!
//! | file | job |
//! |---|---|
//! | [`cli`] | the command line; flags override the file |
//! | [`config_file`] | the TOML file: `[network]`, `[log]`, `[station]`, `[devices]`, `[operator]` |
//! | [`devices`] | the simulated surgeon and Phantom Omni, or the external device |
//! | [`bridge`] | `[devices] kind = "udp"`: an external haptic device over the UDP bridge |
//! | [`control_loop`] | the 1 kHz haptic loop thread that owns the core |
//! | [`network`] | connect, serve the link, reconnect (tokio) |
//! | [`console`] | `mode NAME`, `estop`, `reset` on stdin |
//! | [`record`] | what `--record FILE.mcap` writes: the sample topic and the manifest |
//! | [`api`] | the HTTP API: commands into the console's ring, the loop's 100 Hz status |
//!
//! Threads: the haptic loop (absolute deadlines, never awaits), a tokio multi-thread runtime
//! for the link and the HTTP API (two workers), the console reader, and with `--record` the recorder (fed
//! through a bounded queue the loop never waits on). The loop and the link exchange encoded
//! envelopes through a bounded [`Exchange`] (drop-oldest for
//! datagrams, ordered and bounded for the control stream). The HTTP API reads what the loop
//! publishes at 100 Hz (a watch channel and a history ring) and queues its commands into the
//! console's ring.

pub mod api;
pub mod bridge;
pub mod cli;
pub mod config_file;
pub mod console;
pub mod control_loop;
pub mod devices;
pub mod network;
pub mod record;

use crate::{Exchange, Ring, Shutdown, StationClock};
use std::sync::Arc;
use std::time::Duration;
use teleop_link::TlsIdentity;
use teleop_wire::Role;
use tracing::info;

/// How long the network side may take to close the link after the loop stopped.
const CLOSE_GRACE: Duration = Duration::from_secs(2);

/// Runs the station until Ctrl-C, SIGTERM or `--duration-s`.
pub fn run(cli: &cli::Cli) -> anyhow::Result<()> {
    let settings = cli.settings()?;
    let addr = settings.connect_addr()?;
    let identity = TlsIdentity::load_dir(&settings.network.cert_dir, Role::Master)?;
    let clock = StationClock::start();
    let recording = match &settings.record.path {
        Some(path) => Some(record::start(path, &settings, &clock)?),
        None => None,
    };
    let (recorder, record_sink) = recording.unzip();
    let exchange = Arc::new(Exchange::new());
    let shutdown = Shutdown::new();
    let commands = Arc::new(Ring::new(16));
    console::spawn(Arc::clone(&commands));
    let api_control = Arc::new(api::ApiControl {
        commands: Arc::clone(&commands),
    });
    let (loop_api, http_server) =
        teleop_api::launch::plan(&settings.http, api_control, || api::LoopApi::new(&settings))?;

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("master-net")
        .enable_all()
        .build()?;
    let stop = shutdown.clone();
    let _http_server = http_server
        .map(|s| {
            s.start(&runtime, cli.api_token_file.as_deref(), async move {
                stop.wait().await
            })
        })
        .transpose()?;
    let target = network::Target {
        addr,
        server_name: settings.network.server_name.clone(),
        identity,
        seed: settings.operator.seed,
    };
    let haptic = control_loop::spawn(control_loop::LoopContext {
        settings,
        clock,
        exchange: Arc::clone(&exchange),
        commands,
        shutdown: shutdown.clone(),
        record: record_sink,
        api: loop_api,
    })?;
    let run_for = cli.duration_s.map(Duration::from_secs_f64);
    let net_result = runtime.block_on(async {
        let net = tokio::spawn(network::run(
            target,
            Arc::clone(&exchange),
            shutdown.clone(),
        ));
        let signals = {
            let shutdown = shutdown.clone();
            tokio::spawn(async move { shutdown.on_signal_or_after(run_for).await })
        };
        let result = match net.await {
            Ok(r) => r,
            Err(e) => Err(anyhow::anyhow!("network task failed: {e}")),
        };
        shutdown.trigger();
        signals.abort();
        result
    });
    let loop_result = haptic
        .join()
        .map_err(|_| anyhow::anyhow!("the haptic loop panicked"))?;
    runtime.shutdown_timeout(CLOSE_GRACE);
    // The loop dropped its sink: the recorder writes what is queued and the summary.
    let record_result = recorder.map(|r| r.finish()).transpose();
    net_result?;
    loop_result?;
    record_result?;
    info!("master station stopped");
    Ok(())
}
