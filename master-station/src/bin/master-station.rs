//! `master-station`: parses the command line and runs the station (`--help` explains it).

use clap::Parser;
use master_station::shell::{self, cli::Cli, config_file::DEFAULT_TOML};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.print_default_config {
        print!("{DEFAULT_TOML}");
        return ExitCode::SUCCESS;
    }
    teleop_runtime::logging::init("info");
    match shell::run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("master-station: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
