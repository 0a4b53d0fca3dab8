//! Operator commands on stdin: `mode NAME`, `estop`, `reset`, one per line.
//!
//! Read only when stdin is a terminal or a pipe (not /dev/null or a regular file), on a
//! thread of its own; each command goes to the loop through a small bounded ring.

use crate::Ring;
use std::io::{BufRead, IsTerminal};
use std::sync::Arc;
use teleop_wire::Mode;
use tracing::{info, warn};

/// A command for the control loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Switch the feedback mode.
    Mode(Mode),
    /// Latch the e-stop on both stations.
    EStop,
    /// Clear it.
    Reset,
}

impl From<crate::api::SafetyCommand> for Command {
    fn from(c: crate::api::SafetyCommand) -> Self {
        match c {
            crate::api::SafetyCommand::EStop => Command::EStop,
            crate::api::SafetyCommand::Reset => Command::Reset,
        }
    }
}

/// Parses one line; `Ok(None)` for a blank one.
pub fn parse(line: &str) -> Result<Option<Command>, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    match words[..] {
        [] => Ok(None),
        ["mode", name] => name
            .parse()
            .map(|m| Some(Command::Mode(m)))
            .map_err(|e| format!("{e}")),
        ["estop"] => Ok(Some(Command::EStop)),
        ["reset"] => Ok(Some(Command::Reset)),
        _ => Err(format!(
            "unknown command {:?}: expected `mode NAME` (direct, spring, kv, hc, wave, auto), `estop` or `reset`",
            line.trim()
        )),
    }
}

/// Whether stdin is a terminal or a pipe.
pub fn stdin_is_interactive() -> bool {
    let stdin = std::io::stdin();
    if stdin.is_terminal() {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::fd::AsFd;
        use std::os::unix::fs::FileTypeExt;
        let is_fifo = stdin
            .as_fd()
            .try_clone_to_owned()
            .map(std::fs::File::from)
            .and_then(|f| f.metadata())
            .is_ok_and(|m| m.file_type().is_fifo());
        if is_fifo {
            return true;
        }
    }
    false
}

/// Starts the stdin reader if stdin is a terminal or a pipe; commands go to `commands`.
pub fn spawn(commands: Arc<Ring<Command>>) {
    if !stdin_is_interactive() {
        return;
    }
    let spawned = std::thread::Builder::new()
        .name("console".into())
        .spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(line) = line else { break };
                match parse(&line) {
                    Ok(Some(cmd)) => {
                        if commands.try_push(cmd).is_err() {
                            warn!("console: the control loop is busy; command dropped");
                        }
                    }
                    Ok(None) => {}
                    Err(e) => warn!("console: {e}"),
                }
            }
            info!("console: stdin closed");
        });
    if let Err(e) = spawned {
        warn!("console: cannot start the stdin reader: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_parse_to_commands() {
        assert_eq!(parse(" mode  kv "), Ok(Some(Command::Mode(Mode::Kv))));
        assert_eq!(parse("estop"), Ok(Some(Command::EStop)));
        assert_eq!(parse(""), Ok(None));
        assert!(parse("mode fast").unwrap_err().contains("fast"));
        assert!(parse("jump").unwrap_err().contains("expected"));
    }
}
