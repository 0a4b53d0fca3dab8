//! # teleop-netem — the network impairment model
//!
//! One job: a sans-IO, seeded model of an impaired network path (delay, jitter, loss,
//! duplication, reordering, rate limit), driven in the `handle_*`/`poll_*` style with time
//! passed in. The lab runs it in virtual time; the `netem` relay binary runs the very same model
//! between real sockets.
//!
//! This crate does no I/O and reads no clock: time is a `u64` count of **microseconds since an
//! epoch the caller chooses**, and all randomness comes from the seed given to
//! [`Netem::new`]. Same seed, config and calls ⇒ the same packets at the same times.
//!
//! - [`LinkConfig`]: what one direction does (defaults: an ideal link), validated with
//!   [`ConfigError`]s that name the field; each field's range is a [`Bound`] (`DELAY_MS`,
//!   `RATE_KBIT`, …), which the relay's front ends check too.
//! - [`Netem`]: one direction; `handle_packet(now, p)`, `poll_transmit(now)`,
//!   `poll_timeout()`, `set_config(now, cfg)`, `stats()`.
//! - [`Path`]: both directions (`down` master → slave, `up` slave → master), one seed.
//! - [`Payload`]: what can be carried (byte containers, or your own type).
//!
//! ```
//! use teleop_netem::{LinkConfig, Netem};
//!
//! let cfg = LinkConfig { delay_ms: 20.0, ..LinkConfig::default() };
//! let mut link: Netem<Vec<u8>> = Netem::new(cfg, 42).unwrap();
//! link.handle_packet(1_000, b"position".to_vec());
//! assert_eq!(link.poll_timeout(), Some(21_000));
//! assert_eq!(link.poll_transmit(20_999), None);
//! assert_eq!(link.poll_transmit(21_000), Some(b"position".to_vec()));
//! ```

#![warn(missing_docs)]

mod bounds;
mod config;
mod error;
mod jitter;
mod loss;
mod model;
mod path;
mod payload;
mod queue;
mod rng;
mod stats;

pub use bounds::{
    check_queue_limit, Bound, CORRELATION, DELAY_MS, GE_R, MAX_DELAY_MS, MAX_QUEUE_LIMIT_PACKETS,
    MAX_RATE_KBIT, MIN_RATE_KBIT, PROBABILITY, QUEUE_LIMIT_PACKETS, RATE_KBIT,
};
pub use config::{
    GilbertElliott, JitterDistribution, LinkConfig, Loss, DEFAULT_QUEUE_LIMIT_PACKETS,
};
pub use error::ConfigError;
pub use jitter::PARETO_SHAPE;
pub use model::Netem;
pub use path::{Path, PathConfig};
pub use payload::Payload;
pub use rng::derive_seed;
pub use stats::Stats;
