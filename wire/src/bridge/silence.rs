//! What a device does when its station falls silent: the bridge's rule for the other end
//! (docs/BRIDGE.md, "Silence, at the device"), written once as a pure reference that the
//! station's example device (`station/examples/bridge_device.rs`), its test device and
//! `docs/bridge_example.py` follow alike. Time is an argument: µs on the device's own clock,
//! the arrival time of each packet and the time of each output.
//!
//! A station sends one packet per loop tick — a `Force` every 1 ms from the master, a
//! `Command` every 5 ms from the slave — and, when it stops in order, a last one that is
//! safe on its own (a `Force` of 0 N after a ramp, a `Command` that holds). A station that
//! crashes, is killed or stalls sends nothing more. So a device must not keep acting on the
//! last packet for ever:
//!
//! - **Haptic device** ([`HapticOutput`]): render the newest valid `Force`; once no valid
//!   `Force` has arrived for longer than [`SILENCE_US`] (50 ms), render 0 N. The rendered
//!   force never changes faster than [`DEVICE_RAMP_N_PER_MS`] (0.5 N per ms, the master's
//!   default slew limit): it ramps down to 0 on silence (at most 6.6 ms from 3.3 N), and back
//!   up when `Force` packets resume.
//! - **Robot controller** ([`RobotTarget`]): hand the newest valid `Command` to the position
//!   loop; once no valid `Command` has arrived for longer than [`SILENCE_US`], hold the tool
//!   where it is then (the position loop's target becomes the measured position at that
//!   moment and stays there) until `Command` packets resume. Before the first `Command` it
//!   holds too.

use super::{Command, Force};

/// A station is silent once no valid packet from it has arrived for longer than this, µs
/// (50 ms: 50 haptic ticks, 10 slave ticks).
pub const SILENCE_US: u64 = 50_000;

/// The largest change of a haptic device's rendered force, N per ms of its own time.
pub const DEVICE_RAMP_N_PER_MS: f64 = 0.5;

/// The newest value a station sent, and when it arrived.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Newest {
    heard_us: Option<u64>,
    value: f64,
}

impl Newest {
    fn heard(&mut self, now_us: u64, value: f64) {
        *self = Newest {
            heard_us: Some(now_us),
            value,
        };
    }

    /// The value, unless it is older than [`SILENCE_US`] at `now_us` (or none came yet).
    fn fresh(&self, now_us: u64) -> Option<f64> {
        let t = self.heard_us?;
        (now_us.saturating_sub(t) <= SILENCE_US).then_some(self.value)
    }
}

/// The force a haptic device renders from its station's `Force` packets: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HapticOutput {
    force_n: Newest,
    f_n: f64,
    at_us: Option<u64>,
}

impl HapticOutput {
    /// A device that has heard nothing yet (renders 0 N).
    pub fn new() -> Self {
        HapticOutput::default()
    }

    /// A valid `Force` arrived at `now_us`.
    pub fn heard(&mut self, now_us: u64, force: Force) {
        self.force_n.heard(now_us, force.f_n);
    }

    /// Whether the station counts as silent at `now_us`.
    pub fn is_silent(&self, now_us: u64) -> bool {
        self.force_n.fresh(now_us).is_none()
    }

    /// The force to render at `now_us`, N: towards the newest `Force` (0 N once silent), by at
    /// most [`DEVICE_RAMP_N_PER_MS`] per ms since the last call (nothing at the first call).
    pub fn at(&mut self, now_us: u64) -> f64 {
        let goal_n = self.force_n.fresh(now_us).unwrap_or(0.0);
        let elapsed_us = self.at_us.map_or(0, |t| now_us.saturating_sub(t));
        let step_n = DEVICE_RAMP_N_PER_MS * elapsed_us as f64 / 1000.0;
        self.f_n += (goal_n - self.f_n).clamp(-step_n, step_n);
        self.at_us = Some(now_us);
        self.f_n
    }
}

/// The target a robot controller's position loop follows from its station's `Command`
/// packets: see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotTarget {
    command_mm: Newest,
    hold_mm: Option<f64>,
}

impl RobotTarget {
    /// A controller that has heard nothing yet (holds).
    pub fn new() -> Self {
        RobotTarget::default()
    }

    /// A valid `Command` arrived at `now_us`.
    pub fn heard(&mut self, now_us: u64, command: Command) {
        self.command_mm.heard(now_us, command.x_cmd_mm);
    }

    /// Whether the station counts as silent at `now_us`.
    pub fn is_silent(&self, now_us: u64) -> bool {
        self.command_mm.fresh(now_us).is_none()
    }

    /// The position target at `now_us` with the tool measured at `x_mm`, mm: the newest
    /// `Command`; once silent, `x_mm` as it was at the first call of the silence, held.
    pub fn at(&mut self, now_us: u64, x_mm: f64) -> f64 {
        match self.command_mm.fresh(now_us) {
            Some(command_mm) => {
                self.hold_mm = None;
                command_mm
            }
            None => *self.hold_mm.get_or_insert(x_mm),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_haptic_device_follows_the_force_then_ramps_to_zero_after_the_silence_deadline() {
        let mut d = HapticOutput::new();
        assert_eq!(d.at(0), 0.0, "nothing heard: no force");
        // 2 N from 1 ms on: reached at 0.5 N per ms.
        let mut out = Vec::new();
        for ms in 1..=10 {
            d.heard(ms * 1000, Force { f_n: 2.0 });
            out.push(d.at(ms * 1000));
        }
        assert_eq!(out[..5], [0.5, 1.0, 1.5, 2.0, 2.0]);
        // The station goes quiet after 10 ms: 2 N until the deadline (50 ms after the last
        // packet, inclusive), then down by 0.5 N per ms, then 0 for good.
        assert!(!d.is_silent(60_000));
        assert_eq!(d.at(60_000), 2.0);
        assert!(d.is_silent(60_001));
        let down: Vec<f64> = (61..=66).map(|ms| d.at(ms * 1000)).collect();
        assert_eq!(down, [1.5, 1.0, 0.5, 0.0, 0.0, 0.0]);
        // One late call moves by the elapsed time, not one step.
        assert_eq!(d.at(1_000_000), 0.0);
        d.heard(1_000_000, Force { f_n: -3.0 });
        assert_eq!(d.at(1_004_000), -2.0);
        // A clock that went back moves nothing.
        assert_eq!(d.at(1_003_000), -2.0);
    }

    #[test]
    fn the_robot_follows_commands_and_holds_where_the_tool_is_once_the_station_is_silent() {
        let mut r = RobotTarget::new();
        assert_eq!(r.at(0, -5.0), -5.0, "no command yet: hold");
        assert_eq!(r.at(1_000, -4.0), -5.0, "held, not following the tool");
        r.heard(5_000, Command { x_cmd_mm: 2.0 });
        assert_eq!(r.at(5_000, -4.0), 2.0);
        assert_eq!(r.at(55_000, 1.5), 2.0, "the deadline itself is not silence");
        assert_eq!(r.at(55_001, 1.75), 1.75, "silent: hold where the tool is");
        assert_eq!(r.at(80_000, 1.9), 1.75);
        r.heard(90_000, Command { x_cmd_mm: 1.0 });
        assert_eq!(r.at(90_000, 1.75), 1.0, "commands again: follow");
        assert_eq!(r.at(140_000, 0.9), 1.0);
        assert_eq!(r.at(140_001, 1.1), 1.1, "a new silence holds anew");
    }
}
