//! The messages themselves: what the stations say to each other (docs/ARCHITECTURE.md#what-travels-per-mode, docs/ARCHITECTURE.md#transport, docs/ARCHITECTURE.md#safety-in-one-place-each).
//!
//! Real-time messages ([`PositionCommand`] downstream; [`ParameterUpdate`], [`ForceSample`]
//! upstream; [`WaveVariable`] both ways) travel as QUIC datagrams, latest wins. Control
//! messages ([`Hello`], [`ModeSwitch`], [`ModeAck`], [`EStop`], `Reset`, [`Heartbeat`],
//! [`SafetyState`]) travel on the reliable control stream. [`Message::channel`] says which is which.
//!
//! # Coordinates and units
//!
//! - 3-D positions and velocities are in the master frame, in mm and mm/s, after motion
//!   scaling (docs/ARCHITECTURE.md#units-and-conventions).
//! - A *tool-axis coordinate* is a scalar position along the tool axis in mm, positive into
//!   the environment, with one origin shared by every tool-axis field (`x_s_mm`,
//!   `surface_mm`, [`WaveVariable::x_mm`]). A penetration is a tool-axis coordinate minus
//!   [`ParameterUpdate::surface_mm`].
//! - Forces are in N along the tool axis, compressive (resisting penetration) positive.
//! - Times are µs since the *sender's* session start, on the sender's clock, unless a field
//!   says otherwise.
//!
//! The declaration order of enum variants is the wire format (bincode encodes the variant
//! index): never reorder them; append new ones and bump [`PROTOCOL_VERSION`].
//!
//! [`PROTOCOL_VERSION`]: crate::PROTOCOL_VERSION

pub use crate::estop::{EStopOrigin, EStopReason};
use crate::mode::Mode;
pub use crate::role::Role;
pub use crate::safety::SafetyState;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The index of the tool axis in 3-D positions: z, the insertion direction (thesis Fig. 4.4).
/// Contact estimation and rendering run along this axis (docs/ARCHITECTURE.md#units-and-conventions).
pub const TOOL_AXIS: usize = 2;

/// Downstream, every master loop tick: where the master wants the slave's tool tip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionCommand {
    /// Master tool-tip position in mm, master frame, after motion scaling.
    pub x_mm: [f64; 3],
    /// Master tool-tip velocity in mm/s, master frame, after motion scaling.
    pub xdot_mm_s: [f64; 3],
    /// The model the master renders: the sequence number of the envelope that brought the
    /// [`ParameterUpdate`] it renders (`None`: it renders none yet). The slave's contact guard
    /// limits the penetration beyond the detected surface until a command says the master
    /// renders a model (docs/ARCHITECTURE.md#first-contact).
    pub model_version: Option<u64>,
}

/// The parameters of a contact model, as the slave's estimator publishes them.
///
/// Only the Hunt-Crossley variant has an exponent, so a Kelvin-Voigt update cannot carry a
/// meaningless `n`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ContactParams {
    /// Kelvin-Voigt, F = K x + B ẋ (eq. 4.1).
    Kv {
        /// Stiffness K in N/mm.
        k: f64,
        /// Damping B in N·s/mm.
        b: f64,
    },
    /// Hunt-Crossley, F = K xⁿ + B xⁿ ẋ (eq. 4.2).
    Hc {
        /// Stiffness K in N/mmⁿ.
        k: f64,
        /// Damping B in N·s/mm⁽ⁿ⁺¹⁾.
        b: f64,
        /// Exponent n, dimensionless.
        n: f64,
    },
}

impl ContactParams {
    /// The model's lower-case name, `kv` or `hc`, as the mode names spell it.
    pub const fn name(&self) -> &'static str {
        match self {
            ContactParams::Kv { .. } => "kv",
            ContactParams::Hc { .. } => "hc",
        }
    }
}

/// Upstream, after each estimator step: the environment model the master renders from
/// (modes `kv`, `hc` and `auto`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParameterUpdate {
    /// The model and its physical parameters (K > 0, B ≥ 0, n in range: passive).
    pub params: ContactParams,
    /// Estimated surface position, a tool-axis coordinate in mm.
    pub surface_mm: f64,
    /// Forgetting factor λ used for this step (eq. 6.7), dimensionless, in (0, 1].
    pub lambda: f64,
    /// Estimation error e = F_s − F_model in N (eq. 4.8).
    pub e_est_n: f64,
    /// How far the slave trusts the model, in [0, 1]; `auto` blends wave variables in as it
    /// falls.
    pub confidence: f64,
    /// True when the slave vouches for these parameters: it is in contact and the estimate
    /// is trusted. When false the master must not render them (it holds the last trusted
    /// set, fades it out or hands over to the fallback, docs/ARCHITECTURE.md#safety-in-one-place-each).
    pub valid: bool,
    /// The slave sample these parameters were estimated from, µs since the slave's session
    /// start. Never later than the envelope's `sent_us`.
    pub sample_us: u64,
}

/// Upstream in modes `direct` and `spring`: the slave's measured state along the tool axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ForceSample {
    /// Measured contact force F_s in N, compressive positive.
    pub force_n: f64,
    /// Slave tool-tip position x_s, a tool-axis coordinate in mm.
    pub x_s_mm: f64,
    /// Slave tool-tip velocity ẋ_s along the tool axis in mm/s, positive into the
    /// environment.
    pub xdot_s_mm_s: f64,
}

/// Which way a wave variable travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum WaveDirection {
    /// u = (b ẋ + F)/√(2b), master to slave.
    U,
    /// v = (b ẋ − F)/√(2b), slave to master.
    V,
}

/// A wave variable (Niemeyer–Slotine, docs/ARCHITECTURE.md#algorithms-beyond-the-thesis), sent in `wave` mode and, in `auto`,
/// while the fallback is active.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveVariable {
    /// u (master to slave) or v (slave to master).
    pub direction: WaveDirection,
    /// The wave value in √(N·mm/s).
    pub value: f64,
    /// u: the energy the master port has absorbed so far, mJ — the budget the slave's drift
    /// correction fades by (docs/ARCHITECTURE.md, "Wave variables"); v: 0. (The field kept
    /// its name, bounds and place from the wave integral it once was meant to carry, so the
    /// bytes on the wire did not change.)
    pub integral: f64,
    /// The sender's tool-tip position, a tool-axis coordinate in mm, for position-drift
    /// correction.
    pub x_mm: f64,
    /// Wave impedance b in N·s/mm; both ends must use the same value.
    pub b_n_s_mm: f64,
}

/// Identifies one session (one connection between a master and a slave); chosen at random
/// by the master. Displayed as 16 hex digits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct SessionId(pub u64);

impl fmt::Display for SessionId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// The first message on the control stream, each way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// The protocol version the sender speaks; must equal its envelope's version.
    pub protocol_version: u16,
    /// The session this connection belongs to.
    pub session_id: SessionId,
    /// The sender's role.
    pub role: Role,
}

/// Request to change the feedback mode at an agreed point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModeSwitch {
    /// The mode to switch to.
    pub mode: Mode,
    /// The switch point, in the sender's sequence space: the sender produces its envelopes
    /// with `seq ≥ at_seq` in the new mode, and the receiver switches when it handles the
    /// first of them.
    pub at_seq: u64,
}

/// Acceptance of a [`ModeSwitch`], echoing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModeAck {
    /// The mode switched to.
    pub mode: Mode,
    /// The `at_seq` of the switch acknowledged (the requester's sequence space).
    pub at_seq: u64,
}

/// Emergency stop, from either station: the sender's own latch holds. Latched until a reset:
/// [`Message::Reset`] from the master, or (a slave's own latch only) the slave's reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EStop {
    /// Why.
    pub reason: EStopReason,
}

/// Periodic on the control stream, each way: liveness, and NTP-style clock offset and
/// round-trip time.
///
/// Station A sends `t_send_us = t1`. Station B receives it at `t2` (B's clock) and later
/// sends its own heartbeat with `t_send_us = t3` and `echo = (t_echo_us = t1, t_recv_us =
/// t2)`. A receives that at `t4` and calls [`Heartbeat::clock_sample`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heartbeat {
    /// When this heartbeat was sent, µs on the sender's clock.
    pub t_send_us: u64,
    /// The last heartbeat the sender received from its peer; `None` until it has one.
    pub echo: Option<HeartbeatEcho>,
}

/// The part of a [`Heartbeat`] that reflects the peer's last heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeartbeatEcho {
    /// That heartbeat's `t_send_us`, copied unchanged: µs on the *receiver's* clock.
    pub t_echo_us: u64,
    /// When it arrived, µs on the sender's clock; not after [`Heartbeat::t_send_us`].
    pub t_recv_us: u64,
}

/// What one heartbeat exchange says about the link and the clocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockSample {
    /// Round-trip time in µs, excluding the time the peer held the heartbeat.
    pub rtt_us: u64,
    /// The peer's clock minus the local clock, in µs, assuming a symmetric path: a peer
    /// time t corresponds to local time t − `offset_us`.
    pub offset_us: i64,
}

impl Heartbeat {
    /// The round trip and clock offset, given this heartbeat's arrival time `t_arrival_us`
    /// on the local clock (NTP's t4).
    ///
    /// rtt = (t4 − t1) − (t3 − t2), offset = ((t2 − t1) + (t3 − t4)) / 2, with t1..t3 as in
    /// the type's documentation. `None` without an echo, or when the times are inconsistent
    /// (a negative round trip, e.g. an echo of a heartbeat not yet sent).
    pub fn clock_sample(&self, t_arrival_us: u64) -> Option<ClockSample> {
        let echo = self.echo?;
        let (t1, t2) = (i128::from(echo.t_echo_us), i128::from(echo.t_recv_us));
        let (t3, t4) = (i128::from(self.t_send_us), i128::from(t_arrival_us));
        let rtt = (t4 - t1) - (t3 - t2);
        if t4 < t1 || t3 < t2 || rtt < 0 {
            return None;
        }
        Some(ClockSample {
            rtt_us: u64::try_from(rtt).ok()?,
            offset_us: i64::try_from(((t2 - t1) + (t3 - t4)).div_euclid(2)).ok()?,
        })
    }
}

/// Which transport a message uses (docs/ARCHITECTURE.md#transport).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// A QUIC datagram: unreliable, latest wins, older sequence numbers dropped.
    Datagram,
    /// The reliable, ordered control stream.
    Stream,
}

/// Everything that travels in an [`Envelope`](crate::Envelope).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Wire index 0. Downstream position command.
    PositionCommand(PositionCommand),
    /// Wire index 1. Upstream model parameters.
    ParameterUpdate(ParameterUpdate),
    /// Wire index 2. Upstream force, position and velocity.
    ForceSample(ForceSample),
    /// Wire index 3. Wave variable, either way.
    WaveVariable(WaveVariable),
    /// Wire index 4. Handshake.
    Hello(Hello),
    /// Wire index 5. Mode change request.
    ModeSwitch(ModeSwitch),
    /// Wire index 6. Mode change acknowledgement.
    ModeAck(ModeAck),
    /// Wire index 7. Emergency stop.
    EStop(EStop),
    /// Wire index 8. Downstream only: the master's operator reset the e-stop; clears every
    /// latch at the slave (the master's and the slave's own).
    Reset,
    /// Wire index 9. Liveness and clock synchronisation.
    Heartbeat(Heartbeat),
    /// Wire index 10. Upstream only: the slave's latches and alignment, whenever they change
    /// and with every new session.
    SafetyState(SafetyState),
}

impl Message {
    /// How many kinds of message there are.
    pub const KINDS: usize = 11;

    /// The kind's index in wire order (0 = `PositionCommand` … 10 = `SafetyState`).
    pub const fn kind_index(&self) -> usize {
        match self {
            Message::PositionCommand(_) => 0,
            Message::ParameterUpdate(_) => 1,
            Message::ForceSample(_) => 2,
            Message::WaveVariable(_) => 3,
            Message::Hello(_) => 4,
            Message::ModeSwitch(_) => 5,
            Message::ModeAck(_) => 6,
            Message::EStop(_) => 7,
            Message::Reset => 8,
            Message::Heartbeat(_) => 9,
            Message::SafetyState(_) => 10,
        }
    }

    /// The variant's name, for logs and metric labels.
    pub const fn name(&self) -> &'static str {
        match self {
            Message::PositionCommand(_) => "PositionCommand",
            Message::ParameterUpdate(_) => "ParameterUpdate",
            Message::ForceSample(_) => "ForceSample",
            Message::WaveVariable(_) => "WaveVariable",
            Message::Hello(_) => "Hello",
            Message::ModeSwitch(_) => "ModeSwitch",
            Message::ModeAck(_) => "ModeAck",
            Message::EStop(_) => "EStop",
            Message::Reset => "Reset",
            Message::Heartbeat(_) => "Heartbeat",
            Message::SafetyState(_) => "SafetyState",
        }
    }

    /// Datagram for the real-time signals, stream for control messages.
    pub const fn channel(&self) -> Channel {
        match self {
            Message::PositionCommand(_)
            | Message::ParameterUpdate(_)
            | Message::ForceSample(_)
            | Message::WaveVariable(_) => Channel::Datagram,
            Message::Hello(_)
            | Message::ModeSwitch(_)
            | Message::ModeAck(_)
            | Message::EStop(_)
            | Message::Reset
            | Message::Heartbeat(_)
            | Message::SafetyState(_) => Channel::Stream,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn heartbeat(t1: u64, t2: u64, t3: u64) -> Heartbeat {
        Heartbeat {
            t_send_us: t3,
            echo: Some(HeartbeatEcho {
                t_echo_us: t1,
                t_recv_us: t2,
            }),
        }
    }

    #[test]
    fn clock_sample_recovers_offset_and_rtt() {
        // Peer clock = local + 5000 µs; 300 µs each way; the peer holds it for 1000 µs.
        // t1 = 10_000 (local), t2 = 10_300 + 5000, t3 = t2 + 1000, t4 = 11_300 + 300.
        let hb = heartbeat(10_000, 15_300, 16_300);
        let s = hb.clock_sample(11_600).unwrap();
        assert_eq!(s.rtt_us, 600);
        assert_eq!(s.offset_us, 5_000);
        // A peer clock behind the local one gives a negative offset.
        let hb = heartbeat(10_000, 2_300, 3_300);
        let s = hb.clock_sample(11_600).unwrap();
        assert_eq!((s.rtt_us, s.offset_us), (600, -8_000));
    }

    #[test]
    fn clock_sample_splits_an_asymmetric_path_evenly() {
        // Same clocks, 100 µs out, 500 µs back: the offset estimate is off by half the
        // asymmetry, (100 − 500)/2 = −200, as NTP's is.
        let s = heartbeat(0, 100, 100).clock_sample(600).unwrap();
        assert_eq!((s.rtt_us, s.offset_us), (600, -200));
    }

    #[test]
    fn clock_sample_needs_a_consistent_echo() {
        let no_echo = Heartbeat {
            t_send_us: 5,
            echo: None,
        };
        assert_eq!(no_echo.clock_sample(10), None);
        // Arrives before the echoed heartbeat was sent.
        assert_eq!(heartbeat(100, 0, 0).clock_sample(50), None);
        // The peer held it longer than the whole round trip.
        assert_eq!(heartbeat(0, 0, 1_000).clock_sample(10), None);
        // Sent before it received what it echoes.
        assert_eq!(heartbeat(0, 10, 5).clock_sample(20), None);
        // Extremes do not overflow: an offset beyond i64 is reported as no sample.
        assert_eq!(heartbeat(0, u64::MAX, u64::MAX).clock_sample(0), None);
        let s = heartbeat(0, u64::MAX / 4, u64::MAX / 4)
            .clock_sample(0)
            .unwrap();
        assert_eq!((s.rtt_us, s.offset_us), (0, (u64::MAX / 4) as i64));
    }

    #[test]
    fn estop_reason_codes_round_trip() {
        for code in [0u16, 1, 2, 3, 4, 5, 6, 7, 999, u16::MAX] {
            assert_eq!(EStopReason::from(code).code(), code);
        }
        let named = [
            EStopReason::Unspecified,
            EStopReason::Operator,
            EStopReason::Watchdog,
            EStopReason::ForceLimit,
            EStopReason::WorkspaceLimit,
            EStopReason::SpeedLimit,
            EStopReason::Protocol,
        ];
        for (code, reason) in named.into_iter().enumerate() {
            assert_eq!(EStopReason::from(code as u16), reason);
            assert_eq!(reason.code(), code as u16);
        }
        assert_eq!(EStopReason::from(7), EStopReason::Other(7));
        assert_eq!(EStopReason::Other(42).to_string(), "code 42");
    }

    #[test]
    fn channels_follow_the_design() {
        let pc = Message::PositionCommand(PositionCommand {
            x_mm: [0.0; 3],
            xdot_mm_s: [0.0; 3],
            model_version: None,
        });
        assert_eq!(pc.channel(), Channel::Datagram);
        assert_eq!(Message::Reset.channel(), Channel::Stream);
        assert_eq!(
            Message::EStop(EStop {
                reason: EStopReason::Operator
            })
            .channel(),
            Channel::Stream
        );
    }

    #[test]
    fn session_id_displays_as_16_hex_digits() {
        assert_eq!(SessionId(0xab).to_string(), "00000000000000ab");
    }
}
