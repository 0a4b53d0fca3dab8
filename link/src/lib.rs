//! The QUIC link between the master and the slave (docs/ARCHITECTURE.md#transport, docs/ARCHITECTURE.md#safety-in-one-place-each, docs/ARCHITECTURE.md#known-pitfalls).
//!
//! One QUIC connection per session (quinn, ALPN `teleop/1`): the slave listens, the master
//! connects. On it:
//!
//! - **real-time messages** (position commands, parameters, forces, wave variables) as QUIC
//!   DATAGRAMs: unreliable, latest wins, older sequence numbers dropped, a send queue of a few
//!   datagrams so nothing stale waits ([`datagrams`]);
//! - **control messages** (hello, mode switch, e-stop, reset, heartbeat) on one bidirectional
//!   stream, length-prefixed frames of encoded envelopes ([`control_stream`]);
//! - **mutual TLS** from a private CA: each side accepts only a peer whose certificate that CA
//!   signed for its role's purpose ([`tls`], [`purpose`]);
//! - **admission** on the slave: handshakes side by side, a bounded number in flight, a QUIC
//!   Retry under load, a short handshake bound, so no outsider can hold the door shut
//!   ([`accept`]); on the master, one endpoint for every attempt and every error of an
//!   attempt a reason to try again ([`connector`]);
//! - a congestion window that does not throttle the small, rate-bounded datagrams under
//!   random loss ([`congestion`]);
//! - heartbeat-based clock offset and RTT estimation ([`clock`]) and a reconnect backoff
//!   ([`reconnect`]).
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use teleop_link::{keygen, Link, TlsIdentity};
//! use teleop_wire::{Envelope, Message, PositionCommand, Role};
//!
//! let dir = std::path::Path::new("certs");
//! keygen(dir)?; // once: ca.pem, master.pem/.key, slave.pem/.key
//!
//! // Slave
//! let listener = Link::listen("0.0.0.0:4433".parse()?, &TlsIdentity::load_dir(dir, Role::Slave)?)?;
//! # let _ = async {
//! let slave = listener.accept().await?;
//! # Ok::<_, teleop_link::LinkError>(()) };
//!
//! // Master
//! let master = Link::connect(
//!     "127.0.0.1:4433".parse()?,
//!     &TlsIdentity::load_dir(dir, Role::Master)?,
//!     "slave",
//! )
//! .await?;
//! master.send_datagram(&Envelope::new(0, 0, Message::PositionCommand(PositionCommand {
//!     x_mm: [0.0; 3],
//!     xdot_mm_s: [0.0; 3],
//!     model_version: None,
//! })))?;
//! # Ok(()) }
//! ```

pub mod accept;
pub mod clock;
pub mod congestion;
pub mod connector;
pub mod control_stream;
mod counters;
pub mod datagrams;
pub mod endpoint;
pub mod purpose;
pub mod reconnect;
pub mod sansio;
pub mod tls;

pub use accept::{AcceptStats, Listener};

pub use clock::{ClockEstimate, ClockEstimator};
pub use congestion::{CongestionControl, FixedWindow, FixedWindowConfig};
pub use connector::{ConnectStats, Connector};
pub use control_stream::FrameError;
pub use datagrams::DatagramRejection;
pub use endpoint::{CloseCode, Link, LinkConfig, LinkError, LinkStats};
pub use purpose::PurposeError;
pub use reconnect::{connect_with_retry, Backoff, BackoffConfig, RetryError, RetryLimit};
pub use tls::{
    cert_file_name, key_file_name, keygen, keygen_with, KeygenOptions, KeygenPaths, LeafPem, Pki,
    TlsError, TlsIdentity, Validity, ALPN, CA_CERT_FILE,
};
