//! Opt-in `SCHED_FIFO` for a thread ([`RealtimePolicy`]: priority, CPU affinity, locked
//! memory, for the stations' loop threads), and the opposite: a lower priority (a higher nice
//! value) for a thread whose work must yield to the loops (the HTTP API's).

/// Run the calling thread under `SCHED_FIFO` at `priority` (1–99), so that its wake-ups
/// preempt ordinary threads (Linux: needs root or `CAP_SYS_NICE`).
///
/// On a loaded machine a sleeping thread may wait milliseconds for a CPU after its timer
/// fires; spinning cannot help a thread that is not running. Use for threads that sleep most
/// of the time (a real-time thread that never sleeps starves its CPU, up to the kernel's
/// throttling limit, 95 % by default).
pub fn set_current_thread_realtime(priority: u8) -> std::io::Result<()> {
    // SAFETY: pthread_self() is the calling thread's handle, live while it runs.
    unsafe { set_thread_realtime(libc::pthread_self(), priority) }
}

/// `SCHED_FIFO` at `priority` (1–99) for `thread` (see [`set_current_thread_realtime`]).
///
/// # Safety
///
/// `thread` must be the handle of a thread that has not been joined or detached.
pub unsafe fn set_thread_realtime(thread: libc::pthread_t, priority: u8) -> std::io::Result<()> {
    if !(1..=99).contains(&priority) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "real-time priority must be in 1..=99",
        ));
    }
    // SAFETY: `sched_param` is plain data (zero is valid for every field on every libc), and
    // the caller guarantees that `thread` is a valid handle.
    let rc = unsafe {
        let mut param: libc::sched_param = std::mem::zeroed();
        param.sched_priority = libc::c_int::from(priority);
        libc::pthread_setschedparam(thread, libc::SCHED_FIFO, &param)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(rc))
    }
}

/// How to grant real-time scheduling, for the error messages (docs/DEPLOY.md says more).
pub const HOW_TO_GRANT: &str = "run as root, or grant the binary CAP_SYS_NICE (and \
     CAP_IPC_LOCK for the memory lock: `setcap cap_sys_nice,cap_ipc_lock+ep BINARY`), or raise \
     the user's limits (`ulimit -r 99 -l unlimited`; `rtprio`/`memlock` in \
     /etc/security/limits.conf), or under systemd set CPUSchedulingPolicy=fifo, \
     CPUSchedulingPriority= and LimitMEMLOCK=infinity; see docs/DEPLOY.md";

/// What a loop thread asks of the scheduler (a station's `[realtime]`): `SCHED_FIFO` at
/// `priority`, optionally pinned to one CPU, optionally with the process's memory locked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimePolicy {
    /// `SCHED_FIFO` priority, 1–99.
    pub priority: u8,
    /// Pin the thread to this CPU (0-based), or leave it to the scheduler.
    pub cpu: Option<usize>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page fault ever stalls the loop (the whole
    /// process's memory, present and future, stays resident).
    pub lock_memory: bool,
}

/// Why a [`RealtimePolicy`] could not be applied; each message says how to grant it.
#[derive(Debug, thiserror::Error)]
pub enum RealtimeError {
    /// `SCHED_FIFO` at this priority was refused.
    #[error("SCHED_FIFO priority {priority} refused ({source}): {HOW_TO_GRANT}")]
    Priority {
        /// The priority asked for.
        priority: u8,
        /// The OS error (EPERM without the permission, EINVAL out of range).
        #[source]
        source: std::io::Error,
    },
    /// The CPU affinity was refused.
    #[error("cannot pin the thread to CPU {cpu} ({source}): expected a CPU this process may run on (0 to {online}, see `taskset -p $$`)")]
    Affinity {
        /// The CPU asked for.
        cpu: usize,
        /// The highest CPU number online.
        online: usize,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// `mlockall` was refused.
    #[error("cannot lock the process's memory ({source}): {HOW_TO_GRANT}; or set [realtime] lock_memory = false")]
    LockMemory {
        /// The OS error (EPERM, or ENOMEM over RLIMIT_MEMLOCK).
        #[source]
        source: std::io::Error,
    },
    /// Not available on this OS.
    #[error("real-time loop threads need Linux")]
    Unsupported,
}

impl RealtimePolicy {
    /// Applies the policy to the calling thread: the affinity first, then the memory lock,
    /// then `SCHED_FIFO` (so a refusal leaves the thread ordinary).
    pub fn apply_to_current_thread(&self) -> Result<(), RealtimeError> {
        #[cfg(target_os = "linux")]
        {
            if let Some(cpu) = self.cpu {
                pin_current_thread(cpu)?;
            }
            if self.lock_memory {
                // SAFETY: mlockall reads only its flags.
                if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
                    return Err(RealtimeError::LockMemory {
                        source: std::io::Error::last_os_error(),
                    });
                }
            }
            set_current_thread_realtime(self.priority).map_err(|source| RealtimeError::Priority {
                priority: self.priority,
                source,
            })
        }
        #[cfg(not(target_os = "linux"))]
        {
            Err(RealtimeError::Unsupported)
        }
    }

    /// Whether the policy's priority and affinity would be granted, tried on a throwaway
    /// thread (the caller stays as it is; the memory lock, process-wide, is not tried).
    pub fn check(&self) -> Result<(), RealtimeError> {
        let probe = RealtimePolicy {
            lock_memory: false,
            ..*self
        };
        std::thread::scope(|s| {
            s.spawn(move || probe.apply_to_current_thread())
                .join()
                .unwrap_or(Err(RealtimeError::Unsupported))
        })
    }
}

/// The calling thread's scheduling policy and priority (Linux): `(policy, priority)`, e.g.
/// `(libc::SCHED_FIFO, 80)`.
#[cfg(target_os = "linux")]
pub fn current_thread_policy() -> std::io::Result<(i32, i32)> {
    // SAFETY: sched_getscheduler/sched_getparam on pid 0 (the calling thread) with a valid
    // out-parameter.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        if policy < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut param: libc::sched_param = std::mem::zeroed();
        if libc::sched_getparam(0, &mut param) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok((policy, param.sched_priority))
    }
}

/// The CPUs the calling thread may run on (Linux).
#[cfg(target_os = "linux")]
pub fn current_thread_cpus() -> std::io::Result<Vec<usize>> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok((0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect())
    }
}

#[cfg(target_os = "linux")]
fn pin_current_thread(cpu: usize) -> Result<(), RealtimeError> {
    // SAFETY: sysconf reads a constant.
    let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) }.max(1) as usize - 1;
    let refused = |source| RealtimeError::Affinity {
        cpu,
        online,
        source,
    };
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(refused(std::io::Error::from_raw_os_error(libc::EINVAL)));
    }
    // SAFETY: cpu_set_t is plain data, `cpu` is inside it, and sched_setaffinity reads at
    // most its size; pid 0 is the calling thread.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(refused(std::io::Error::last_os_error()))
    }
}

/// The nice values [`set_current_thread_nice`] takes: 0 (ordinary) to 19 (the lowest).
pub const NICE_RANGE: std::ops::RangeInclusive<i8> = 0..=19;

/// Lowers the calling thread's scheduling priority to nice `nice` (0–19), so that on a busy
/// CPU the kernel gives it a smaller share than the ordinary threads (nice 10 weighs about a
/// tenth of nice 0) and wakes the others ahead of it. Only this thread is changed (Linux
/// nice values are per thread), and threads it starts afterwards inherit it. Raising nice
/// needs no privilege; elsewhere than Linux it is refused as unsupported.
pub fn set_current_thread_nice(nice: i8) -> std::io::Result<()> {
    if !NICE_RANGE.contains(&nice) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("nice {nice}: expected 0 to 19"),
        ));
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: gettid takes no argument and cannot fail; setpriority reads only its
        // integer arguments.
        let rc = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, libc::c_int::from(nice))
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "a per-thread nice value needs Linux",
        ))
    }
}

/// The calling thread's nice value (Linux).
#[cfg(target_os = "linux")]
pub fn current_thread_nice() -> std::io::Result<i8> {
    // SAFETY: as in set_current_thread_nice; errno is cleared first because -1 is a valid
    // answer of getpriority.
    unsafe {
        *libc::__errno_location() = 0;
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        let nice = libc::getpriority(libc::PRIO_PROCESS, tid);
        let err = std::io::Error::last_os_error();
        if nice == -1 && err.raw_os_error() != Some(0) {
            return Err(err);
        }
        Ok(nice as i8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn a_thread_lowers_its_own_priority_only() {
        let before = current_thread_nice().unwrap();
        let inside = std::thread::spawn(|| {
            set_current_thread_nice(12).unwrap();
            let child = std::thread::spawn(|| current_thread_nice().unwrap())
                .join()
                .unwrap();
            (current_thread_nice().unwrap(), child)
        })
        .join()
        .unwrap();
        assert_eq!(inside, (12, 12), "the thread and the one it started");
        assert_eq!(
            current_thread_nice().unwrap(),
            before,
            "the caller is untouched"
        );
        for bad in [-1, 20] {
            let e = set_current_thread_nice(bad).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
        }
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_policy_is_applied_to_the_calling_thread_only_or_refused_with_the_fix() {
        let policy = RealtimePolicy {
            priority: 5,
            cpu: Some(0),
            lock_memory: false,
        };
        let before = current_thread_policy().unwrap();
        let outcome = std::thread::spawn(move || {
            let applied = policy.apply_to_current_thread();
            (
                applied,
                current_thread_policy().unwrap(),
                current_thread_cpus().unwrap(),
            )
        })
        .join()
        .unwrap();
        match outcome {
            (Ok(()), (sched, priority), cpus) => {
                assert_eq!((sched, priority), (libc::SCHED_FIFO, 5));
                assert_eq!(cpus, vec![0], "pinned to CPU 0");
                policy.check().expect("granted once, granted again");
            }
            (Err(e), (sched, _), _) => {
                // Without the permission (an unprivileged CI user): the thread stays
                // ordinary and the message says how to grant it.
                assert_eq!(sched, libc::SCHED_OTHER);
                assert!(e.to_string().contains("CAP_SYS_NICE"), "{e}");
                assert!(policy.check().is_err());
            }
        }
        assert_eq!(
            current_thread_policy().unwrap(),
            before,
            "the caller is untouched"
        );
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_cpu_that_does_not_exist_is_refused_by_number() {
        let policy = RealtimePolicy {
            priority: 5,
            cpu: Some(100_000),
            lock_memory: false,
        };
        let e = policy.check().unwrap_err();
        assert!(
            matches!(e, RealtimeError::Affinity { cpu: 100_000, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("CPU 100000"), "{e}");
    }

    #[test]
    fn realtime_priority_out_of_range_is_refused() {
        for priority in [0, 100] {
            let err = set_current_thread_realtime(priority).unwrap_err();
            assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        }
    }
}
