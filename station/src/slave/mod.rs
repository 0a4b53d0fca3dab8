//! The `slave-station` program around the sans-IO core: the I/O half.
//!
//! | file | job |
//! |---|---|
//! | [`cli`] | the command line; flags override the file |
//! | [`config_file`] | the TOML file: `[network]`, `[log]`, `[station]`, `[devices]`, `[environment]` |
//! | [`devices`] | the simulated robot, force sensor and tissue (10 kHz physics per tick), or the external controller |
//! | [`bridge`] | `[devices] kind = "udp"`: an external robot controller over the UDP bridge |
//! | [`control_loop`] | the 200 Hz control and estimation loop thread that owns the core |
//! | [`network`] | accept one master at a time, serve its link (tokio) |
//! | [`record`] | what `--record FILE.mcap` writes: the sample topic and the manifest |
//! | [`api`] | the HTTP API: e-stop commands into the loop's ring, the loop's 100 Hz status |
//!
//! Threads: the control loop (absolute deadlines, never awaits) and a tokio multi-thread
//! runtime for the link and the HTTP API (two workers), and with `--record` the recorder (fed through a
//! bounded queue the loop never waits on). They exchange encoded envelopes through a bounded
//! [`Exchange`] (drop-oldest for datagrams, ordered and bounded for
//! the control stream). The HTTP API reads what the loop publishes at 100 Hz (a watch channel
//! and a history ring) and queues its e-stop commands into a small ring the loop drains.

pub mod api;
pub mod bridge;
pub mod cli;
pub mod config_file;
pub mod control_loop;
pub mod devices;
pub mod network;
pub mod record;

use crate::{Exchange, Shutdown, StationClock};
use std::io::Write;
use std::sync::Arc;
use std::time::Duration;
use teleop_link::{Link, TlsIdentity};
use teleop_wire::Role;
use tracing::info;

/// How long the network side may take to close the link after the loop stopped.
const CLOSE_GRACE: Duration = Duration::from_secs(2);

/// Runs the station until Ctrl-C, SIGTERM or `--duration-s`.
pub fn run(cli: &cli::Cli) -> anyhow::Result<()> {
    let settings = cli.settings()?;
    let identity = TlsIdentity::load_dir(&settings.network.cert_dir, Role::Slave)?;
    let clock = StationClock::start();
    let recording = match &settings.record.path {
        Some(path) => Some(record::start(path, &settings, &clock)?),
        None => None,
    };
    let (recorder, record_sink) = recording.unzip();
    let exchange = Arc::new(Exchange::new());
    let shutdown = Shutdown::new();
    let commands = Arc::new(crate::Ring::new(api::COMMAND_SLOTS));
    let api_control = Arc::new(api::ApiControl {
        commands: Arc::clone(&commands),
    });
    let (loop_api, http_server) =
        teleop_api::launch::plan(&settings.http, api_control, || api::LoopApi::new(&settings))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("slave-net")
        .enable_all()
        .build()?;
    let listener = runtime.block_on(async { Link::listen(settings.network.listen, &identity) })?;
    let bound = listener.local_addr()?;
    // The one line on stdout: scripts and tests read the port from it.
    let mut out = std::io::stdout().lock();
    writeln!(out, "listening on {bound}")?;
    out.flush()?;
    drop(out);
    let stop = shutdown.clone();
    let _http_server = http_server
        .map(|s| {
            s.start(&runtime, cli.api_token_file.as_deref(), async move {
                stop.wait().await
            })
        })
        .transpose()?;

    let control = control_loop::spawn(control_loop::LoopContext {
        settings,
        clock,
        exchange: Arc::clone(&exchange),
        shutdown: shutdown.clone(),
        record: record_sink,
        commands,
        api: loop_api,
    })?;
    let run_for = cli.duration_s.map(Duration::from_secs_f64);
    runtime.block_on(async {
        let net = tokio::spawn(network::run(
            listener,
            Arc::clone(&exchange),
            shutdown.clone(),
        ));
        shutdown.on_signal_or_after(run_for).await;
        let _ = tokio::time::timeout(CLOSE_GRACE, net).await;
    });
    let loop_result = control
        .join()
        .map_err(|_| anyhow::anyhow!("the control loop panicked"))?;
    runtime.shutdown_timeout(CLOSE_GRACE);
    // The loop dropped its sink: the recorder writes what is queued and the summary.
    let record_result = recorder.map(|r| r.finish()).transpose();
    loop_result?;
    record_result?;
    info!("slave station stopped");
    Ok(())
}
