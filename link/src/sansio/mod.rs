//! A link driven without runtime hand-offs: quinn's sans-IO core (`quinn-proto`) driven from
//! one dedicated network thread per station, no tokio task between the socket and the core
//! (docs/ARCHITECTURE.md#transport, docs/BENCHMARKS.md#link-latency).
//!
//! The same QUIC as [`Link`](crate::Link) — the same mutual-TLS configurations
//! ([`LinkConfig::server_config`](crate::LinkConfig), `client_config`, built from
//! [`tls`](crate::tls)), the same transport parameters, congestion controller and slave
//! endpoint keys — but driven differently:
//!
//! - **sending** ([`DirectLink::send_datagram`], from the loop thread): if the connection is
//!   free (`try_lock`), the calling thread queues the datagram, lets quinn-proto build and
//!   encrypt the packet and sends it on the socket itself: no wake-up of another thread. If
//!   the network thread holds the connection at that moment, the datagram goes into a small
//!   bounded mailbox that whoever next holds the connection drains ([`mailbox`]); the caller
//!   never waits on a lock.
//! - **receiving** (the network thread, [`thread`]): it sleeps in `ppoll` on the socket until
//!   a packet, the connection's next timer, or a wake-up; decrypts and handles what came, and
//!   hands every datagram that passes the [`DatagramFilter`](crate::datagrams::DatagramFilter)
//!   to the station's sink — a closure that runs on the network thread and puts the value in
//!   the bounded exchange the loop thread polls. One wake-up per packet, as a blocking `recv`.
//!
//! What it does not carry yet: the control stream, the slave's admission of side-by-side
//! handshakes with Retry under load, and reconnect (a closed `DirectLink` is replaced by a new
//! one). The stations therefore still use [`Link`](crate::Link); this driver is measured
//! beside it in `link/benches/link_latency.rs`.

pub mod core;
pub mod handle;
pub mod mailbox;
pub mod thread;

pub use self::core::{Sink, State};
pub use handle::{DirectLink, DirectStats};
