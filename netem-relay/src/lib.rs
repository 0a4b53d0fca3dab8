//! The `netem` UDP relay: the impairment model between real sockets.
//!
//! [`Relay::start`] binds a listen socket for the client (the master station) and a socket
//! connected to the server (the slave station), and relays datagrams both ways through a
//! [`Path`](teleop_netem::Path): client packets go **down** to the server, the server's replies go
//! **up** to the client (see below). The returned
//! [`RelayHandle`] reads the counters, changes the impairment live and stops the relay.
//!
//! # Threads
//!
//! One receiver per socket (blocking `recv` with a [`RECV_TIMEOUT`]) hands packets to the
//! model under a mutex, stamped with the kernel's arrival time (Linux `SO_TIMESTAMPNS`); one
//! timer thread releases them at the model's release times, sleeping and then spinning
//! against an absolute deadline (`teleop-deadline`). The model's time base is µs since
//! [`Relay::start`], from the monotonic clock. [`RelayHandle::set_realtime_priority`] puts
//! the threads under `SCHED_FIFO` for machines busy with other work. The [`cli`] module is
//! the `netem` binary's command line.
//!
//! # Live changes
//!
//! [`RelayControl::update_config`] (a cloneable handle from [`RelayHandle::control`]) changes
//! either direction's impairment while the relay runs. A change applies to the packets that
//! arrive (by their kernel timestamp) after it; packets already held keep the release times
//! they were given, except that a change of rate re-serialises those still waiting for the
//! link (so no setting, changed back, leaves packets wedged). The relay's threads see a change with one atomic load per packet and never
//! wait for the writer (see `live.rs`).
//!
//! # One client
//!
//! Anyone who can reach the listen port can send to it; the relay relays one client
//! ([`ClientPolicy`], `client.rs`). By default that is the first peer that completes a QUIC
//! handshake with the server through the relay — the first to which the server sends a 1-RTT
//! packet on the connection ID the peer's Initial asked for, which a flood of junk or of QUIC
//! look-alikes never gets — or the address given. Datagrams from anyone else are dropped
//! before the model and counted in `foreign`; the server's go to the client, or to the peer
//! still in a handshake whose connection ID they carry. Server datagrams with nowhere to go
//! are counted in `no_peer` and dropped. The forward socket is connected, so only the
//! server's datagrams enter the up direction.
//!
//! ```text
//!  client ──▶ listen ──[netem-rx-listen]──▶ down ──[netem-timer]──▶ forward ──▶ server
//!  client ◀── listen ◀──[netem-timer]────── up  ◀──[netem-rx-forward]── forward ◀── server
//! ```
//!
//! ```no_run
//! use teleop_netem_relay::{ClientPolicy, Relay, RelayConfig};
//! use teleop_netem::{LinkConfig, PathConfig};
//!
//! let relay = Relay::start(RelayConfig {
//!     listen: "127.0.0.1:0".parse()?,
//!     forward: "127.0.0.1:4433".parse()?,
//!     client: ClientPolicy::default(),
//!     path: PathConfig::symmetric(LinkConfig::with_delay_ms(20.0)),
//!     seed: 1,
//! })?;
//! println!("point the master at {}", relay.local_addr());
//! relay.set_config(PathConfig::symmetric(LinkConfig::with_delay_ms(50.0)))?;
//! let stats = relay.stop()?;
//! println!("{}", stats.down.model.delivered);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod cli;
pub mod client;
mod direction;
pub mod http;
pub mod impairment;
mod live;
mod options;
mod quic;
// The engine lives in `relay/relay.rs`, named after what it is; the parent re-exports it.
#[allow(clippy::module_inception)]
mod relay;
mod rx;
mod stats;

pub use client::ClientPolicy;
pub use relay::{Relay, RelayConfig, RelayControl, RelayError, RelayHandle, RECV_TIMEOUT};
pub use stats::{DirectionStats, RelayStats, LATE_THRESHOLD_US};
