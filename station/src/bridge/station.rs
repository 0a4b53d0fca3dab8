//! A station's side of the bridge: what the master's and the slave's `[devices.udp]` glue
//! share, so that both check, open and watch their external device the same way.
//!
//! - [`SectionKeys`]: the keys both `[devices.udp]` sections have (the endpoint's `bind`,
//!   `peer`, `allow_remote`, `timeout_ms`; `x_range_mm`, `v_max_mm_s`), checked with errors
//!   that name the key ([`SectionError`]), and the [`Limits`] they give.
//! - [`StationLink`]: the station's [`Endpoint`] with the device's "silent" and "heard" log
//!   lines, one on each change; a [`Device`] names the peer and says what the station does in
//!   either state.
//!
//! What a station makes of a packet, or of silence, stays in the station.

use crate::bridge::endpoint::{BridgeCounters, Endpoint, EndpointConfig, EndpointConfigError};
use std::net::SocketAddr;
use teleop_wire::bridge::{Kind, Limits, Payload};
use teleop_wire::validate::Bounds;
use tracing::{info, warn};

/// The keys both stations' `[devices.udp]` sections have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionKeys {
    /// `bind`, `peer`, `allow_remote`, `timeout_ms`.
    pub endpoint: EndpointConfig,
    /// Accepted positions, `[min, max]` mm.
    pub x_range_mm: [f64; 2],
    /// Accepted speed, mm/s (symmetric).
    pub v_max_mm_s: f64,
}

/// A `[devices.udp]` value that cannot be used; the message starts with the section and
/// names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SectionError {
    /// `bind`, `peer` or `timeout_ms` ([`EndpointConfig::validate`]).
    #[error("[devices.udp] {0}")]
    Endpoint(EndpointConfigError),
    /// `x_range_mm` is not a finite `[min, max]` with min < max.
    #[error("[devices.udp] x_range_mm = [{lo}, {hi}]: expected [min, max] mm, finite, min < max")]
    XRange {
        /// The minimum given.
        lo: f64,
        /// The maximum given.
        hi: f64,
    },
    /// A bound that is not a finite number > 0.
    #[error("[devices.udp] {key} = {value}: expected {unit} > 0")]
    NotPositive {
        /// The key, e.g. `v_max_mm_s`.
        key: &'static str,
        /// The value given.
        value: f64,
        /// Its unit, e.g. `mm/s`.
        unit: &'static str,
    },
}

impl SectionKeys {
    /// Checks the endpoint, then `x_range_mm`, then `v_max_mm_s`; the error names the key.
    pub fn validate(&self) -> Result<(), SectionError> {
        self.endpoint.validate().map_err(SectionError::Endpoint)?;
        let [lo, hi] = self.x_range_mm;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(SectionError::XRange { lo, hi });
        }
        positive("v_max_mm_s", self.v_max_mm_s, "mm/s")
    }

    /// The accepted ranges: positions and speeds from these keys, forces `f_n`.
    pub fn limits(&self, f_n: Bounds) -> Limits {
        Limits {
            x_mm: Bounds::closed(self.x_range_mm[0], self.x_range_mm[1], "mm"),
            v_mm_s: Bounds::symmetric(self.v_max_mm_s, "mm/s"),
            f_n,
        }
    }
}

/// Checks that `value` (of the key `key`, in `unit`) is finite and > 0.
pub fn positive(key: &'static str, value: f64, unit: &'static str) -> Result<(), SectionError> {
    if !(value > 0.0 && value.is_finite()) {
        return Err(SectionError::NotPositive { key, value, unit });
    }
    Ok(())
}

/// A station's bridge that did not open.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The socket could not be bound or connected.
    #[error("[devices.udp] bind = {bind}: {error}")]
    Bind {
        /// `bind`.
        bind: SocketAddr,
        /// What the system said.
        error: std::io::Error,
    },
    /// The bound address could not be read.
    #[error(transparent)]
    LocalAddr(std::io::Error),
}

/// The device at the other end of a station's bridge, for the log lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Device {
    /// What it is: "haptic device", "robot controller".
    pub name: &'static str,
    /// The packets it sends (and the station takes).
    pub sends: Kind,
    /// What the station does while the device is silent (ends the "silent" line).
    pub when_silent: &'static str,
    /// What the station does while it is heard (ends the "heard" line).
    pub when_heard: &'static str,
}

/// A station's bridge to its device: an [`Endpoint`] that logs when the device falls silent
/// and when it is heard, and sends at the time of the last poll.
#[derive(Debug)]
pub struct StationLink {
    endpoint: Endpoint,
    device: Device,
    /// For the log: no valid packet yet, or silent after the timeout.
    quiet: bool,
    silent: bool,
    now_us: u64,
    /// The newest valid packet's payload, held between packets.
    newest: Option<Payload>,
}

impl StationLink {
    /// Binds the bridge ([`Endpoint::open`]) at station time `now_us` and logs the addresses.
    /// Does not validate `cfg` (see [`SectionKeys::validate`]).
    pub fn open(
        cfg: &EndpointConfig,
        device: Device,
        limits: Limits,
        now_us: u64,
    ) -> Result<StationLink, OpenError> {
        let endpoint =
            Endpoint::open(cfg, device.sends, limits, device.name, now_us).map_err(|error| {
                OpenError::Bind {
                    bind: cfg.bind,
                    error,
                }
            })?;
        let bound = endpoint.local_addr().map_err(OpenError::LocalAddr)?;
        info!(
            bind = %bound,
            peer = %cfg.peer,
            "device bridge open: waiting for {} packets from the {}",
            device.sends,
            device.name
        );
        Ok(StationLink {
            endpoint,
            device,
            // Until the first packet the device counts as quiet (no "silent" warning for that).
            quiet: true,
            silent: false,
            now_us,
            newest: None,
        })
    }

    /// The newest valid packet's payload since the last poll, if any ([`Endpoint::poll`]), at
    /// station time `now_us`; logs a line when the device falls silent or is heard again.
    pub fn poll(&mut self, now_us: u64) -> Option<Payload> {
        self.now_us = now_us;
        let payload = self.endpoint.poll(now_us).map(|p| p.payload);
        if payload.is_some() {
            self.newest = payload;
        }
        self.silent = self.endpoint.is_silent(now_us);
        // For the log: "heard" once a valid packet came, "silent" after the timeout.
        let quiet = self.silent || self.endpoint.last_valid_us().is_none();
        if quiet != self.quiet {
            self.quiet = quiet;
            let d = &self.device;
            if quiet {
                warn!(
                    "the {} is silent (no valid {} packet for longer than the timeout): {}",
                    d.name, d.sends, d.when_silent
                );
            } else {
                info!("the {} is heard: {}", d.name, d.when_heard);
            }
        }
        payload
    }

    /// The newest valid packet's payload while the device is heard (none before the first
    /// or once silent): what holds between packets.
    pub fn held(&self) -> Option<Payload> {
        self.newest.filter(|_| !self.silent)
    }

    /// The newest valid packet's payload ever (none before the first).
    pub fn newest(&self) -> Option<Payload> {
        self.newest
    }

    /// Whether no valid packet came for longer than the timeout, at the last poll
    /// ([`Endpoint::is_silent`]).
    pub fn is_silent(&self) -> bool {
        self.silent
    }

    /// Sends `payload`, stamped with the time of the last poll (or of `open`).
    pub fn send(&mut self, payload: Payload) {
        self.endpoint.send(self.now_us, payload);
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.endpoint.local_addr()
    }

    /// The bridge's counters.
    pub fn counters(&self) -> BridgeCounters {
        self.endpoint.counters()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys() -> SectionKeys {
        SectionKeys {
            endpoint: EndpointConfig {
                bind: "127.0.0.1:7090".parse().unwrap(),
                peer: "127.0.0.1:7091".parse().unwrap(),
                allow_remote: false,
                timeout_ms: 100.0,
            },
            x_range_mm: [-60.0, 60.0],
            v_max_mm_s: 1000.0,
        }
    }

    #[test]
    fn section_errors_name_the_section_and_the_key_in_order() {
        keys().validate().unwrap();
        let e = |k: SectionKeys| k.validate().unwrap_err().to_string();
        let mut k = keys();
        k.endpoint.peer = "10.0.0.2:7091".parse().unwrap();
        k.x_range_mm = [1.0, 1.0];
        assert!(
            e(k).starts_with("[devices.udp] peer = 10.0.0.2:7091: expected a loopback"),
            "the endpoint first: {}",
            e(k)
        );
        k.endpoint.allow_remote = true;
        k.v_max_mm_s = 0.0;
        assert_eq!(
            e(k),
            "[devices.udp] x_range_mm = [1, 1]: expected [min, max] mm, finite, min < max"
        );
        k.x_range_mm = [-1.0, f64::INFINITY];
        assert!(e(k).contains("x_range_mm"));
        k.x_range_mm = [-1.0, 1.0];
        assert_eq!(e(k), "[devices.udp] v_max_mm_s = 0: expected mm/s > 0");
        assert_eq!(
            positive("f_max_n", f64::NAN, "N").unwrap_err().to_string(),
            "[devices.udp] f_max_n = NaN: expected N > 0"
        );
        let l = keys().limits(Bounds::symmetric(5.0, "N"));
        assert!(l.x_mm.contains(60.0) && !l.x_mm.contains(60.5));
        assert!(l.v_mm_s.contains(-1000.0) && !l.f_n.contains(5.5));
    }
}
