//! What the master core tells its shell: the changes a shell logs, records or shows, so that
//! it never has to diff status snapshots to find them. Drained with
//! [`MasterCore::poll_event`](crate::MasterCore::poll_event), oldest first.

pub use teleop_wire::EStopOrigin;
use teleop_wire::{ClockSample, EStopReason, Mode};

teleop_wire::session_events! {
    /// One thing that happened in the master core: the session's lifecycle (see
    /// [`teleop_wire::session_events!`]), then the master's own.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub enum MasterEvent {
        /// A mode switch was asked of the slave (also when re-announced on a new session).
        ModeRequested {
            /// The mode asked for.
            mode: Mode,
        },
        /// The slave acknowledged a mode switch; the master follows at `at_seq`.
        ModeAcknowledged {
            /// The mode the slave switched to.
            mode: Mode,
            /// The first upstream sequence number that reflects it.
            at_seq: u64,
        },
        /// The rendered mode changed (a cross-fade from `from` begins).
        ModeChanged {
            /// The mode rendered before.
            from: Mode,
            /// The mode rendered now.
            to: Mode,
        },
        /// The e-stop latched: the force fades to zero.
        EStopLatched {
            /// Why: this station's reason, or the one the slave sent.
            reason: EStopReason,
            /// This station, or the slave.
            origin: EStopOrigin,
        },
        /// No latch holds any more ([`MasterCore::reset`](crate::MasterCore::reset), or the
        /// slave's report that its own latch cleared).
        EStopReset,
        /// The slave reports that it waits for alignment: it holds at `hold_mm` until the
        /// stylus is close enough.
        Aligning {
            /// The slave's held position, mm.
            hold_mm: f64,
        },
        /// The slave reports that it follows the commands again.
        Engaged,
        /// No real-time message from the slave for `stale_after_ms` (after first contact): the
        /// force fades out.
        LinkStale {
            /// Age of the newest upstream message, ms (None: none yet this lifetime).
            link_age_ms: Option<f64>,
        },
        /// The slave is heard again: the force fades back in.
        LinkFresh,
        /// A heartbeat echo gave a new clock sample.
        Clock(ClockSample),
    }
}
