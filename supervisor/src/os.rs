//! What differs by operating system: isolating a child, interrupting it, asking whether a
//! process is alive.

use std::process::{Child, Command};

/// Its own process group; on Linux, SIGTERM when the caller dies.
#[cfg(unix)]
pub(crate) fn isolate(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    cmd.process_group(0);
    #[cfg(target_os = "linux")]
    {
        // SAFETY: between fork and exec only async-signal-safe calls are made (getpid of
        // the parent was taken before the fork; prctl and getppid are system calls).
        let parent = std::process::id() as libc::pid_t;
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The caller died between fork and prctl: do not outlive it.
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("the supervising process has exited"));
                }
                Ok(())
            });
        }
    }
}

#[cfg(not(unix))]
pub(crate) fn isolate(_cmd: &mut Command) {}

/// SIGINT, as Ctrl-C would.
#[cfg(unix)]
pub(crate) fn send_interrupt(child: &Child) {
    if let Ok(pid) = libc::pid_t::try_from(child.id()) {
        // SAFETY: kill(2) on the pid of a child not reaped yet (so not reused).
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }
}

/// No SIGINT: the deadline in `finish` ends in a kill.
#[cfg(not(unix))]
pub(crate) fn send_interrupt(child: &Child) {
    let _ = child;
}

/// Whether process `pid` exists (and is not a zombie awaiting its parent).
#[cfg(target_os = "linux")]
pub fn pid_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the command name in parentheses: `Z` is a zombie.
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}
