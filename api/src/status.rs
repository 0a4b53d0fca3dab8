//! The JSON shapes of the station endpoints (the contract in docs/API.md): status, sample,
//! history, live frames, commands. Numbers are `null` when unknown.

use serde::{Deserialize, Serialize};
use teleop_wire::{Alignment, Latches, Mode};
use utoipa::ToSchema;

/// A feedback mode, as the API writes it (`teleop_wire::Mode` in lower case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ModeName {
    /// Direct force feedback.
    Direct,
    /// The spring adaptor.
    Spring,
    /// Model-mediated, Kelvin-Voigt.
    Kv,
    /// Model-mediated, Hunt-Crossley.
    Hc,
    /// Wave variables.
    Wave,
    /// Hunt-Crossley blended into wave variables by confidence.
    Auto,
}

impl From<Mode> for ModeName {
    fn from(m: Mode) -> Self {
        match m {
            Mode::Direct => ModeName::Direct,
            Mode::Spring => ModeName::Spring,
            Mode::Kv => ModeName::Kv,
            Mode::Hc => ModeName::Hc,
            Mode::Wave => ModeName::Wave,
            Mode::Auto => ModeName::Auto,
        }
    }
}

impl From<ModeName> for Mode {
    fn from(m: ModeName) -> Self {
        match m {
            ModeName::Direct => Mode::Direct,
            ModeName::Spring => Mode::Spring,
            ModeName::Kv => Mode::Kv,
            ModeName::Hc => Mode::Hc,
            ModeName::Wave => Mode::Wave,
            ModeName::Auto => Mode::Auto,
        }
    }
}

/// Which station answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The surgeon's side.
    Master,
    /// The robot's side.
    Slave,
}

/// The sections every `GET /api/status` document has besides `role`, in order.
pub const STATUS_SECTIONS: [&str; 9] = [
    "version",
    "uptime_s",
    "session",
    "mode",
    "link",
    "estimator",
    "safety",
    "loop",
    "sample",
];

/// `GET /api/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Status {
    /// `master` or `slave`.
    pub role: Role,
    /// The program version.
    pub version: String,
    /// Seconds since the station started.
    pub uptime_s: f64,
    /// The link session.
    pub session: SessionInfo,
    /// The feedback mode.
    pub mode: ModeState,
    /// The link to the other station.
    pub link: LinkStatus,
    /// The contact model (on the master: as last received from the slave).
    pub estimator: EstimatorStatus,
    /// Watchdog, e-stop, limits.
    pub safety: SafetyStatus,
    /// The control loop's timing.
    #[serde(rename = "loop")]
    pub loop_timing: LoopStatus,
    /// The newest sample.
    pub sample: Sample,
    /// The master's passivity observer (`null` on the slave).
    pub passivity: Option<PassivityStatus>,
}

/// Passivity at the master's port: the observer (E(t) = ∫ F_m ẋ_m dt) and the energy tank
/// that pays for every change of the rendered model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PassivityStatus {
    /// Energy absorbed at the port since start, J.
    pub energy_j: f64,
    /// The energy tank's level, J: model changes are paid from it, the rendering's
    /// dissipation fills it.
    pub tank_j: f64,
    /// Ticks on which the tank could not pay the whole change of the rendered model (the
    /// rest deferred).
    pub deferred_ticks: u64,
}

/// The session: counted from 1 per connection (0 before the first).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct SessionInfo {
    /// Connections so far (the current one's number).
    pub number: u64,
    /// The session id, 16 hex digits (`null` before the first connection).
    pub id: Option<String>,
}

/// Requested and active mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct ModeState {
    /// The last mode asked for (on the slave: the pending switch, else the active mode).
    pub requested: ModeName,
    /// The mode in effect now.
    pub active: ModeName,
}

/// The link as this station sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LinkStatus {
    /// A Hello has been received on the current session and the link is up.
    pub connected: bool,
    /// Round-trip time from the heartbeats, ms (the master measures it; `null` on the slave).
    pub rtt_ms: Option<f64>,
    /// The peer's clock minus ours, ms (master only).
    pub clock_offset_ms: Option<f64>,
    /// Fraction 0–1 of master→slave envelopes lost, from sequence gaps over the last second
    /// (measured by the slave; `null` on the master).
    pub loss_down: Option<f64>,
    /// Fraction 0–1 of slave→master envelopes lost (measured by the master; `null` on the
    /// slave).
    pub loss_up: Option<f64>,
    /// Age of the newest message received from the peer, ms.
    pub newest_age_ms: Option<f64>,
    /// Envelopes sent (both channels).
    pub datagrams_sent: u64,
    /// Envelopes received and accepted.
    pub datagrams_received: u64,
    /// Envelopes dropped: stale (older than the newest) plus those the exchange dropped.
    pub datagrams_dropped: u64,
    /// Envelopes that failed to decode or validate.
    pub invalid: u64,
    /// Connection attempts refused since start. Slave: refused while too many handshakes
    /// were in flight, failed (a refused certificate, …) or timed out, and masters turned
    /// away while another's session was active; master: attempts the slave's TLS refused.
    pub handshakes_refused: u64,
    /// Master: failed connection attempts, each retried with the backoff. Slave: clients
    /// asked to validate their address first (QUIC Retry, under load).
    pub handshakes_retried: u64,
    /// Slave: sessions taken over by a new connection of the same master (0 on the master).
    pub takeovers: u64,
    /// Master: connection attempts that failed because the OS was out of file descriptors
    /// or buffers, each retried (0 on the slave).
    pub resource_errors: u64,
}

/// The contact model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct EstimatorStatus {
    /// `hc` or `kv` (`null` on the master before the first parameter update).
    pub model: Option<String>,
    /// Stiffness K (N/mm for KV, N/mm^n for HC).
    pub k: Option<f64>,
    /// Damping B.
    pub b: Option<f64>,
    /// Hunt-Crossley exponent n (`null` for KV).
    pub n: Option<f64>,
    /// Forgetting factor λ of the last estimator sample.
    pub lambda: Option<f64>,
    /// Estimation error e_est, N.
    pub e_est_n: Option<f64>,
    /// Model confidence 0–1.
    pub confidence: Option<f64>,
    /// The tool is in contact (on the master: the rendered surface is engaged).
    pub in_contact: bool,
    /// Estimator updates so far (on the master: parameter updates received).
    pub updates: u64,
}

/// The watchdog's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum WatchdogState {
    /// Commands (slave) or upstream messages (master) are fresh, or none expected yet.
    Ok,
    /// Slave: holding position; master: fading the force out.
    Hold,
    /// Slave: retracting above the surface.
    Retract,
}

/// One e-stop latch in force.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct LatchStatus {
    /// The station that raised it. Only a reset on the master clears a master's latch; the
    /// slave's own reset clears the slave's only.
    pub origin: Role,
    /// Why (`operator`, `force limit`, …).
    pub reason: String,
    /// The reason's wire code.
    pub code: u16,
}

impl From<teleop_wire::Role> for Role {
    fn from(r: teleop_wire::Role) -> Self {
        match r {
            teleop_wire::Role::Master => Role::Master,
            teleop_wire::Role::Slave => Role::Slave,
        }
    }
}

/// Whether the slave follows the master's commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub enum Engagement {
    /// The commands move the robot.
    #[serde(rename = "following")]
    Following,
    /// After an e-stop, a reset, a watchdog hold or a new session: the robot holds until the
    /// stylus is within `align_mm` of it.
    #[serde(rename = "waiting for alignment")]
    WaitingForAlignment,
}

/// Safety.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SafetyStatus {
    /// The watchdog.
    pub watchdog: WatchdogState,
    /// Some e-stop latch holds (either station's).
    pub estop_latched: bool,
    /// Why, while latched (the master's latch first).
    pub estop_reason: Option<String>,
    /// Every latch in force, by origin, the master's first; empty when clear.
    pub estop_latches: Vec<LatchStatus>,
    /// `following`, or `waiting for alignment`.
    pub engagement: Engagement,
    /// While waiting for alignment: how far the stylus is from the slave's held position, mm
    /// (`null` when unknown, e.g. no fresh command at the slave while a latch holds).
    pub alignment_distance_mm: Option<f64>,
    /// The distance at which the slave follows again, mm (`null` while following).
    pub align_mm: Option<f64>,
    /// Samples a safety limit acted on (slave: force, workspace, speed; master: device force
    /// saturation).
    pub limits_hit: u64,
    /// Watchdog trips (slave: into hold; master: into fading).
    pub watchdog_trips: u64,
}

impl SafetyStatus {
    /// The status of `watchdog`, the `latches` in force and the slave's `alignment` (`None`:
    /// following), with the limit and trip counts.
    pub fn new(
        watchdog: WatchdogState,
        latches: Latches,
        alignment: Option<Alignment>,
        limits_hit: u64,
        watchdog_trips: u64,
    ) -> SafetyStatus {
        SafetyStatus {
            watchdog,
            estop_latched: latches.any(),
            estop_reason: latches.first().map(|r| r.to_string()),
            estop_latches: latches
                .iter()
                .map(|(origin, reason)| LatchStatus {
                    origin: origin.into(),
                    reason: reason.to_string(),
                    code: reason.code(),
                })
                .collect(),
            engagement: match alignment {
                Some(_) => Engagement::WaitingForAlignment,
                None => Engagement::Following,
            },
            alignment_distance_mm: alignment.and_then(|a| a.distance_mm).and_then(finite),
            align_mm: alignment.map(|a| a.align_mm),
            limits_hit,
            watchdog_trips,
        }
    }
}

/// Loop timing over the last second.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LoopStatus {
    /// Measured tick rate, Hz (nominal until the first second is measured).
    pub rate_hz: f64,
    /// Median wake-up period, µs.
    pub period_p50_us: Option<f64>,
    /// 99th percentile wake-up period, µs.
    pub period_p99_us: Option<f64>,
    /// Deadlines skipped since start.
    pub overruns: u64,
}

/// One loop sample, decimated to 100 Hz. The master fills `x_m_mm`, `f_m_n` (rendered) and
/// `f_s_n` (last slave force heard); the slave fills `x_s_mm`, `x_cmd_mm`, `f_s_n`
/// (measured) and the estimator fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Sample {
    /// Station time, s since start.
    pub t_s: f64,
    /// Master stylus position, mm.
    pub x_m_mm: Option<f64>,
    /// Slave tool position, mm.
    pub x_s_mm: Option<f64>,
    /// Commanded slave position, mm.
    pub x_cmd_mm: Option<f64>,
    /// Force rendered to the operator, N.
    pub f_m_n: Option<f64>,
    /// Slave force, N.
    pub f_s_n: Option<f64>,
    /// K.
    pub k: Option<f64>,
    /// B.
    pub b: Option<f64>,
    /// n.
    pub n: Option<f64>,
    /// λ.
    pub lambda: Option<f64>,
    /// e_est, N.
    pub e_est_n: Option<f64>,
    /// RTT, ms.
    pub rtt_ms: Option<f64>,
    /// The active mode.
    pub mode: ModeName,
}

/// `Some(v)` for a finite `v`, else `None` (JSON `null`).
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// `GET /api/history`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistoryResponse {
    /// Which station.
    pub role: Role,
    /// Seconds between samples (0.01).
    pub period_s: f64,
    /// Oldest first.
    pub samples: Vec<Sample>,
}

/// `GET /api/origins`: the origins of `[http] allowed_origins`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct OriginsResponse {
    /// Pages of these origins may call this API (they get CORS headers), and the dashboard
    /// this station serves sends the token to them and to the station itself, nowhere else.
    #[schema(example = json!(["http://127.0.0.1:7081", "http://127.0.0.1:7082"]))]
    pub allowed_origins: Vec<String>,
}

/// A frame of `GET /api/live`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LiveFrame {
    /// Always `snapshot`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The status now.
    pub status: Status,
    /// Samples since the previous frame, oldest first.
    pub samples: Vec<Sample>,
}

/// `POST /api/mode` body.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct ModeRequest {
    /// The mode to switch to.
    pub mode: ModeName,
}

/// The answer to an accepted command.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct CommandAccepted {
    /// `mode`, `estop` or `reset`.
    pub command: String,
    /// The mode asked for (`mode` only).
    pub mode: Option<ModeName>,
    /// What happens next.
    pub detail: String,
}

impl Sample {
    /// A sample at `t_s` with every measurement unknown.
    pub fn empty(t_s: f64, mode: Mode) -> Self {
        Sample {
            t_s,
            x_m_mm: None,
            x_s_mm: None,
            x_cmd_mm: None,
            f_m_n: None,
            f_s_n: None,
            k: None,
            b: None,
            n: None,
            lambda: None,
            e_est_n: None,
            rtt_ms: None,
            mode: mode.into(),
        }
    }
}

impl Status {
    /// The status of a station that has just started: no link, nothing measured.
    pub fn initial(role: Role, mode: Mode, rate_hz: f64) -> Self {
        Status {
            role,
            version: crate::VERSION.into(),
            uptime_s: 0.0,
            session: SessionInfo {
                number: 0,
                id: None,
            },
            mode: ModeState {
                requested: mode.into(),
                active: mode.into(),
            },
            link: LinkStatus {
                connected: false,
                rtt_ms: None,
                clock_offset_ms: None,
                loss_down: None,
                loss_up: None,
                newest_age_ms: None,
                datagrams_sent: 0,
                datagrams_received: 0,
                datagrams_dropped: 0,
                invalid: 0,
                handshakes_refused: 0,
                handshakes_retried: 0,
                takeovers: 0,
                resource_errors: 0,
            },
            estimator: EstimatorStatus {
                model: None,
                k: None,
                b: None,
                n: None,
                lambda: None,
                e_est_n: None,
                confidence: None,
                in_contact: false,
                updates: 0,
            },
            safety: SafetyStatus::new(WatchdogState::Ok, Latches::NONE, None, 0, 0),
            loop_timing: LoopStatus {
                rate_hz,
                period_p50_us: None,
                period_p99_us: None,
                overruns: 0,
            },
            sample: Sample::empty(0.0, mode),
            passivity: (role == Role::Master).then_some(PassivityStatus {
                energy_j: 0.0,
                tank_j: 0.0,
                deferred_ticks: 0,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use teleop_wire::EStopReason;

    #[test]
    fn the_safety_status_names_each_latch_by_origin_and_says_waiting_for_alignment() {
        let latches = Latches {
            master: Some(EStopReason::Operator),
            slave: Some(EStopReason::ForceLimit),
        };
        let waiting = Alignment {
            distance_mm: Some(17.5),
            align_mm: 1.0,
        };
        let s = SafetyStatus::new(WatchdogState::Hold, latches, Some(waiting), 3, 1);
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(
            v,
            json!({
                "watchdog": "hold",
                "estop_latched": true,
                "estop_reason": "operator",
                "estop_latches": [
                    {"origin": "master", "reason": "operator", "code": 1},
                    {"origin": "slave", "reason": "force limit", "code": 3}
                ],
                "engagement": "waiting for alignment",
                "alignment_distance_mm": 17.5,
                "align_mm": 1.0,
                "limits_hit": 3,
                "watchdog_trips": 1
            })
        );
        let clear = SafetyStatus::new(WatchdogState::Ok, Latches::NONE, None, 0, 0);
        let v = serde_json::to_value(&clear).unwrap();
        assert_eq!(v["estop_latches"], json!([]));
        assert_eq!(v["engagement"], "following");
        assert!(v["alignment_distance_mm"].is_null() && v["align_mm"].is_null());
    }
}
