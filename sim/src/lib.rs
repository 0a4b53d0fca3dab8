//! # teleop-sim — the simulated physical world
//!
//! One job: deterministic models of everything outside the software.
//!
//! | module | what | thesis |
//! |---|---|---|
//! | [`robot`] | the slave's tool axis: cascaded P/PI controller over a mass–friction plant | §3.3.1, Tables 3.1, 3.5 |
//! | [`environment`] | contact: Kelvin-Voigt, Hunt-Crossley, foam with trapped air, layers, a timed swap; TOML and presets | eq. 4.1–4.2, §5.1.2, §6.2.1 |
//! | [`sensor`] | the Nano25 force sensor: 10 kHz averaged to 200 Hz, noise, quantisation | §3.1.3, Table 3.3 |
//! | [`operator`] | the human: closed-loop palpation protocol, or the open-loop eq. 4.11 sine | §5.1.1, eq. 4.11 |
//! | [`device`] | the Phantom Omni: force saturation, position quantisation, velocity estimate | §3.2, Table 3.4 |
//! | [`world`] | the worlds the cores see: robot + tissue + sensor at 10 kHz ([`SlaveWorld`]), hand + device ([`MasterWorld`]) | §3.1.3, §5.1.1 |
//!
//! **Pure**: no clock, no I/O (TOML arrives as a string), time is an argument, and every random
//! source is a ChaCha8 generator seeded from an argument. The same inputs give the same outputs.
//!
//! Units are the thesis's: mm, mm/s, N, s. Along the tool axis, positive is *into* the
//! environment; contact forces are positive when they push the tool (or stylus) back out.
//!
//! ```
//! use teleop_sim::environment::Environment;
//! use teleop_sim::robot::{RobotConfig, SlaveRobot};
//!
//! let mut env = Environment::preset("foam").unwrap();
//! let mut robot = SlaveRobot::new(RobotConfig::default()).unwrap();
//! let (dt, mut f) = (0.005, 0.0);
//! for k in 0..400 {
//!     let t = k as f64 * dt;
//!     let s = robot.step(dt, 6.0, f); // hold 6 mm deep
//!     f = env.force_n(t + dt, s.x_mm, s.xdot_mm_s);
//! }
//! assert!((robot.state().x_mm - 6.0).abs() < 0.01 && f > 1.0);
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod device;
pub mod environment;
pub mod error;
pub mod operator;
pub mod robot;
pub mod sensor;
pub mod world;

pub use device::{DeviceConfig, DeviceReading, HapticDevice, VelocityEstimate};
pub use environment::Environment;
pub use error::ConfigError;
pub use operator::{HandOutput, Operator, OperatorKind, OperatorParams, Phase};
pub use robot::{RobotConfig, RobotState, SlaveRobot};
pub use sensor::{ForceSensor, SensorConfig};
pub use world::{MasterTick, MasterWorld, SlaveReading, SlaveWorld};
