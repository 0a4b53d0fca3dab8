//! What the slave core tells its shell: the changes a shell logs, records or shows, so that
//! it never has to diff status snapshots to find them. Drained with
//! [`SlaveCore::poll_event`](crate::SlaveCore::poll_event), oldest first.

use crate::safety::Watchdog;
pub use teleop_wire::EStopOrigin;
use teleop_wire::{EStopReason, Mode};

/// A target limit of the slave (see [`limit_target`](crate::safety::limit_target)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// The measured force held the target back.
    Force,
    /// The target was clamped to the workspace.
    Workspace,
    /// The target was slowed to the speed limit.
    Speed,
}

impl LimitKind {
    /// Its name in logs and records.
    pub fn name(self) -> &'static str {
        match self {
            LimitKind::Force => "force",
            LimitKind::Workspace => "workspace",
            LimitKind::Speed => "speed",
        }
    }
}

teleop_wire::session_events! {
    /// One thing that happened in the slave core: the session's lifecycle (see
    /// [`teleop_wire::session_events!`]), then the slave's own.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub enum SlaveEvent {
        /// The master asked for a mode switch, applied at its sequence point.
        ModeRequested {
            /// The mode asked for.
            mode: Mode,
            /// The first command sequence number it applies to.
            at_seq: u64,
        },
        /// The mode changed (and the acknowledgement was sent).
        ModeChanged {
            /// The mode before.
            from: Mode,
            /// The mode now.
            to: Mode,
        },
        /// Contact detected: the estimator runs.
        Contact {
            /// The detected surface, mm.
            surface_mm: Option<f64>,
        },
        /// Contact released.
        ContactReleased,
        /// The command watchdog changed state.
        Watchdog {
            /// The state before.
            from: Watchdog,
            /// The state now.
            to: Watchdog,
        },
        /// The e-stop latched: the target holds.
        EStopLatched {
            /// Why: this station's reason (the force limit among them), or the one the master sent.
            reason: EStopReason,
            /// This station, or the master.
            origin: EStopOrigin,
        },
        /// One origin's latch was cleared (by a reset on the master, or — the slave's own
        /// only — by the slave's reset).
        EStopCleared {
            /// This station's latch, or the master's.
            origin: EStopOrigin,
        },
        /// No latch holds any more: the robot waits for alignment.
        EStopReset,
        /// The robot stopped following the commands (a latch, a watchdog hold, a new
        /// session): it holds at `hold_mm` until the stylus is within `align_mm` of it.
        Aligning {
            /// The held position target, mm.
            hold_mm: f64,
        },
        /// The stylus came within `align_mm` of the held position: following again.
        Engaged {
            /// How far the command was from the target when it re-engaged, mm.
            distance_mm: f64,
        },
        /// A target limit started (`active`) or stopped holding the target back.
        Limit {
            /// Which limit.
            kind: LimitKind,
            /// Whether it acts now.
            active: bool,
            /// Samples it has limited so far.
            count: u64,
        },
    }
}
