//! Opt-in `SCHED_FIFO` for a thread, and the opposite: a lower priority (a higher nice value)
//! for a thread whose work must yield to the loops (the HTTP API's).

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

    #[test]
    fn realtime_priority_out_of_range_is_refused() {
        for priority in [0, 100] {
            let err = set_current_thread_realtime(priority).unwrap_err();
            assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        }
    }
}
