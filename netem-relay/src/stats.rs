//! Counters of a running relay: the model's per-direction [`Stats`] plus what the sockets did.

use std::fmt;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use teleop_netem::Stats;

/// A packet released this much later than the model scheduled it counts in
/// [`DirectionStats::late_over_200us`].
pub const LATE_THRESHOLD_US: u64 = 200;

/// A snapshot of a relay's counters (see [`RelayHandle::stats`](crate::RelayHandle::stats)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RelayStats {
    /// Seconds since the relay started (its time base's zero).
    pub elapsed_s: f64,
    /// The seed the impairment draws come from.
    pub seed: u64,
    /// The client, once known (see [`ClientPolicy`](crate::ClientPolicy)): the only sender
    /// whose datagrams go down, and where the up direction delivers.
    pub client: Option<SocketAddr>,
    /// Client → server (master → slave).
    pub down: DirectionStats,
    /// Server → client (slave → master).
    pub up: DirectionStats,
}

/// Counters of one direction.
///
/// The model's counters (flattened in JSON) balance as [`Stats::is_balanced`] says; the
/// socket counters split `delivered` (released by the model) further:
/// `delivered = sent + send_errors + unreachable + no_peer`, except for the few packets of a
/// batch still being sent when the snapshot is taken. `foreign` counts datagrams that never
/// entered the model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DirectionStats {
    /// What the impairment model did (received, delivered, dropped_loss, dropped_queue,
    /// duplicated, reordered, in_queue).
    #[serde(flatten)]
    pub model: Stats,
    /// Datagrams the socket accepted for sending.
    pub sent: u64,
    /// Sends that failed (other than `unreachable`).
    pub send_errors: u64,
    /// ICMP "port unreachable" reports for this direction's destination: the peer's port was
    /// closed (counted on the failing send or the receive that reported it).
    pub unreachable: u64,
    /// Released packets with nowhere to go: up-direction packets before there is a client
    /// (or a peer they are addressed to).
    pub no_peer: u64,
    /// Datagrams from a sender that is not the client, dropped at the listen socket before
    /// the model (down only; the forward socket takes nothing but the server's).
    #[serde(default)]
    pub foreign: u64,
    /// Failed receives on this direction's inbound socket (other than timeouts).
    pub recv_errors: u64,
    /// Largest lateness of a release, µs: the time the relay took it out of the model minus
    /// the time the model scheduled it (the timer's own error, before the send call).
    pub late_max_us: u64,
    /// Releases later than [`LATE_THRESHOLD_US`] (200 µs) after their scheduled time.
    pub late_over_200us: u64,
}

impl fmt::Display for DirectionStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.model;
        write!(
            f,
            "rx {} tx {} lost {} qdrop {} dup {} reord {} held {}",
            m.received,
            self.sent,
            m.dropped_loss,
            m.dropped_queue,
            m.duplicated,
            m.reordered,
            m.in_queue
        )?;
        let errors = self.send_errors + self.unreachable + self.no_peer + self.recv_errors;
        if errors > 0 {
            write!(
                f,
                " err(send {} unreach {} nopeer {} recv {})",
                self.send_errors, self.unreachable, self.no_peer, self.recv_errors
            )?;
        }
        if self.foreign > 0 {
            write!(f, " foreign {}", self.foreign)?;
        }
        write!(f, " late_max {}us", self.late_max_us)
    }
}

impl fmt::Display for RelayStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "t={:.1}s down: {} | up: {}",
            self.elapsed_s, self.down, self.up
        )
    }
}

/// The socket-side counters of one direction, shared by the threads (relaxed atomics: each is
/// an independent count).
#[derive(Debug, Default)]
pub(crate) struct IoCounters {
    sent: AtomicU64,
    send_errors: AtomicU64,
    unreachable: AtomicU64,
    no_peer: AtomicU64,
    foreign: AtomicU64,
    recv_errors: AtomicU64,
    late_max_us: AtomicU64,
    late_over: AtomicU64,
}

/// Which socket counter to bump.
#[derive(Debug, Clone, Copy)]
pub(crate) enum IoEvent {
    Sent,
    SendError,
    Unreachable,
    NoPeer,
    Foreign,
    RecvError,
}

impl IoCounters {
    /// Count one event; returns the new count.
    pub(crate) fn count(&self, event: IoEvent) -> u64 {
        let counter = match event {
            IoEvent::Sent => &self.sent,
            IoEvent::SendError => &self.send_errors,
            IoEvent::Unreachable => &self.unreachable,
            IoEvent::NoPeer => &self.no_peer,
            IoEvent::Foreign => &self.foreign,
            IoEvent::RecvError => &self.recv_errors,
        };
        counter.fetch_add(1, Ordering::Relaxed) + 1
    }

    /// Record one release `late_us` after its scheduled time.
    pub(crate) fn record_lateness(&self, late_us: u64) {
        self.late_max_us.fetch_max(late_us, Ordering::Relaxed);
        if late_us > LATE_THRESHOLD_US {
            self.late_over.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// These counters joined to the model's.
    pub(crate) fn snapshot(&self, model: Stats) -> DirectionStats {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        DirectionStats {
            model,
            sent: get(&self.sent),
            send_errors: get(&self.send_errors),
            unreachable: get(&self.unreachable),
            no_peer: get(&self.no_peer),
            foreign: get(&self.foreign),
            recv_errors: get(&self.recv_errors),
            late_max_us: get(&self.late_max_us),
            late_over_200us: get(&self.late_over),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_flattens_the_model_counters() {
        let io = IoCounters::default();
        io.count(IoEvent::Sent);
        io.record_lateness(30);
        io.record_lateness(250);
        let d = io.snapshot(Stats {
            received: 3,
            delivered: 1,
            ..Stats::default()
        });
        assert_eq!((d.sent, d.late_max_us, d.late_over_200us), (1, 250, 1));
        let v = serde_json::to_value(d).unwrap();
        assert_eq!(v["received"], 3);
        assert_eq!(v["delivered"], 1);
        assert_eq!(v["sent"], 1);
        let back: DirectionStats = serde_json::from_value(v).unwrap();
        assert_eq!(back, d);
    }
}
