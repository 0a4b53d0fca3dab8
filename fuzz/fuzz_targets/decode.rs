//! Fuzz target `decode`: any bytes at all into the wire decoder, as one datagram would bring
//! them. It must never panic, and whatever it accepts must be the current version, carry only
//! finite numbers, pass validation, and be canonical (re-encoding gives the same bytes), so
//! nothing it lets through can put a non-finite or out-of-range value on an actuator. The same
//! bytes also go through the datagram filter and a station's wire, which must agree with it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use teleop_link::datagrams::DatagramFilter;
use teleop_wire::{decode, encode, Channel, Validate, Wire, PROTOCOL_VERSION};

#[path = "../../wire/tests/support/floats.rs"]
mod floats;
use floats::floats;

fuzz_target!(|data: &[u8]| {
    let decoded = decode(data);
    if let Ok(env) = &decoded {
        assert_eq!(env.version, PROTOCOL_VERSION);
        assert!(
            floats(&env.body).iter().all(|x| x.is_finite()),
            "accepted a non-finite value: {env:?}"
        );
        assert_eq!(env.validate(), Ok(()), "accepted an invalid envelope");
        assert_eq!(encode(env), data, "accepted a non-canonical encoding");
    }
    // The datagram filter accepts exactly the valid real-time envelopes.
    let filtered = DatagramFilter::new().accept(data);
    match &decoded {
        Ok(env) if env.body.channel() == Channel::Datagram => {
            assert_eq!(filtered.as_ref().ok(), Some(env));
        }
        _ => assert!(filtered.is_err()),
    }
    // A station's wire counts it exactly once, as received or invalid.
    let mut wire = Wire::default();
    let got = wire.receive(data, Channel::Datagram);
    let c = wire.counters();
    assert_eq!(c.received + c.invalid + c.stale, 1);
    assert_eq!(got.is_some(), decoded.is_ok());
    assert_eq!(c.invalid == 1, decoded.is_err());
});
