//! The `tracing` subscriber of a station: human-readable lines on stderr, filtered by
//! `RUST_LOG` (default `info`), colours only on a terminal.

use std::io::IsTerminal;

/// Installs the subscriber; `RUST_LOG` overrides `default_filter` (e.g. `info`,
/// `info,teleop_wire=debug`). Call once, first thing in `main`.
pub fn init(default_filter: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_filter));
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(filter)
        .init();
}
