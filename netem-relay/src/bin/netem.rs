//! `netem`: a UDP relay that impairs traffic like tc-netem, with an HTTP API to change the
//! impairment live. `netem --help` explains it.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use signal_hook::consts::TERM_SIGNALS;
use teleop_api::{ApiToken, HttpListen};
use teleop_netem_relay::cli::Cli;
use teleop_netem_relay::http::{self, NetemApi};
use teleop_netem_relay::Relay;

/// How often the main thread looks at the signal flag.
const POLL: Duration = Duration::from_millis(20);

fn main() -> ExitCode {
    let cli = Cli::parse();
    let config = cli.relay_config().unwrap_or_else(|err| err.exit());
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    match run(&cli, config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("netem: error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: &Cli, config: teleop_netem_relay::RelayConfig) -> anyhow::Result<()> {
    let stats_every = cli.stats_every_s.map(Duration::from_secs_f64);
    // First SIGINT/SIGTERM sets the flag; a second one, with the flag already set, exits at
    // once with status 1 (signal-hook's recommended pattern: the order of registration matters).
    let term = Arc::new(AtomicBool::new(false));
    for &signal in TERM_SIGNALS {
        signal_hook::flag::register_conditional_shutdown(signal, 1, Arc::clone(&term))
            .context("cannot install the signal handlers")?;
        signal_hook::flag::register(signal, Arc::clone(&term))
            .context("cannot install the signal handlers")?;
    }
    // The token before anything starts: a bad token file stops the start-up.
    let token = match cli.http {
        HttpListen::Off => None,
        HttpListen::At(_) => Some(ApiToken::resolve_from_env(
            cli.api_token_file.as_deref(),
            None,
        )?),
    };

    tracing::info!(
        down = %serde_json::to_string(&config.path.down)?,
        up = %serde_json::to_string(&config.path.up)?,
        "impairment"
    );
    let relay = Relay::start(config)?;
    if let Some(priority) = cli.rt_priority {
        relay.set_realtime_priority(priority)?;
    }
    let server = match (cli.http, token) {
        (HttpListen::At(addr), Some(token)) => {
            let api = NetemApi::new(relay.control(), token.clone());
            let server = http::serve_with(addr, api, &cli.http_options())?;
            token.announce_if_generated();
            Some(server)
        }
        _ => None,
    };

    let mut next_report = stats_every.map(|every| Instant::now() + every);
    let end = cli
        .duration_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    while !term.load(Ordering::Relaxed) && end.is_none_or(|end| Instant::now() < end) {
        std::thread::sleep(POLL);
        if !relay.is_running() {
            drop(server);
            relay.stop()?;
            anyhow::bail!("the relay stopped unexpectedly");
        }
        if let (Some(at), Some(every)) = (next_report, stats_every) {
            if Instant::now() >= at {
                eprintln!("netem: {}", relay.stats());
                next_report = Some(at + every);
            }
        }
    }
    drop(server);
    let stats = relay.stop()?;
    println!("{}", serde_json::to_string_pretty(&stats)?);
    Ok(())
}
