//! The simulated worlds the cores see, wired once for the lab's virtual-time harness and the
//! stations' simulated devices alike:
//!
//! - [`SlaveWorld`]: the slave robot's tool axis, the tissue it touches and the force sensor
//!   on it — the physics stepped at the sensor's raw rate (10 kHz) up to each control tick,
//!   the sensor averaging those sub-steps in blocks into its readings;
//! - [`MasterWorld`]: the operator's hand on the haptic device — the hand moving over each
//!   master tick under the force the device rendered on the last, the device reading it.
//!
//! Seeded through their parts, time passed in, no clock.

mod master;
mod slave;

pub use master::{MasterTick, MasterWorld};
pub use slave::{SlaveReading, SlaveWorld};
