//! Congestion control for a link that carries only small, rate-bounded real-time datagrams.
//!
//! # Why not quinn's default
//!
//! QUIC applies congestion control to DATAGRAM frames (docs/ARCHITECTURE.md#known-pitfalls). quinn's default, CUBIC,
//! treats every lost packet as a congestion signal and shrinks its window; on a path with
//! random (non-congestive) loss and a long round trip it stays near its minimum window
//! (2 × 1200 bytes) and so caps the send rate near `window / RTT`. Datagrams offered beyond
//! that wait in quinn's send buffer, where newer ones push out older ones: the receiver
//! sees a fraction of the commands, each older than it should be.
//!
//! Measured by the test `congestion_window_does_not_throttle_1khz_datagrams_under_loss`
//! (`tests/link.rs`; `--nocapture` prints it): 2000 `PositionCommand` datagrams (70 bytes)
//! offered at 1 kHz over loopback through a proxy that drops 10 % of packets each way and
//! delays each by 100 ms (RTT 200 ms), the default 4-slot send queue:
//!
//! | controller | put on the wire | pushed out of the send queue | delivered | final window |
//! |---|---|---|---|---|
//! | CUBIC (quinn's default) | 644 (32 %) | 1356 | 599 (30 %) | 3 377 B |
//! | [`FixedWindow`], 2 MiB | 2000 (100 %) | 0 | 1806 (90 %) | 2 MiB |
//!
//! CUBIC throttles the stream to a third of its rate; the fixed window delivers what the
//! path's loss allows. Hence [`CongestionControl::Fixed`] is the default.
//!
//! # Why a fixed window is safe here
//!
//! The application's rate is bounded and tiny: at most a few envelopes of under 100 bytes per
//! 1 kHz tick each way (≈ 0.3 MB/s including QUIC headers), plus a trickle of control
//! messages. A congestion controller protects the network from a sender that would fill any
//! window it gets; this sender is limited by its clock, not by the window, so a window that
//! merely never binds changes nothing on an uncongested path and does not turn the link into
//! a bulk sender on a congested one. Reliable stream data remains limited by QUIC flow control
//! (stream and connection receive windows), which the window does not replace.

use quinn::congestion::{Controller, ControllerFactory};
use std::any::Any;
use std::sync::Arc;
use std::time::Instant;

/// The default [`FixedWindow`] size: 2 MiB.
///
/// Sizing: the window must exceed the bytes in flight, rate × RTT. At a generous 0.5 MB/s
/// (real traffic is ≈ 0.3 MB/s at 1 kHz) and a 4 s round trip (the 2 s one-way delays of the
/// latency experiments, docs/ARCHITECTURE.md#algorithms-beyond-the-thesis) that is 2 MB.
pub const DEFAULT_FIXED_WINDOW_BYTES: u64 = 2 * 1024 * 1024;

/// Which congestion controller a link uses. The default, [`CongestionControl::Fixed`], was
/// chosen by measurement: see the [module documentation](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CongestionControl {
    /// A window that does not react to loss ([`FixedWindow`]): the default, for the
    /// real-time link.
    #[default]
    Fixed,
    /// A [`FixedWindow`] of a given size in bytes.
    FixedBytes(u64),
    /// quinn's default, CUBIC (RFC 9438): for comparison, or for a link that would carry
    /// bulk data.
    Cubic,
}

impl CongestionControl {
    /// The quinn factory for this choice.
    pub fn factory(self) -> Arc<dyn ControllerFactory + Send + Sync> {
        match self {
            CongestionControl::Fixed => Arc::new(FixedWindowConfig::default()),
            CongestionControl::FixedBytes(bytes) => Arc::new(FixedWindowConfig::new(bytes)),
            CongestionControl::Cubic => Arc::new(quinn::congestion::CubicConfig::default()),
        }
    }
}

/// The configuration (and quinn factory) of a [`FixedWindow`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedWindowConfig {
    window_bytes: u64,
}

impl FixedWindowConfig {
    /// A fixed window of `window_bytes` bytes (at least one 1200-byte packet).
    pub fn new(window_bytes: u64) -> Self {
        FixedWindowConfig {
            window_bytes: window_bytes.max(1200),
        }
    }

    /// The window in bytes.
    pub fn window_bytes(&self) -> u64 {
        self.window_bytes
    }
}

impl Default for FixedWindowConfig {
    /// [`DEFAULT_FIXED_WINDOW_BYTES`].
    fn default() -> Self {
        FixedWindowConfig::new(DEFAULT_FIXED_WINDOW_BYTES)
    }
}

impl ControllerFactory for FixedWindowConfig {
    fn build(self: Arc<Self>, _now: Instant, _current_mtu: u16) -> Box<dyn Controller> {
        Box::new(FixedWindow {
            window_bytes: self.window_bytes,
        })
    }
}

/// A congestion "controller" whose window never changes: loss, ECN marks and persistent
/// congestion are ignored. See the module documentation for why that is safe on this link.
/// quinn still paces packets from this window and the RTT, so bursts stay smooth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedWindow {
    window_bytes: u64,
}

impl Controller for FixedWindow {
    fn on_congestion_event(
        &mut self,
        _now: Instant,
        _sent: Instant,
        _is_persistent_congestion: bool,
        _lost_bytes: u64,
    ) {
    }

    fn on_mtu_update(&mut self, _new_mtu: u16) {}

    fn window(&self) -> u64 {
        self.window_bytes
    }

    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(*self)
    }

    fn initial_window(&self) -> u64 {
        self.window_bytes
    }

    fn into_any(self: Box<Self>) -> Box<dyn Any> {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_window_ignores_loss() {
        let factory = Arc::new(FixedWindowConfig::new(10_000));
        let mut c = factory.build(Instant::now(), 1200);
        assert_eq!(c.window(), 10_000);
        c.on_congestion_event(Instant::now(), Instant::now(), true, 5_000);
        assert_eq!(c.window(), 10_000);
        assert_eq!(c.initial_window(), 10_000);
        assert_eq!(FixedWindowConfig::new(0).window_bytes(), 1200);
    }
}
