//! The relay engine: two UDP sockets, a receiver thread on each, one timer thread, and the
//! impairment model between them.
//!
//! ```text
//!  client ──▶ listen socket ──[rx-listen]──▶ path.down ──[timer]──▶ forward socket ──▶ server
//!  client ◀── listen socket ◀──[timer]────── path.up  ◀──[rx-forward]── forward socket ◀── server
//! ```
//!
//! - Each **receiver thread** blocks in `recv` (with a [`RECV_TIMEOUT`] so that it sees a stop),
//!   stamps the packet with its arrival time on the relay clock (the kernel's receive
//!   timestamp where there is one, so that a late wake-up of this thread does not lengthen
//!   the delay), hands it to its direction of the model under the lock, and wakes the timer
//!   thread only when the packet is due before the time the timer is already waiting for.
//! - The **timer thread** takes every due packet out of the model under the lock, sends them
//!   with the lock released, asks the model when the next one is due ([`Netem::poll_timeout`])
//!   and waits for that absolute deadline: on a condition variable until
//!   [`SPIN_MARGIN`](teleop_deadline::SPIN_MARGIN) before it (so that a receiver can wake it
//!   early), then spinning on [`Instant`]. No tokio timer is involved: they round to 1 ms.
//! - The listen socket's receiver asks the client state (`client.rs`, under the same lock)
//!   about each datagram: only the client's (or a peer's still in a QUIC handshake) enter
//!   the model; the rest are counted in `foreign` and dropped. The timer asks it where each
//!   server datagram goes.
//! - The model bounds what is held (its `queue_limit_packets`, per direction); the sockets'
//!   kernel buffers bound what waits for a receiver thread.
//! - The impairment can change while all this runs ([`RelayControl::update_config`]): the
//!   new config waits in a slot of its own (`live.rs`), and each receiver hands it to its
//!   direction of the model before the first packet that arrived after the change — one
//!   atomic load per packet when nothing changed. The timer thread never reads the config.

use std::io;
use std::net::{Ipv4Addr, Ipv6Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use teleop_deadline::{spin_until, Clock, SPIN_MARGIN};
use teleop_netem::{ConfigError, Netem, Path, PathConfig, Payload};

use crate::client::{ClientPolicy, Peers, Verdict};
use crate::direction::Direction;
use crate::live::{Follower, LiveConfig};
use crate::rx::{self, Received};
use crate::stats::{IoCounters, IoEvent, RelayStats};

/// How long a receiver thread blocks in `recv` before it checks for a stop. Bounds the time
/// [`RelayHandle::stop`] takes (the kernel counts it in scheduler ticks, 4 ms here).
pub const RECV_TIMEOUT: Duration = Duration::from_millis(20);

/// Receive buffer size: the largest UDP payload, so that no datagram is truncated.
const MAX_DATAGRAM: usize = 65_536;

/// What to start: where to listen, where to forward, who the client is, the impairment and
/// its seed.
#[derive(Debug, Clone, PartialEq)]
pub struct RelayConfig {
    /// Address the client (the master) sends to. Port 0 picks a free port; read it back
    /// with [`RelayHandle::local_addr`].
    pub listen: SocketAddr,
    /// Address of the server (the slave) that client packets go to.
    pub forward: SocketAddr,
    /// Who the client is: only its datagrams are relayed (see [`ClientPolicy`]).
    pub client: ClientPolicy,
    /// Impairment per direction: `down` client → server, `up` server → client.
    pub path: PathConfig,
    /// Seed of all impairment draws (see [`Path::new`]).
    pub seed: u64,
}

impl RelayConfig {
    /// An ideal (unimpaired) relay from `listen` to `forward`, for a QUIC client (the first
    /// to complete a handshake), seed 0.
    pub fn new(listen: SocketAddr, forward: SocketAddr) -> Self {
        Self {
            listen,
            forward,
            client: ClientPolicy::default(),
            path: PathConfig::default(),
            seed: 0,
        }
    }
}

/// Why a relay could not start or did not stop cleanly.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    /// The impairment config is invalid (the error names the field).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The listen socket could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The socket towards the server could not be opened or connected.
    #[error("cannot open a UDP socket towards {addr}: {source}")]
    Forward {
        /// The server's address.
        addr: SocketAddr,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// A socket option could not be set.
    #[error("cannot configure the relay's sockets: {0}")]
    Socket(#[source] io::Error),
    /// A relay thread could not be started.
    #[error("cannot start relay thread `{name}`: {source}")]
    Spawn {
        /// The thread's name.
        name: &'static str,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The relay's threads could not be given a real-time priority.
    #[error(
        "cannot run the relay threads under SCHED_FIFO priority {priority} \
         (needs root or CAP_SYS_NICE): {source}"
    )]
    Realtime {
        /// The priority asked for.
        priority: u8,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// A relay thread panicked (the relay stopped forwarding at that point).
    #[error("relay thread `{0}` panicked")]
    Panicked(&'static str),
}

/// The UDP relay (a namespace for [`Relay::start`]).
#[derive(Debug)]
pub struct Relay;

impl Relay {
    /// Bind the sockets and start the relay's three threads.
    ///
    /// The relay's clock (the model's time base) starts now: µs since this call, monotonic.
    /// Returns once the sockets are bound, so packets sent to
    /// [`local_addr`](RelayHandle::local_addr) after it returns are relayed.
    pub fn start(config: RelayConfig) -> Result<RelayHandle, RelayError> {
        let live = LiveConfig::new(config.path.clone());
        let path = Path::new(config.path, config.seed)?;

        let listen = UdpSocket::bind(config.listen).map_err(|source| RelayError::Bind {
            addr: config.listen,
            source,
        })?;
        let forward_err = |source| RelayError::Forward {
            addr: config.forward,
            source,
        };
        let unspecified: SocketAddr = match config.forward {
            SocketAddr::V4(_) => (Ipv4Addr::UNSPECIFIED, 0).into(),
            SocketAddr::V6(_) => (Ipv6Addr::UNSPECIFIED, 0).into(),
        };
        let forward = UdpSocket::bind(unspecified).map_err(forward_err)?;
        // Connected: the kernel picks the source address and only lets the server's
        // datagrams in, so the up direction carries nothing but the server's replies.
        forward.connect(config.forward).map_err(forward_err)?;
        let mut kernel_stamps = true;
        for socket in [&listen, &forward] {
            socket
                .set_read_timeout(Some(RECV_TIMEOUT))
                .map_err(RelayError::Socket)?;
            kernel_stamps &= rx::enable_timestamps(socket);
        }
        if !kernel_stamps {
            tracing::debug!("no kernel receive timestamps: delays count from when recv returns");
        }
        let local_addr = listen.local_addr().map_err(RelayError::Socket)?;
        if config.forward == local_addr {
            return Err(forward_err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "that is the relay's own listen address: packets would loop",
            )));
        }
        let forward_local_addr = forward.local_addr().map_err(RelayError::Socket)?;

        let shared = Arc::new(Shared {
            clock: Clock::start(),
            seed: config.seed,
            state: Mutex::new(State {
                path,
                peers: Peers::new(config.client),
                timer_wake_us: None,
            }),
            wake: Condvar::new(),
            kicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            down_io: IoCounters::default(),
            up_io: IoCounters::default(),
            live,
        });
        let sockets = Arc::new(Sockets {
            listen,
            forward,
            listen_header_len: header_len(&local_addr),
            forward_header_len: header_len(&config.forward),
        });

        let mut handle = RelayHandle {
            control: RelayControl {
                shared: Arc::clone(&shared),
                local_addr,
                forward_addr: config.forward,
            },
            shared,
            forward_local_addr,
            threads: Vec::with_capacity(3),
        };
        handle.spawn("netem-timer", {
            let (shared, sockets) = (Arc::clone(&handle.shared), Arc::clone(&sockets));
            move || run_timer(&shared, &sockets)
        })?;
        for direction in [Direction::Down, Direction::Up] {
            let (shared, sockets) = (Arc::clone(&handle.shared), Arc::clone(&sockets));
            handle.spawn(direction.receiver_name(), move || {
                run_receiver(&shared, &sockets, direction)
            })?;
        }
        tracing::info!(
            listen = %local_addr,
            forward = %config.forward,
            via = %forward_local_addr,
            client = %config.client,
            seed = config.seed,
            "netem relay started"
        );
        Ok(handle)
    }
}

/// A running relay. Dropping it stops it, as [`stop`](RelayHandle::stop) does.
#[derive(Debug)]
pub struct RelayHandle {
    /// The addresses, counters and impairment: what [`RelayHandle`] dereferences to.
    control: RelayControl,
    shared: Arc<Shared>,
    forward_local_addr: SocketAddr,
    threads: Vec<(&'static str, JoinHandle<()>)>,
}

/// The owner reads and changes the relay as any [`RelayControl`] does (`local_addr`,
/// `forward_addr`, `clock`, `stats`, `config`, `set_config`, `update_config`, …).
impl std::ops::Deref for RelayHandle {
    type Target = RelayControl;
    fn deref(&self) -> &RelayControl {
        &self.control
    }
}

impl RelayHandle {
    /// The address the server sees the relay's packets come from.
    pub fn forward_local_addr(&self) -> SocketAddr {
        self.forward_local_addr
    }

    /// A cloneable handle on the counters and the impairment, for other threads (the HTTP
    /// API).
    pub fn control(&self) -> RelayControl {
        self.control.clone()
    }

    /// Run the relay's threads (the timer and both receivers) under `SCHED_FIFO` at
    /// `priority` (1–99).
    ///
    /// Opt-in, for machines where other processes load every core: a normal thread woken from
    /// its sleep may wait milliseconds for a CPU, and then both the arrival stamps and the
    /// release times are late by that much. A real-time thread preempts them. The threads
    /// still sleep between packets (they spin at most [`SPIN_MARGIN`] per release), and the
    /// kernel's real-time throttling leaves other threads 5 % of each CPU even under a flood.
    /// Needs root or `CAP_SYS_NICE`; on error some threads may already have been changed.
    #[cfg(unix)]
    pub fn set_realtime_priority(&self, priority: u8) -> Result<(), RelayError> {
        use std::os::unix::thread::JoinHandleExt;

        for (_, thread) in &self.threads {
            // SAFETY: the thread is neither joined nor detached while we hold its JoinHandle.
            unsafe { teleop_deadline::set_thread_realtime(thread.as_pthread_t(), priority) }
                .map_err(|source| RelayError::Realtime { priority, source })?;
        }
        tracing::info!(priority, "netem relay threads run under SCHED_FIFO");
        Ok(())
    }

    /// Whether all relay threads are still running (false after a panic in one of them).
    pub fn is_running(&self) -> bool {
        !self.shared.stop.load(Ordering::Relaxed)
            && self.threads.iter().all(|(_, t)| !t.is_finished())
    }

    /// Stop the relay: signal the threads, join them (within about [`RECV_TIMEOUT`]), close
    /// the sockets, and return the final counters. Packets still held by the model are not
    /// sent; they are counted in `in_queue`.
    pub fn stop(mut self) -> Result<RelayStats, RelayError> {
        self.shutdown()?;
        Ok(self.shared.stats())
    }

    fn spawn(
        &mut self,
        name: &'static str,
        body: impl FnOnce() + Send + 'static,
    ) -> Result<(), RelayError> {
        let thread = thread::Builder::new()
            .name(name.to_owned())
            .spawn(body)
            .map_err(|source| RelayError::Spawn { name, source })?;
        self.threads.push((name, thread));
        Ok(())
    }

    /// Signal every thread, join them all, report the first that panicked.
    fn shutdown(&mut self) -> Result<(), RelayError> {
        {
            let _state = self.shared.lock();
            self.shared.stop.store(true, Ordering::Relaxed);
            self.shared.kicked.store(true, Ordering::Relaxed);
        }
        self.shared.wake.notify_all();
        let mut result = Ok(());
        for (name, thread) in self.threads.drain(..) {
            if thread.join().is_err() && result.is_ok() {
                result = Err(RelayError::Panicked(name));
            }
        }
        result
    }
}

impl Drop for RelayHandle {
    fn drop(&mut self) {
        if let Err(err) = self.shutdown() {
            tracing::error!(%err, "netem relay stopped with an error");
        }
    }
}

/// A cloneable handle on a relay's counters and impairment (from [`RelayHandle::control`]),
/// for threads other than the owner's, such as the HTTP API.
///
/// It does not keep the relay running: once the [`RelayHandle`] is stopped or dropped, it
/// reads the final counters, and config changes no longer reach any packet.
#[derive(Debug, Clone)]
pub struct RelayControl {
    shared: Arc<Shared>,
    local_addr: SocketAddr,
    forward_addr: SocketAddr,
}

impl RelayControl {
    /// The listen socket's address (where the client sends).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// The server's address.
    pub fn forward_addr(&self) -> SocketAddr {
        self.forward_addr
    }

    /// The relay's time base (µs since start).
    pub fn clock(&self) -> Clock {
        self.shared.clock
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> RelayStats {
        self.shared.stats()
    }

    /// The impairment as last set: what packets arriving from now on get.
    pub fn config(&self) -> PathConfig {
        self.shared.live.get()
    }

    /// How many times each direction's impairment has changed since the start: (down, up).
    pub fn config_changes(&self) -> (u64, u64) {
        self.shared.live.changes()
    }

    /// Change the impairment of both directions now, live. Packets that arrive (by their
    /// kernel timestamp) from now on get `config`; packets already held keep their release
    /// times (see [`Netem::set_config`] for what carries over). Validates both directions
    /// before changing either; on error nothing changes.
    pub fn set_config(&self, config: PathConfig) -> Result<(), ConfigError> {
        self.update_config::<ConfigError>(|_| Ok(config.clone()))
            .map(drop)
    }

    /// Read-modify-write of the impairment, as [`set_config`](Self::set_config): `change`
    /// gets the config in force and returns the new one (or an error, which changes
    /// nothing). Concurrent changes are serialised, none is lost; the relay's threads are
    /// not held up (they see the change with one atomic load per packet). Returns the new
    /// config.
    pub fn update_config<E: From<ConfigError>>(
        &self,
        change: impl FnOnce(&PathConfig) -> Result<PathConfig, E>,
    ) -> Result<PathConfig, E> {
        let new = self.shared.live.update(&self.shared.clock, change)?;
        tracing::info!(
            down = %serde_json::to_string(&new.down).unwrap_or_default(),
            up = %serde_json::to_string(&new.up).unwrap_or_default(),
            "netem impairment changed"
        );
        Ok(new)
    }
}

/// A datagram in flight: its payload and the size of the IP and UDP headers it carries on the
/// wire, which the rate limit counts (as tc-netem counts whole packets).
#[derive(Debug, Clone)]
struct Datagram {
    bytes: Box<[u8]>,
    header_len: u8,
}

impl Payload for Datagram {
    fn wire_len(&self) -> usize {
        self.bytes.len() + usize::from(self.header_len)
    }
}

/// IP + UDP header bytes for packets to or from `addr`: 20 + 8 (IPv4) or 40 + 8 (IPv6).
fn header_len(addr: &SocketAddr) -> u8 {
    match addr {
        SocketAddr::V4(_) => 28,
        SocketAddr::V6(_) => 48,
    }
}

#[derive(Debug)]
struct Sockets {
    listen: UdpSocket,
    forward: UdpSocket,
    listen_header_len: u8,
    forward_header_len: u8,
}

/// What the threads share.
#[derive(Debug)]
struct Shared {
    clock: Clock,
    seed: u64,
    state: Mutex<State>,
    /// The timer thread waits here; notified when `kicked` is set.
    wake: Condvar,
    /// The timer must re-plan (a packet is due before its deadline, or a stop). Written with
    /// `state` locked, so that the condition-variable wait cannot miss it; read without the
    /// lock while the timer spins.
    kicked: AtomicBool,
    /// Threads exit when set. Written with `state` locked.
    stop: AtomicBool,
    down_io: IoCounters,
    up_io: IoCounters,
    /// The impairment as last set, with its own lock (never taken before `state`).
    live: LiveConfig,
}

/// What the lock guards.
#[derive(Debug)]
struct State {
    path: Path<Datagram>,
    /// Who the client is, and the peers on their way through a handshake.
    peers: Peers,
    /// The release time the timer thread is waiting for, µs (`None`: for a new packet).
    timer_wake_us: Option<u64>,
}

impl Shared {
    /// The state, even if a thread panicked holding the lock: the counters and the model are
    /// still worth reading, and the panic is reported by [`RelayHandle::stop`].
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn io(&self, direction: Direction) -> &IoCounters {
        match direction {
            Direction::Down => &self.down_io,
            Direction::Up => &self.up_io,
        }
    }

    fn stats(&self) -> RelayStats {
        let (down, up, client) = {
            let state = self.lock();
            let (down, up) = state.path.stats();
            (down, up, state.peers.client())
        };
        RelayStats {
            elapsed_s: self.clock.epoch().elapsed().as_secs_f64(),
            seed: self.seed,
            client,
            down: self.down_io.snapshot(down),
            up: self.up_io.snapshot(up),
        }
    }
}

/// `a` is a deadline strictly earlier than `b` (`None`: never).
fn earlier(a: Option<u64>, b: Option<u64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a < b,
        (Some(_), None) => true,
        (None, _) => false,
    }
}

/// Log the first occurrence of a recurring socket error and then every power of two.
fn log_socket_error(what: &str, count: u64, err: &io::Error) {
    if count.is_power_of_two() {
        tracing::warn!(%err, count, "netem relay: {what}");
    }
}

/// Receiver thread of `direction`: socket → model.
fn run_receiver(shared: &Shared, sockets: &Sockets, direction: Direction) {
    let (socket, header_len) = match direction {
        Direction::Down => (&sockets.listen, sockets.forward_header_len),
        Direction::Up => (&sockets.forward, sockets.listen_header_len),
    };
    // A socket reports ICMP errors about the packets *it* sent: the other direction's.
    let outbound = match direction {
        Direction::Down => Direction::Up,
        Direction::Up => Direction::Down,
    };
    let mut buf = vec![0u8; MAX_DATAGRAM];
    let mut last_arrival_us = 0;
    let mut follower = Follower::new(direction);
    while !shared.stop.load(Ordering::Relaxed) {
        let Received { len, from, age } = match rx::recv(socket, &mut buf) {
            Ok(received) => received,
            Err(err) => {
                match err.kind() {
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {}
                    io::ErrorKind::Interrupted => {}
                    io::ErrorKind::ConnectionRefused => {
                        let n = shared.io(outbound).count(IoEvent::Unreachable);
                        log_socket_error("destination port unreachable", n, &err);
                    }
                    _ => {
                        let n = shared.io(direction).count(IoEvent::RecvError);
                        log_socket_error("receive failed", n, &err);
                        // Do not spin on an error that persists.
                        thread::sleep(Duration::from_millis(1));
                    }
                }
                continue;
            }
        };
        // The delay counts from when the kernel took the datagram in (see `rx`), not from when
        // this thread got to it; kept monotonic, as the model expects.
        let now_us = shared.clock.now_us();
        let age_us = age.map_or(0, |age| u64::try_from(age.as_micros()).unwrap_or(u64::MAX));
        let arrival_us = now_us.saturating_sub(age_us).max(last_arrival_us);
        last_arrival_us = arrival_us;
        let bytes = &buf[..len];

        let mut state = shared.lock();
        if direction == Direction::Down {
            let before = state.peers.client();
            let verdict = state.peers.on_down(arrival_us, from, bytes);
            log_new_client(before, state.peers.client());
            if verdict == Verdict::Foreign {
                drop(state);
                let n = shared.down_io.count(IoEvent::Foreign);
                if n.is_power_of_two() {
                    tracing::warn!(
                        from = %from,
                        count = n,
                        "netem relay: dropped a datagram from a sender that is not the client"
                    );
                }
                continue;
            }
        }
        let datagram = Datagram {
            bytes: bytes.into(),
            header_len,
        };
        let link: &mut Netem<Datagram> = match direction {
            Direction::Down => &mut state.path.down,
            Direction::Up => &mut state.path.up,
        };
        follower.sync(&shared.live, arrival_us, link);
        link.handle_packet(arrival_us, datagram);
        let next = link.poll_timeout();
        if earlier(next, state.timer_wake_us) {
            state.timer_wake_us = next;
            shared.kicked.store(true, Ordering::Relaxed);
            drop(state);
            shared.wake.notify_one();
        }
    }
}

/// Log a change of client (from `before` to `after`).
fn log_new_client(before: Option<SocketAddr>, after: Option<SocketAddr>) {
    if let (Some(client), true) = (after, before != after) {
        tracing::info!(client = %client, previous = ?before, "netem client bound");
    }
}

/// Timer thread: model → sockets, at the release times.
fn run_timer(shared: &Shared, sockets: &Sockets) {
    let mut down: Vec<Datagram> = Vec::new();
    let mut up: Vec<Datagram> = Vec::new();
    let mut up_to: Vec<Option<SocketAddr>> = Vec::new();
    loop {
        let next = {
            let mut state = shared.lock();
            let now_us = shared.clock.now_us();
            take_due(&mut state.path.down, now_us, &mut down, &shared.down_io);
            take_due(&mut state.path.up, now_us, &mut up, &shared.up_io);
            let before = state.peers.client();
            up_to.extend(
                up.iter()
                    .map(|datagram| state.peers.route_up(now_us, &datagram.bytes)),
            );
            log_new_client(before, state.peers.client());
            let next = state.path.poll_timeout();
            state.timer_wake_us = next;
            shared.kicked.store(false, Ordering::Relaxed);
            next
        };

        for datagram in down.drain(..) {
            let result = sockets.forward.send(&datagram.bytes).map(drop);
            count_send(&shared.down_io, result);
        }
        for (datagram, to) in up.drain(..).zip(up_to.drain(..)) {
            match to {
                Some(client) => {
                    let result = sockets.listen.send_to(&datagram.bytes, client).map(drop);
                    count_send(&shared.up_io, result);
                }
                None => {
                    shared.up_io.count(IoEvent::NoPeer);
                }
            }
        }

        if shared.stop.load(Ordering::Relaxed) {
            return;
        }
        wait_for(shared, next);
    }
}

/// Move every packet due at `now_us` out of `link` into `out`, recording how late each is.
fn take_due(link: &mut Netem<Datagram>, now_us: u64, out: &mut Vec<Datagram>, io: &IoCounters) {
    while let Some(at_us) = link.poll_timeout().filter(|&at| at <= now_us) {
        let Some(datagram) = link.poll_transmit(now_us) else {
            break;
        };
        io.record_lateness(now_us - at_us);
        out.push(datagram);
    }
}

fn count_send(io: &IoCounters, result: io::Result<()>) {
    match result {
        Ok(()) => {
            io.count(IoEvent::Sent);
        }
        Err(err) if err.kind() == io::ErrorKind::ConnectionRefused => {
            let n = io.count(IoEvent::Unreachable);
            log_socket_error("destination port unreachable", n, &err);
        }
        Err(err) => {
            let n = io.count(IoEvent::SendError);
            log_socket_error("send failed", n, &err);
        }
    }
}

/// Wait until the release time `next_us` (forever if `None`), or until kicked or stopped:
/// on the condition variable until [`SPIN_MARGIN`] before the deadline, then spinning.
fn wait_for(shared: &Shared, next_us: Option<u64>) {
    let interrupted = || shared.kicked.load(Ordering::Relaxed);
    let Some(next_us) = next_us else {
        let state = shared.lock();
        let _state = shared
            .wake
            .wait_while(state, |_| !interrupted())
            .unwrap_or_else(PoisonError::into_inner);
        return;
    };
    let deadline = shared.clock.instant_at(next_us);
    let coarse = deadline.checked_sub(SPIN_MARGIN);
    if let Some(coarse) = coarse.filter(|&coarse| coarse > Instant::now()) {
        let state = shared.lock();
        let timeout = coarse.saturating_duration_since(Instant::now());
        let (_state, _) = shared
            .wake
            .wait_timeout_while(state, timeout, |_| !interrupted())
            .unwrap_or_else(PoisonError::into_inner);
    }
    spin_until(deadline, interrupted);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn handle_can_be_shared_between_threads() {
        fn send_sync<T: Send + Sync>() {}
        send_sync::<RelayHandle>();
        send_sync::<RelayError>();
    }

    #[test]
    fn earlier_treats_none_as_never() {
        assert!(earlier(Some(1), None));
        assert!(earlier(Some(1), Some(2)));
        assert!(!earlier(Some(2), Some(2)));
        assert!(!earlier(None, Some(2)));
        assert!(!earlier(None, None));
    }

    #[test]
    fn wire_length_counts_ip_and_udp_headers() {
        let v4: SocketAddr = "127.0.0.1:1".parse().unwrap();
        let v6: SocketAddr = "[::1]:1".parse().unwrap();
        let d = Datagram {
            bytes: vec![0; 100].into(),
            header_len: header_len(&v4),
        };
        assert_eq!(d.wire_len(), 128);
        assert_eq!(header_len(&v6), 48);
    }
}
