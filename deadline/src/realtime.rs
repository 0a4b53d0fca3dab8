//! Opt-in `SCHED_FIFO` for a thread.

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realtime_priority_out_of_range_is_refused() {
        for priority in [0, 100] {
            let err = set_current_thread_realtime(priority).unwrap_err();
            assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        }
    }
}
