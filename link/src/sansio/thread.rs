//! The network thread: the only thread that waits for the socket. It sleeps in `ppoll` until
//! a UDP datagram arrives, the connection's next timer is due, or the handle wakes it (an
//! earlier timer armed by an inline send, a close); then it handles all of it in one go.

use super::core::{Core, Counters};
use super::mailbox::Mailbox;
use crate::counters::bump;
use std::io;
use std::os::fd::{AsRawFd, OwnedFd, RawFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tracing::error;

/// The longest the thread sleeps without a timer (it then only checks for a stop). Shorter
/// than the earliest timer a send can arm (a probe timeout is at least QUIC's 25 ms
/// `max_ack_delay` away), so that a send need not wake the thread (measured: one eventfd
/// wake-up per two commands with 100 ms, docs/BENCHMARKS.md#link-latency); 50 idle
/// wake-ups a second cost nothing measurable.
const MAX_SLEEP: Duration = Duration::from_millis(20);

/// What the network thread and the handle share.
pub struct Shared {
    /// The QUIC state: the network thread `lock`s it, other threads only `try_lock`.
    pub core: Mutex<Core>,
    /// Datagrams another thread could not send itself.
    pub mailbox: Arc<Mailbox>,
    /// The socket's descriptor (owned by the core), for `ppoll`.
    pub socket_fd: RawFd,
    /// An eventfd that wakes the thread.
    pub wake: OwnedFd,
    /// When the thread's sleep ends, ns since `epoch` (`u64::MAX`: no timer).
    pub sleeping_until_ns: AtomicU64,
    /// The clock `sleeping_until_ns` counts from.
    pub epoch: Instant,
    /// Set to end the thread.
    pub stop: AtomicBool,
    /// The link's counters (wake-ups).
    pub counters: Arc<Counters>,
}

impl Shared {
    /// The core, whoever holds it now (a panicked holder left it usable: every method runs
    /// to completion or not at all as far as quinn-proto's state goes).
    pub fn lock(&self) -> MutexGuard<'_, Core> {
        self.core.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Wakes the network thread.
    pub fn wake(&self) {
        bump(&self.counters.wake_requests);
        let one: u64 = 1;
        // SAFETY: writes 8 bytes from a live u64 to an eventfd this struct owns.
        let _ = unsafe {
            libc::write(
                self.wake.as_raw_fd(),
                (&one as *const u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
    }

    /// Wakes the thread if the core now has a timer earlier than its sleep.
    pub fn wake_if_sooner(&self, core: &mut Core) {
        if let Some(t) = core.poll_timeout() {
            if self.ns(t) < self.sleeping_until_ns.load(Ordering::SeqCst) {
                self.wake();
            }
        }
    }

    fn ns(&self, t: Instant) -> u64 {
        u64::try_from(t.saturating_duration_since(self.epoch).as_nanos()).unwrap_or(u64::MAX - 1)
    }
}

/// A non-blocking eventfd.
pub fn eventfd() -> io::Result<OwnedFd> {
    // SAFETY: plain syscall; a valid descriptor is owned below.
    let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` was just returned by eventfd and nobody else owns it.
    Ok(unsafe { <OwnedFd as std::os::fd::FromRawFd>::from_raw_fd(fd) })
}

/// The thread's body: until [`Shared::stop`].
pub fn run(shared: &Shared) {
    let mut rx_buf = vec![0u8; 65_536];
    let mut next_timer = shared.lock().poll_timeout();
    while !shared.stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        let until = match next_timer {
            Some(t) => t.min(now + MAX_SLEEP),
            None => now + MAX_SLEEP,
        };
        shared
            .sleeping_until_ns
            .store(shared.ns(until), Ordering::SeqCst);
        // A send between computing the timer and publishing the sleep may have armed an
        // earlier one: look again before sleeping.
        if let Ok(mut core) = shared.core.try_lock() {
            if let Some(t) = core.poll_timeout() {
                next_timer = Some(t);
            }
        }
        let until = next_timer.map_or(until, |t| t.min(until));
        if let Err(e) = wait(shared, until.saturating_duration_since(Instant::now())) {
            error!("sans-IO link: ppoll failed, the network thread stops: {e}");
            return;
        }
        shared.sleeping_until_ns.store(0, Ordering::SeqCst);
        bump(&shared.counters.network_wakeups);
        let mut core = shared.lock();
        let now = Instant::now();
        if let Err(e) = core.receive_all(now, &mut rx_buf) {
            error!("sans-IO link: the socket failed, the network thread stops: {e}");
            return;
        }
        core.handle_timeout(now);
        core.drain_mailbox();
        core.process(now);
        // A datagram put in the mailbox while this thread held the core: send it now.
        while shared.mailbox.waiting() {
            core.drain_mailbox();
            core.process(now);
        }
        next_timer = core.poll_timeout();
    }
}

/// Sleeps until the socket is readable, the eventfd is written, or `timeout` passes.
fn wait(shared: &Shared, timeout: Duration) -> io::Result<()> {
    let mut fds = [
        libc::pollfd {
            fd: shared.socket_fd,
            events: libc::POLLIN,
            revents: 0,
        },
        libc::pollfd {
            fd: shared.wake.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        },
    ];
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: two valid pollfds, a valid timespec, no signal mask.
    let n = unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &ts, std::ptr::null()) };
    if n < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted {
            Ok(())
        } else {
            Err(e)
        };
    }
    if fds[1].revents & libc::POLLIN != 0 {
        let mut count: u64 = 0;
        // SAFETY: reads 8 bytes into a live u64 from the eventfd (clears it).
        let _ = unsafe {
            libc::read(
                shared.wake.as_raw_fd(),
                (&mut count as *mut u64).cast(),
                std::mem::size_of::<u64>(),
            )
        };
    }
    Ok(())
}
