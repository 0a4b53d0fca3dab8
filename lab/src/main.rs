//! `teleop-lab`: parses the command line and hands over to the command. Bad input exits with
//! status 2 and one line naming the file, line, column, what was found and what was expected.

use clap::Parser;
use std::process::ExitCode;
use teleop_lab::cli::{Cli, Command};
use teleop_lab::{cmd, live, InputError};

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Estimate(a) => cmd::estimate::main(a),
        Command::Analyze(a) => cmd::analyze::main(a),
        Command::Export(a) => cmd::export::main(a),
        Command::Recover(a) => cmd::recover::main(a),
        Command::Fit(a) => cmd::fit::main(a),
        Command::Synth(a) => cmd::synth::main(a),
        Command::Run(a) => cmd::run::main(a),
        Command::Keygen(a) => cmd::keygen::main(a),
        Command::Sweep(a) => cmd::sweep::main(a),
        Command::Merge(a) => cmd::merge::main(a),
        Command::Thesis(a) => cmd::thesis::main(a),
        Command::Demo(a) => live::demo::main(a),
        Command::Soak(a) => live::soak::main(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(input) = e.downcast_ref::<InputError>() {
                eprintln!("teleop-lab: error: {input}");
                ExitCode::from(2)
            } else if e
                .downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            {
                ExitCode::SUCCESS
            } else {
                eprintln!("teleop-lab: error: {e:#}");
                ExitCode::FAILURE
            }
        }
    }
}
