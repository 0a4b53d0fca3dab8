//! Re-engagement (docs/ARCHITECTURE.md#e-stop-and-re-engagement). After anything that stopped
//! the robot following the master — an e-stop latch, a watchdog hold, a new session — the slave
//! holds where it is and follows again only once the operator's stylus is back within
//! `align_mm` of that position, as a surgical console re-engages an instrument only when the
//! master is aligned with it. From there it follows at bounded speed (the target's speed
//! limit). Pure: the core hands in what it knows each sample.

use serde::Serialize;

/// Whether the slave follows the master's commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Engagement {
    /// Following the commands. The state at start: the station's very first command is
    /// followed from wherever the robot is, at the speed limit.
    Following,
    /// Holding the position target until the stylus is within `align_mm` of it.
    Aligning,
}

impl Engagement {
    /// The state after one sample. `interrupted`: something stops the following now (a latch,
    /// the watchdog holding or retracting). `distance_mm`: how far the newest fresh command is
    /// from the held target (`None` without a fresh command).
    pub fn step(self, interrupted: bool, distance_mm: Option<f64>, align_mm: f64) -> Engagement {
        match self {
            _ if interrupted => Engagement::Aligning,
            Engagement::Aligning if distance_mm.is_some_and(|d| d <= align_mm) => {
                Engagement::Following
            }
            state => state,
        }
    }

    /// Whether the commands move the robot.
    pub fn following(self) -> bool {
        self == Engagement::Following
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_interruption_disengages_and_only_a_close_enough_command_re_engages() {
        let f = Engagement::Following;
        assert_eq!(
            f.step(false, Some(30.0), 1.0),
            f,
            "following stays following"
        );
        let a = f.step(true, Some(0.0), 1.0);
        assert_eq!(a, Engagement::Aligning);
        assert_eq!(a.step(true, Some(0.0), 1.0), a, "not while interrupted");
        assert_eq!(a.step(false, None, 1.0), a, "not without a fresh command");
        assert_eq!(a.step(false, Some(1.01), 1.0), a);
        assert_eq!(a.step(false, Some(1.0), 1.0), f);
        assert!(f.following() && !a.following());
    }
}
