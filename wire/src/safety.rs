//! The pair's safety state as both stations see it (docs/ARCHITECTURE.md#e-stop-and-re-engagement):
//! the e-stop latches by the station that raised them ([`Latches`]), and how far the
//! operator's stylus is from the position the slave holds while it waits to re-engage
//! ([`Alignment`]). The slave reports both upstream in [`SafetyState`] whenever they change
//! and with every new session, so the master shows what actually holds the robot.

use crate::estop::EStopReason;
use crate::role::Role;
use serde::{Deserialize, Serialize};

/// Every e-stop latch, by the station that raised it. A latch holds until a reset clears
/// it: the master's only by a reset on the master (which clears every latch), the slave's
/// also by the slave's own reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Latches {
    /// The master's latch (its operator's e-stop: console, HTTP, the device), with its reason.
    pub master: Option<EStopReason>,
    /// The slave's own latch (its e-stop, the force limit), with its reason.
    pub slave: Option<EStopReason>,
}

impl Latches {
    /// No latch.
    pub const NONE: Latches = Latches {
        master: None,
        slave: None,
    };

    /// The latch raised by `origin`, if it holds.
    pub fn get(&self, origin: Role) -> Option<EStopReason> {
        match origin {
            Role::Master => self.master,
            Role::Slave => self.slave,
        }
    }

    fn slot(&mut self, origin: Role) -> &mut Option<EStopReason> {
        match origin {
            Role::Master => &mut self.master,
            Role::Slave => &mut self.slave,
        }
    }

    /// Latches `origin`'s e-stop (the first reason stays while it holds); whether it is new.
    pub fn latch(&mut self, origin: Role, reason: EStopReason) -> bool {
        let slot = self.slot(origin);
        let new = slot.is_none();
        if new {
            *slot = Some(reason);
        }
        new
    }

    /// Clears `origin`'s latch; whether it held.
    pub fn clear(&mut self, origin: Role) -> bool {
        self.slot(origin).take().is_some()
    }

    /// Whether any latch holds.
    pub fn any(&self) -> bool {
        self.master.is_some() || self.slave.is_some()
    }

    /// The reason of the first latch that holds, the master's first.
    pub fn first(&self) -> Option<EStopReason> {
        self.master.or(self.slave)
    }

    /// The latches that hold, the master's first.
    pub fn iter(&self) -> impl Iterator<Item = (Role, EStopReason)> {
        [(Role::Master, self.master), (Role::Slave, self.slave)]
            .into_iter()
            .filter_map(|(role, reason)| Some((role, reason?)))
    }

    /// Each origin's latch from `self`, or else from `other` (a station's own view first,
    /// then what its peer reported).
    pub fn or(self, other: Latches) -> Latches {
        Latches {
            master: self.master.or(other.master),
            slave: self.slave.or(other.slave),
        }
    }
}

/// Waiting for alignment: the slave holds, and follows again only once the stylus is within
/// `align_mm` of the position it holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    /// How far the stylus is from the slave's held position, mm (`None`: unknown, e.g. no
    /// fresh command while a latch holds).
    pub distance_mm: Option<f64>,
    /// The distance at which the slave re-engages, mm.
    pub align_mm: f64,
}

/// Upstream on the control stream, whenever it changes and with every new session: what
/// holds the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyState {
    /// Every e-stop latch the slave holds, by origin (the master's too, until a reset on the
    /// master reaches the slave).
    pub latches: Latches,
    /// While the slave waits for alignment: the tool-axis position it holds, mm (the stylus
    /// must come within `align_mm` of it); `None` while it follows the commands.
    pub hold_mm: Option<f64>,
    /// The re-engagement distance, mm.
    pub align_mm: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latches_keep_the_first_reason_per_origin_and_clear_one_origin_at_a_time() {
        let mut l = Latches::NONE;
        assert!(!l.any() && l.first().is_none());
        assert!(l.latch(Role::Slave, EStopReason::ForceLimit));
        assert!(!l.latch(Role::Slave, EStopReason::Operator));
        assert!(l.latch(Role::Master, EStopReason::Operator));
        assert_eq!(l.get(Role::Slave), Some(EStopReason::ForceLimit));
        assert_eq!(l.first(), Some(EStopReason::Operator));
        assert_eq!(
            l.iter().collect::<Vec<_>>(),
            [
                (Role::Master, EStopReason::Operator),
                (Role::Slave, EStopReason::ForceLimit)
            ]
        );
        assert!(l.clear(Role::Slave));
        assert!(!l.clear(Role::Slave));
        assert!(l.any());
        assert!(l.clear(Role::Master));
        assert_eq!(l, Latches::NONE);
    }

    #[test]
    fn a_stations_own_view_comes_before_its_peers_report() {
        let own = Latches {
            master: Some(EStopReason::Operator),
            slave: None,
        };
        let reported = Latches {
            master: Some(EStopReason::Unspecified),
            slave: Some(EStopReason::ForceLimit),
        };
        assert_eq!(
            own.or(reported),
            Latches {
                master: Some(EStopReason::Operator),
                slave: Some(EStopReason::ForceLimit)
            }
        );
    }
}
