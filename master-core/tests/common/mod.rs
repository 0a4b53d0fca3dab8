//! Shared setup of the master core's tests: the core under test, the slave's messages, the
//! stylus.
#![allow(dead_code)] // each test binary uses its own subset

use teleop_master_core::{DeviceSample, MasterConfig, MasterCore, MasterEvent};
use teleop_wire::{
    decode, ContactParams, Hello, Message, Mode, ParameterUpdate, Role, SessionCore, SessionId,
    PROTOCOL_VERSION,
};

/// The messages the core queued for the slave, decoded.
pub fn sent(core: &mut MasterCore) -> Vec<Message> {
    std::iter::from_fn(|| core.poll_transmit())
        .map(|t| decode(&t.bytes).unwrap().body)
        .collect()
}

/// The events the core queued.
pub fn events(core: &mut MasterCore) -> Vec<MasterEvent> {
    std::iter::from_fn(|| core.poll_event()).collect()
}

/// A rendering HC core for session 1, otherwise the default configuration.
pub fn hc_core() -> MasterCore {
    MasterCore::new(
        MasterConfig {
            mode: Mode::Hc,
            ..MasterConfig::default()
        },
        SessionId(1),
    )
    .unwrap()
}

/// A valid, confident HC parameter update from the slave with stiffness `k` (surface at 0).
pub fn update(k: f64) -> Message {
    Message::ParameterUpdate(ParameterUpdate {
        params: ContactParams::Hc {
            k,
            b: 1.5e-4,
            n: 1.6,
        },
        surface_mm: 0.0,
        lambda: 0.99,
        e_est_n: 0.01,
        confidence: 0.95,
        valid: true,
        sample_us: 0,
    })
}

/// The slave's Hello.
pub fn slave_hello() -> Message {
    Message::Hello(Hello {
        protocol_version: PROTOCOL_VERSION,
        session_id: SessionId(0),
        role: Role::Slave,
    })
}

/// The stylus held still at `x_mm`.
pub fn still_at(x_mm: f64) -> DeviceSample {
    DeviceSample {
        x_mm,
        xdot_mm_s: 0.0,
    }
}

/// The stylus `ms` after it started pressing from `from_mm` towards `to_mm` at a hand's
/// 10 mm/s, then held there: the virtual tissue is compressed by the hand (which pays for the
/// energy it stores), not made to appear around a stylus that jumped inside.
pub fn pressing(from_mm: f64, to_mm: f64, ms: u64) -> DeviceSample {
    let speed_mm_s = 10.0;
    let travel = (to_mm - from_mm).abs();
    let moved = (ms as f64 * 1e-3 * speed_mm_s).min(travel);
    let sign = (to_mm - from_mm).signum();
    DeviceSample {
        x_mm: from_mm + sign * moved,
        xdot_mm_s: if moved < travel {
            sign * speed_mm_s
        } else {
            0.0
        },
    }
}
