//! `slave-station`: parses the command line and runs the station (`--help` explains it).

fn main() -> std::process::ExitCode {
    teleop_station::run::main::<teleop_station::Slave>()
}
