//! Safety inside the slave core: the command watchdog and the target limits
//! (docs/ARCHITECTURE.md#safety-in-one-place-each); the e-stop latches are
//! [`teleop_wire::Latches`], re-engagement is [`crate::engage`]. Pure: time is handed in.

use crate::config::SafetyConfig;
use serde::Serialize;

/// What the watchdog says about the command stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Watchdog {
    /// No valid command yet this session: hold where the tool is.
    Waiting,
    /// Commands are fresh: track them.
    Tracking,
    /// No valid command for `hold_after_ms`: hold position.
    Holding,
    /// No valid command for `retract_after_ms`: retract to the pre-contact position.
    Retracting,
}

impl Watchdog {
    /// The watchdog state `age_ms` after the newest valid command (`None`: never).
    pub fn from_age(cfg: &SafetyConfig, age_ms: Option<f64>) -> Watchdog {
        match age_ms {
            None => Watchdog::Waiting,
            Some(a) if a > cfg.retract_after_ms => Watchdog::Retracting,
            Some(a) if a > cfg.hold_after_ms => Watchdog::Holding,
            Some(_) => Watchdog::Tracking,
        }
    }
}

/// Counts of limit events, for status and metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct LimitHits {
    /// Samples whose target was held back by the force limit.
    pub force: u64,
    /// Samples whose target was clamped to the workspace.
    pub workspace: u64,
    /// Samples whose target was slowed to the speed limit.
    pub speed: u64,
    /// Transitions of the watchdog out of `Tracking`.
    pub watchdog_trips: u64,
}

/// Moves the position target towards `goal_mm` within the limits; returns the new target.
///
/// Order: force limit (no deeper while the measured force exceeds `force_max_n`), workspace
/// clamp, then the speed limit on the target itself.
pub fn limit_target(
    cfg: &SafetyConfig,
    target_mm: f64,
    goal_mm: f64,
    force_n: f64,
    dt_s: f64,
    hits: &mut LimitHits,
) -> f64 {
    let mut goal = goal_mm;
    if force_n > cfg.force_max_n && goal > target_mm {
        goal = target_mm;
        hits.force += 1;
    }
    let clamped = goal.clamp(cfg.workspace_mm[0], cfg.workspace_mm[1]);
    if clamped != goal {
        hits.workspace += 1;
    }
    let max_step = cfg.speed_max_mm_s * dt_s;
    let step = clamped - target_mm;
    if step.abs() > max_step {
        hits.speed += 1;
    }
    target_mm + step.clamp(-max_step, max_step)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watchdog_thresholds() {
        let c = SafetyConfig::default();
        assert_eq!(Watchdog::from_age(&c, None), Watchdog::Waiting);
        assert_eq!(Watchdog::from_age(&c, Some(100.0)), Watchdog::Tracking);
        assert_eq!(Watchdog::from_age(&c, Some(100.1)), Watchdog::Holding);
        assert_eq!(Watchdog::from_age(&c, Some(1000.1)), Watchdog::Retracting);
    }

    #[test]
    fn limits_apply_in_order() {
        let c = SafetyConfig::default();
        let mut h = LimitHits::default();
        // Speed: 92 mm/s × 5 ms = 0.46 mm per sample.
        assert!((limit_target(&c, 0.0, 10.0, 0.0, 0.005, &mut h) - 0.46).abs() < 1e-12);
        assert_eq!(h.speed, 1);
        // Force above the limit: no deeper, but retreat is allowed.
        assert_eq!(limit_target(&c, 5.0, 6.0, 9.0, 0.005, &mut h), 5.0);
        assert!((limit_target(&c, 5.0, 4.9, 9.0, 0.005, &mut h) - 4.9).abs() < 1e-12);
        assert_eq!(h.force, 1);
        // Workspace.
        assert_eq!(limit_target(&c, 49.9, 70.0, 0.0, 0.005, &mut h), 50.0);
        assert_eq!(h.workspace, 1);
    }
}
