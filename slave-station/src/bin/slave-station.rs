//! `slave-station`: parses the command line and runs the station (`--help` explains it).

use clap::Parser;
use std::process::ExitCode;
use teleop_station::slave::{self, cli::Cli, config_file::DEFAULT_TOML};

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.print_default_config {
        print!("{DEFAULT_TOML}");
        return ExitCode::SUCCESS;
    }
    teleop_station::logging::init("info");
    match slave::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("slave-station: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
