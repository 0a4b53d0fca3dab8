//! [`SessionCore`]: what a sans-IO core passes straight through to its [`Session`], and how
//! it is built over one, written once for the master's and the slave's cores.

use crate::{Channel, DecodeError, Session, SessionEvent, SessionId, Transmit};

/// A sans-IO core that owns one [`Session`]: built over a live or an idle one, its transmits,
/// events and last decode error are the session's, and what arrives on either channel goes
/// to its one receiving path.
pub trait SessionCore {
    /// The core's event type.
    type Event: SessionEvent;
    /// The core's configuration.
    type Config;
    /// Why a configuration is refused.
    type Error;

    /// A core over `session`, after validating `cfg`.
    fn with_session(cfg: Self::Config, session: Session<Self::Event>) -> Result<Self, Self::Error>
    where
        Self: Sized;

    /// A core for one session, after validating `cfg`.
    fn new(cfg: Self::Config, session: SessionId) -> Result<Self, Self::Error>
    where
        Self: Sized,
    {
        Self::with_session(cfg, Session::live(session))
    }

    /// A core with no session yet: nothing is sent until the core's `handle_connected`.
    fn idle(cfg: Self::Config) -> Result<Self, Self::Error>
    where
        Self: Sized,
    {
        Self::with_session(cfg, Session::idle())
    }

    /// An encoded envelope from the peer on `channel`: decoded and validated (datagrams
    /// newest-wins; the stream reliable and ordered); invalid ones are counted and dropped.
    fn handle_received(&mut self, now_us: u64, bytes: &[u8], channel: Channel);

    /// A datagram from the peer.
    fn handle_datagram(&mut self, now_us: u64, bytes: &[u8]) {
        self.handle_received(now_us, bytes, Channel::Datagram);
    }

    /// A control-stream message from the peer.
    fn handle_stream(&mut self, now_us: u64, bytes: &[u8]) {
        self.handle_received(now_us, bytes, Channel::Stream);
    }

    /// The session (the wire and the events) this core drives.
    fn session(&self) -> &Session<Self::Event>;

    /// The same, to take transmits and events from.
    fn session_mut(&mut self) -> &mut Session<Self::Event>;

    /// The next message for the network, if any.
    fn poll_transmit(&mut self) -> Option<Transmit> {
        self.session_mut().poll_transmit()
    }

    /// The next event, oldest first.
    fn poll_event(&mut self) -> Option<Self::Event> {
        self.session_mut().poll_event()
    }

    /// The last decode error, for logs.
    fn last_decode_error(&self) -> Option<&DecodeError> {
        self.session().last_decode_error()
    }
}

/// Implements [`SessionCore`] for a core type whose field `session` is its [`Session`], whose
/// `build(cfg, session)` validates and builds it, and whose `receive(now_us, bytes, channel)`
/// handles what arrives: `session_core!(MasterCore, MasterEvent, MasterConfig, ConfigError)`.
#[macro_export]
macro_rules! session_core {
    ($core:ty, $event:ty, $config:ty, $error:ty) => {
        impl $crate::SessionCore for $core {
            type Event = $event;
            type Config = $config;
            type Error = $error;

            fn with_session(
                cfg: $config,
                session: $crate::Session<$event>,
            ) -> ::core::result::Result<Self, $error> {
                Self::build(cfg, session)
            }

            fn handle_received(&mut self, now_us: u64, bytes: &[u8], channel: $crate::Channel) {
                self.receive(now_us, bytes, channel);
            }

            fn session(&self) -> &$crate::Session<$event> {
                &self.session
            }

            fn session_mut(&mut self) -> &mut $crate::Session<$event> {
                &mut self.session
            }
        }
    };
}
