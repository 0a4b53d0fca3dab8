//! The master side's physical world: the operator's hand on the haptic device.

use crate::device::{DeviceReading, HapticDevice};
use crate::operator::{HandOutput, Operator, Phase};

/// One master tick of the world: where the hand is and what the device reads of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterTick {
    /// The hand (the true stylus motion).
    pub hand: HandOutput,
    /// The device's reading of it.
    pub reading: DeviceReading,
}

/// The operator holding the haptic device.
///
/// Each master tick: [`MasterWorld::step`] (or [`MasterWorld::rest`] before the operator
/// starts), give the reading to the core, then [`MasterWorld::render`] the core's force; the
/// hand moves over the next tick under it.
#[derive(Debug, Clone)]
pub struct MasterWorld {
    operator: Operator,
    device: HapticDevice,
    /// The force the device exerts on the hand since the last render, N.
    felt_n: f64,
}

impl MasterWorld {
    /// The operator's hand on the device, no force rendered yet.
    pub fn new(operator: Operator, device: HapticDevice) -> Self {
        MasterWorld {
            operator,
            device,
            felt_n: 0.0,
        }
    }

    /// The hand moves over the `dt_s` up to operator time `t_s` under the force last
    /// rendered; the device reads it at `t_s`.
    pub fn step(&mut self, t_s: f64, dt_s: f64) -> MasterTick {
        let hand = self.operator.step(t_s - dt_s, dt_s, self.felt_n);
        self.read(t_s, hand)
    }

    /// The hand held at its start (operator time 0, feeling nothing), read at time 0.
    pub fn rest(&mut self) -> MasterTick {
        let hand = self.operator.step(0.0, 0.0, 0.0);
        self.read(0.0, hand)
    }

    fn read(&mut self, t_s: f64, hand: HandOutput) -> MasterTick {
        let reading = self.device.read(t_s, hand.x_mm, hand.xdot_mm_s);
        MasterTick { hand, reading }
    }

    /// Applies the core's force; returns what the motors exert (saturated), N — what the
    /// hand feels until the next render.
    pub fn render(&mut self, force_n: f64) -> f64 {
        self.felt_n = self.device.render_force(force_n);
        self.felt_n
    }

    /// The force the hand feels, N (the last [`MasterWorld::render`], 0 before one).
    pub fn felt_n(&self) -> f64 {
        self.felt_n
    }

    /// The protocol phase the operator is in.
    pub fn phase(&self) -> Phase {
        self.operator.phase()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::DeviceConfig;
    use crate::operator::{OperatorKind, OperatorParams};

    fn parts() -> (Operator, HapticDevice) {
        let op = Operator::new(OperatorKind::Palpation, 3, OperatorParams::default()).unwrap();
        (op, HapticDevice::new(DeviceConfig::default()).unwrap())
    }

    #[test]
    fn the_hand_moves_under_the_force_rendered_on_the_last_tick() {
        let (op, dev) = parts();
        let mut w = MasterWorld::new(op, dev);
        let (mut op, mut dev) = parts();
        let first = w.rest();
        let hand = op.step(0.0, 0.0, 0.0);
        assert_eq!(
            first,
            MasterTick {
                hand,
                reading: dev.read(0.0, hand.x_mm, hand.xdot_mm_s)
            }
        );
        let (mut felt, mut felt_max) = (0.0, 0.0f64);
        for k in 1..=1_000u64 {
            let (t, dt) = (k as f64 * 1e-3, 1e-3);
            let got = w.step(t, dt);
            let hand = op.step(t - dt, dt, felt);
            assert_eq!(
                got,
                MasterTick {
                    hand,
                    reading: dev.read(t, hand.x_mm, hand.xdot_mm_s)
                }
            );
            // A wall 0.5 mm past the start (−5 mm, approached at 4 mm/s), too stiff for the
            // device: it saturates.
            let cmd = if hand.x_mm > -4.5 { 50.0 } else { 0.0 };
            felt = dev.render_force(cmd);
            assert_eq!(w.render(cmd), felt);
            assert_eq!(w.felt_n(), felt);
            felt_max = felt_max.max(felt);
        }
        assert!(
            felt_max > 0.0 && felt_max < 50.0,
            "the hand reached the wall, the device saturated: {felt_max} N"
        );
    }
}
