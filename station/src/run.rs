//! Start-up and shut-down of either station: [`main`] for the binaries, [`run`] for one
//! parsed command line.
//!
//! Threads: the control loop (absolute deadlines, never awaits), a tokio multi-thread
//! runtime for the link (two workers), the HTTP API's thread (`master-http`/`slave-http`,
//! its own single-threaded runtime at a higher nice value), the master's console reader, and
//! with `--record` the recorder (fed through a bounded queue the loop never waits on). The
//! loop and the link exchange encoded envelopes through a bounded [`Exchange`] (drop-oldest
//! for datagrams, ordered and bounded for the control stream). The HTTP API reads what the
//! loop publishes at 100 Hz (a watch channel and a history ring) and queues its commands
//! into the loop's command ring.

use crate::api::{ApiControl, ApiFeed, COMMAND_SLOTS};
use crate::cli::Cli;
use crate::config_file::StationFile;
use crate::control_loop::{self, LoopContext};
use crate::role::{ApiOf, FileOf, FlagsOf, Role};
use crate::{Exchange, Ring, Shutdown, StationClock};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;
use teleop_link::TlsIdentity;
use tracing::info;

/// How long the network side may take to close the link after the loop stopped.
const CLOSE_GRACE: Duration = Duration::from_secs(2);

/// The program of role `R`: parses the command line, prints the default file or runs the
/// station, and says why it failed.
pub fn main<R: Role>() -> ExitCode {
    let cli = Cli::<FlagsOf<R>>::parse_for::<R>();
    if cli.print_default_config {
        print!(
            "{}",
            <FileOf<R> as crate::config_file::RoleSections>::DEFAULT_TOML
        );
        return ExitCode::SUCCESS;
    }
    crate::logging::init("info");
    match run::<R>(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: error: {e:#}", R::SPEC.program());
            ExitCode::FAILURE
        }
    }
}

/// Runs the station until Ctrl-C, SIGTERM, `--duration-s` or a network error that
/// retrying cannot fix.
pub fn run<R: Role>(cli: &Cli<FlagsOf<R>>) -> anyhow::Result<()> {
    let settings = cli.settings()?;
    crate::key_file::check_private_key(
        &settings
            .cert_dir()
            .join(teleop_link::key_file_name(R::SPEC.wire)),
        settings.allow_readable_keys(),
    )?;
    let identity = TlsIdentity::load_dir(settings.cert_dir(), R::SPEC.wire)?;
    // A real-time loop that cannot be granted is a configuration error: found here, before
    // anything connects (the loop thread applies it for real).
    if let Some(policy) = settings.realtime().policy() {
        policy
            .check()
            .map_err(|e| anyhow::anyhow!("[realtime] the {}: {e}", R::SPEC.loop_name))?;
    }
    let clock = StationClock::start();
    let recording = match &settings.record().path {
        Some(path) => Some(crate::recording::start::<R>(path, &settings, &clock)?),
        None => None,
    };
    let (recorder, record_sink) = recording.unzip();
    let exchange = Arc::new(Exchange::new());
    let shutdown = Shutdown::new();
    shutdown.set_on_signals()?;
    let commands = Arc::new(Ring::new(COMMAND_SLOTS));
    R::start_console(&commands);
    let api_control = Arc::new(ApiControl {
        commands: Arc::clone(&commands),
    });
    let (loop_api, http_server) = teleop_api::launch::plan(settings.http(), api_control, || {
        let (feed, server_feed) = ApiFeed::new(R::SPEC.api_role(), &settings);
        (
            <ApiOf<R> as crate::role::RoleApi>::new(feed, &settings),
            server_feed,
        )
    })?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name(format!("{}-net", R::SPEC.name()))
        .enable_all()
        .build()?;
    let network = R::open_network(&settings, identity, &runtime)?;
    let stop = shutdown.clone();
    let _http_server = http_server
        .map(|s| {
            s.start(
                cli.api_token_file.as_deref(),
                async move { stop.wait().await },
            )
        })
        .transpose()?;

    let control = control_loop::spawn::<R>(LoopContext {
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
        let mut net = tokio::spawn(R::serve(network, Arc::clone(&exchange), shutdown.clone()));
        let joined = |r: Result<anyhow::Result<()>, tokio::task::JoinError>| match r {
            Ok(r) => r,
            Err(e) => Err(anyhow::anyhow!("network task failed: {e}")),
        };
        let result = tokio::select! {
            r = &mut net => joined(r),
            () = shutdown.on_signal_or_after(run_for) => {
                match tokio::time::timeout(CLOSE_GRACE, net).await {
                    Ok(r) => joined(r),
                    Err(_) => Ok(()),
                }
            }
        };
        shutdown.trigger();
        result
    });
    let loop_result = control
        .join()
        .map_err(|_| anyhow::anyhow!("the {} panicked", R::SPEC.loop_name))?;
    runtime.shutdown_timeout(CLOSE_GRACE);
    // The loop dropped its sink: the recorder writes what is queued and the summary.
    let record_result = recorder.map(|r| r.finish()).transpose();
    net_result?;
    loop_result?;
    record_result?;
    info!("{} station stopped", R::SPEC.name());
    Ok(())
}
