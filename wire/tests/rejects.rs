//! Every way `decode` refuses its input, and that each error names what it found.

mod support;

use support::*;
use teleop_wire::validate::*;
use teleop_wire::*;

fn with_version(mut bytes: Vec<u8>, version: u16) -> Vec<u8> {
    bytes[..2].copy_from_slice(&version.to_le_bytes());
    bytes
}

#[test]
fn another_version_is_refused_naming_both_versions() {
    for g in goldens() {
        for v in [0u16, 1, 2, 4, 0x0100, u16::MAX] {
            let err = decode(&with_version(g.bytes(), v)).unwrap_err();
            assert_eq!(
                err,
                DecodeError::UnsupportedVersion {
                    got: v,
                    expected: PROTOCOL_VERSION
                },
                "{}",
                g.name
            );
            assert_eq!(err.label(), "version");
            let msg = err.to_string();
            assert!(msg.contains(&format!("version {v}")), "{msg}");
            assert!(
                msg.contains(&format!("expected {PROTOCOL_VERSION}")),
                "{msg}"
            );
        }
    }
}

#[test]
fn the_version_is_checked_before_the_body_is_read() {
    // A version-4 header followed by bytes that are no version-3 body at all.
    let bytes = from_hex("0400ffffffffffffffffffff");
    assert_eq!(
        decode(&bytes),
        Err(DecodeError::UnsupportedVersion {
            got: 4,
            expected: 3
        })
    );
    // Envelope.version = 1 (before SafetyState) can be encoded, but is not accepted back.
    let mut e = envelope(Message::Reset);
    e.version = 1;
    assert!(matches!(
        decode(&encode(&e)),
        Err(DecodeError::UnsupportedVersion { got: 1, .. })
    ));
}

#[test]
fn every_truncation_is_refused() {
    for g in goldens() {
        let bytes = g.bytes();
        for len in 0..bytes.len() {
            assert_eq!(
                decode(&bytes[..len]),
                Err(DecodeError::Truncated { len }),
                "{} cut to {len} bytes",
                g.name
            );
        }
    }
    assert_eq!(
        DecodeError::Truncated { len: 5 }.to_string(),
        "message truncated: 5 bytes end before the envelope does"
    );
}

#[test]
fn trailing_bytes_are_refused_with_the_counts() {
    for g in goldens() {
        let mut bytes = g.bytes();
        let used = bytes.len();
        bytes.push(0);
        assert_eq!(
            decode(&bytes),
            Err(DecodeError::TrailingBytes { used, extra: 1 }),
            "{}",
            g.name
        );
        // Two envelopes back to back are not one.
        let mut twice = g.bytes();
        twice.extend(g.bytes());
        assert_eq!(
            decode(&twice),
            Err(DecodeError::TrailingBytes { used, extra: used })
        );
    }
    let msg = DecodeError::TrailingBytes { used: 22, extra: 3 }.to_string();
    assert_eq!(msg, "3 trailing bytes after a 22-byte envelope");
}

#[test]
fn oversize_input_is_refused_unread() {
    let mut bytes = encode(&envelope(Message::Reset));
    bytes.resize(MAX_ENCODED_LEN, 0);
    // At the limit it is read (and has trailing bytes) ...
    assert_eq!(
        decode(&bytes),
        Err(DecodeError::TrailingBytes {
            used: 22,
            extra: MAX_ENCODED_LEN - 22
        })
    );
    // ... one byte over, it is not, even with a wrong version.
    bytes.push(0);
    let over = DecodeError::Oversize {
        len: MAX_ENCODED_LEN + 1,
        max: MAX_ENCODED_LEN,
    };
    assert_eq!(decode(&bytes), Err(over.clone()));
    assert_eq!(decode(&with_version(bytes, 9)), Err(over.clone()));
    assert_eq!(
        over.to_string(),
        "message of 1025 bytes exceeds the limit of 1024 bytes"
    );
}

/// Replaces the bytes at `at` of a golden message.
fn patched(name: &str, at: usize, patch: &str) -> Vec<u8> {
    let g = goldens().into_iter().find(|g| g.name == name).unwrap();
    let mut bytes = g.bytes();
    let patch = from_hex(patch);
    bytes[at..at + patch.len()].copy_from_slice(&patch);
    bytes
}

/// Asserts `bytes` are refused as malformed, with a detail that shows the bad value.
fn assert_malformed(bytes: &[u8], what: &str, found: u32) {
    match decode(bytes) {
        Err(e @ DecodeError::Malformed { .. }) => {
            assert_eq!(e.label(), "malformed");
            let msg = e.to_string();
            assert!(msg.starts_with("malformed message: "), "{msg}");
            assert!(msg.contains(&found.to_string()), "{what}: {msg}");
        }
        other => panic!("{what}: expected Malformed, got {other:?}"),
    }
}

#[test]
fn malformed_bytes_are_refused() {
    const BODY: usize = 18; // first byte after the header
    assert_malformed(&patched("Reset", BODY, "0b000000"), "message index 11", 11);
    assert_malformed(
        &patched("Reset", BODY, "ffffffff"),
        "message index 2^32-1",
        u32::MAX,
    );
    assert_malformed(
        &patched("ParameterUpdate (Hc)", BODY + 4, "02000000"),
        "ContactParams index 2",
        2,
    );
    // valid: after tag, params tag, 3 × k/b/n, surface, lambda, e, confidence
    assert_malformed(
        &patched("ParameterUpdate (Hc)", BODY + 8 + 7 * 8, "02"),
        "bool 2",
        2,
    );
    assert_malformed(
        &patched("Heartbeat (echo)", BODY + 4 + 8, "02"),
        "Option tag 2",
        2,
    );
    assert_malformed(
        &patched("ModeSwitch", BODY + 4, "06000000"),
        "Mode index 6",
        6,
    );
    assert_malformed(&patched("Hello", BODY + 14, "02000000"), "Role index 2", 2);
    assert_malformed(
        &patched("WaveVariable", BODY + 4, "02000000"),
        "WaveDirection index 2",
        2,
    );
}

#[test]
fn an_unknown_estop_reason_still_stops() {
    let bytes = patched("EStop (Watchdog)", 22, "ffff");
    assert_eq!(
        decode(&bytes),
        Ok(envelope(Message::EStop(EStop {
            reason: EStopReason::Other(u16::MAX)
        })))
    );
}

/// Builds a valid sample envelope with one field set to the given value.
type Make = fn(f64) -> Envelope;

/// One f64 field: how to build a message with it set to a value, the bounds it must obey,
/// values that must pass (edges included) and finite values that must not.
struct FieldCase {
    field: &'static str,
    with: Make,
    bounds: Bounds,
    accepted: &'static [f64],
    rejected: &'static [f64],
}

fn pc(f: impl FnOnce(&mut PositionCommand)) -> Envelope {
    let mut m = position_command();
    f(&mut m);
    envelope(Message::PositionCommand(m))
}

fn pu(f: impl FnOnce(&mut ParameterUpdate)) -> Envelope {
    let mut m = parameter_update_hc();
    f(&mut m);
    envelope(Message::ParameterUpdate(m))
}

fn kv(f: impl FnOnce(&mut f64, &mut f64)) -> Envelope {
    let (mut k, mut b) = (0.5, 0.01);
    f(&mut k, &mut b);
    pu(|m| m.params = ContactParams::Kv { k, b })
}

fn hc(f: impl FnOnce(&mut f64, &mut f64, &mut f64)) -> Envelope {
    let (mut k, mut b, mut n) = (0.5, 0.01, 2.0);
    f(&mut k, &mut b, &mut n);
    pu(|m| m.params = ContactParams::Hc { k, b, n })
}

fn fs(f: impl FnOnce(&mut ForceSample)) -> Envelope {
    let mut m = force_sample();
    f(&mut m);
    envelope(Message::ForceSample(m))
}

fn wv(f: impl FnOnce(&mut WaveVariable)) -> Envelope {
    let mut m = wave_variable();
    f(&mut m);
    envelope(Message::WaveVariable(m))
}

fn ss(f: impl FnOnce(&mut SafetyState)) -> Envelope {
    let mut m = safety_state();
    f(&mut m);
    envelope(Message::SafetyState(m))
}

const POS: &[f64] = &[-1000.0, 0.0, 1000.0];
const POS_BAD: &[f64] = &[-1000.001, 1000.001, 1e300];
const VEL: &[f64] = &[-10_000.0, 92.0, 10_000.0];
const VEL_BAD: &[f64] = &[-10_000.5, 10_000.5];

fn field_cases() -> Vec<FieldCase> {
    let mut cases = Vec::new();
    for i in 0..3 {
        // fn pointers cannot capture i, so spell the three components out.
        let (x, xdot): (Make, Make) = match i {
            0 => (|v| pc(|m| m.x_mm[0] = v), |v| pc(|m| m.xdot_mm_s[0] = v)),
            1 => (|v| pc(|m| m.x_mm[1] = v), |v| pc(|m| m.xdot_mm_s[1] = v)),
            _ => (|v| pc(|m| m.x_mm[2] = v), |v| pc(|m| m.xdot_mm_s[2] = v)),
        };
        cases.push(FieldCase {
            field: [
                "PositionCommand.x_mm[0]",
                "PositionCommand.x_mm[1]",
                "PositionCommand.x_mm[2]",
            ][i],
            with: x,
            bounds: POSITION_MM,
            accepted: POS,
            rejected: POS_BAD,
        });
        cases.push(FieldCase {
            field: [
                "PositionCommand.xdot_mm_s[0]",
                "PositionCommand.xdot_mm_s[1]",
                "PositionCommand.xdot_mm_s[2]",
            ][i],
            with: xdot,
            bounds: VELOCITY_MM_S,
            accepted: VEL,
            rejected: VEL_BAD,
        });
    }
    cases.extend([
        FieldCase {
            field: "ParameterUpdate.params.Kv.k",
            with: |v| kv(|k, _| *k = v),
            bounds: STIFFNESS,
            accepted: &[1e-6, 0.5, 1000.0],
            rejected: &[0.0, -0.5, 1000.5],
        },
        FieldCase {
            field: "ParameterUpdate.params.Kv.b",
            with: |v| kv(|_, b| *b = v),
            bounds: DAMPING,
            accepted: &[0.0, 0.01, 100.0],
            rejected: &[-1e-9, 100.5],
        },
        FieldCase {
            field: "ParameterUpdate.params.Hc.k",
            with: |v| hc(|k, _, _| *k = v),
            bounds: STIFFNESS,
            accepted: &[1e-6, 1000.0],
            rejected: &[0.0, -1.0, 2000.0],
        },
        FieldCase {
            field: "ParameterUpdate.params.Hc.b",
            with: |v| hc(|_, b, _| *b = v),
            bounds: DAMPING,
            accepted: &[0.0, 100.0],
            rejected: &[-2e-4, 101.0],
        },
        FieldCase {
            field: "ParameterUpdate.params.Hc.n",
            with: |v| hc(|_, _, n| *n = v),
            bounds: HC_EXPONENT,
            accepted: &[0.01, 1.0, 3.0, 5.0],
            rejected: &[0.0, -1.0, 5.01],
        },
        FieldCase {
            field: "ParameterUpdate.surface_mm",
            with: |v| pu(|m| m.surface_mm = v),
            bounds: POSITION_MM,
            accepted: POS,
            rejected: POS_BAD,
        },
        FieldCase {
            field: "ParameterUpdate.lambda",
            with: |v| pu(|m| m.lambda = v),
            bounds: FORGETTING_FACTOR,
            accepted: &[0.985, 1.0, 1e-9],
            rejected: &[0.0, -0.5, 1.0000001],
        },
        FieldCase {
            field: "ParameterUpdate.e_est_n",
            with: |v| pu(|m| m.e_est_n = v),
            bounds: ESTIMATION_ERROR_N,
            accepted: &[-1000.0, 0.0, 500.0, 1000.0],
            rejected: &[-1000.1, 1e6],
        },
        FieldCase {
            field: "ParameterUpdate.confidence",
            with: |v| pu(|m| m.confidence = v),
            bounds: CONFIDENCE,
            accepted: &[0.0, 0.5, 1.0],
            rejected: &[-1e-12, 1.0000001],
        },
        FieldCase {
            field: "ForceSample.force_n",
            with: |v| fs(|m| m.force_n = v),
            bounds: FORCE_N,
            accepted: &[-100.0, 3.3, 100.0],
            rejected: &[-100.01, 100.01],
        },
        FieldCase {
            field: "ForceSample.x_s_mm",
            with: |v| fs(|m| m.x_s_mm = v),
            bounds: POSITION_MM,
            accepted: POS,
            rejected: POS_BAD,
        },
        FieldCase {
            field: "ForceSample.xdot_s_mm_s",
            with: |v| fs(|m| m.xdot_s_mm_s = v),
            bounds: VELOCITY_MM_S,
            accepted: VEL,
            rejected: VEL_BAD,
        },
        FieldCase {
            field: "WaveVariable.value",
            with: |v| wv(|m| m.value = v),
            bounds: WAVE_VALUE,
            accepted: &[-1e5, 0.0, 1e5],
            rejected: &[-1.00001e5, 2e5],
        },
        FieldCase {
            field: "WaveVariable.integral",
            with: |v| wv(|m| m.integral = v),
            bounds: WAVE_INTEGRAL,
            accepted: &[-1e9, 0.0, 1e9],
            rejected: &[-1.1e9, 1e12],
        },
        FieldCase {
            field: "WaveVariable.x_mm",
            with: |v| wv(|m| m.x_mm = v),
            bounds: POSITION_MM,
            accepted: POS,
            rejected: POS_BAD,
        },
        FieldCase {
            field: "WaveVariable.b_n_s_mm",
            with: |v| wv(|m| m.b_n_s_mm = v),
            bounds: WAVE_IMPEDANCE_N_S_MM,
            accepted: &[1e-3, 0.5, 10.0],
            rejected: &[0.0, -0.5, 9e-4, 10.5],
        },
        FieldCase {
            field: "SafetyState.hold_mm",
            with: |v| ss(|m| m.hold_mm = Some(v)),
            bounds: POSITION_MM,
            accepted: POS,
            rejected: POS_BAD,
        },
        FieldCase {
            field: "SafetyState.align_mm",
            with: |v| ss(|m| m.align_mm = v),
            bounds: ALIGN_MM,
            accepted: &[1e-6, 1.0, 100.0],
            rejected: &[0.0, -1.0, 100.5],
        },
    ]);
    cases
}

#[test]
fn every_f64_field_is_checked() {
    // Every f64 in every message: 6 + 2 + 3 + 4 + 3 + 4 + 2.
    assert_eq!(field_cases().len(), 24);
}

#[test]
fn in_range_values_are_accepted_up_to_the_edges() {
    for c in field_cases() {
        for &v in c.accepted {
            let e = (c.with)(v);
            assert_eq!(decode(&encode(&e)), Ok(e), "{} = {v}", c.field);
        }
    }
}

#[test]
fn non_finite_values_are_refused_naming_the_field() {
    for c in field_cases() {
        for v in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let err = decode(&encode(&(c.with)(v))).unwrap_err();
            assert_eq!(err.label(), "invalid");
            let DecodeError::Invalid(ValidationError::NotFinite {
                field,
                value,
                expected,
            }) = err
            else {
                panic!("{} = {v}: expected NotFinite, got {err:?}", c.field);
            };
            assert_eq!(field, c.field);
            assert_eq!(value.to_bits(), v.to_bits(), "{field}");
            assert_eq!(expected, c.bounds, "{field}");
            let msg = err.to_string();
            assert!(msg.contains(c.field), "{msg}");
            assert!(msg.contains(&format!("{v}")), "{msg}");
            assert!(msg.contains(&c.bounds.to_string()), "{msg}");
        }
    }
}

#[test]
fn out_of_range_values_are_refused_naming_field_value_and_range() {
    for c in field_cases() {
        for &v in c.rejected {
            let err = decode(&encode(&(c.with)(v))).unwrap_err();
            assert_eq!(
                err,
                DecodeError::Invalid(ValidationError::OutOfRange {
                    field: c.field,
                    value: v,
                    expected: c.bounds,
                }),
                "{} = {v}",
                c.field
            );
            let msg = err.to_string();
            assert!(msg.contains(&format!("{} = {v} ", c.field)), "{msg}");
            assert!(msg.ends_with(&format!("expected {}", c.bounds)), "{msg}");
        }
    }
}

#[test]
fn the_message_names_the_unit() {
    let err = decode(&encode(&pc(|m| m.x_mm[1] = 1500.0))).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid message: PositionCommand.x_mm[1] = 1500 is out of range, expected [-1000, 1000] mm"
    );
}

#[test]
fn a_heartbeat_cannot_echo_a_receipt_after_its_own_sending() {
    let mut hb = heartbeat();
    hb.echo.as_mut().unwrap().t_recv_us = hb.t_send_us + 1;
    let err = decode(&encode(&envelope(Message::Heartbeat(hb)))).unwrap_err();
    assert_eq!(
        err,
        DecodeError::Invalid(ValidationError::TimeOrder {
            earlier: "Heartbeat.echo.t_recv_us",
            earlier_us: 5_001,
            later: "Heartbeat.t_send_us",
            later_us: 5_000,
        })
    );
    assert!(err.to_string().contains("5001 µs is after"), "{err}");
    // Equal times are fine: received and answered in the same microsecond.
    hb.echo.as_mut().unwrap().t_recv_us = hb.t_send_us;
    assert!(decode(&encode(&envelope(Message::Heartbeat(hb)))).is_ok());
}

#[test]
fn parameters_cannot_refer_to_a_sample_after_the_envelope_was_sent() {
    let at_send = pu(|m| m.sample_us = SENT_US);
    assert_eq!(decode(&encode(&at_send)), Ok(at_send));
    let err = decode(&encode(&pu(|m| m.sample_us = SENT_US + 1))).unwrap_err();
    let DecodeError::Invalid(v) = &err else {
        panic!("{err:?}")
    };
    assert_eq!(v.field(), "ParameterUpdate.sample_us");
    assert!(matches!(
        v,
        ValidationError::TimeOrder {
            later: "Envelope.sent_us",
            earlier_us: 1_000_001,
            later_us: SENT_US,
            ..
        }
    ));
}

#[test]
fn hello_must_state_its_envelopes_version() {
    let hello = Hello {
        protocol_version: 7,
        session_id: SessionId(1),
        role: Role::Master,
    };
    let err = decode(&encode(&envelope(Message::Hello(hello)))).unwrap_err();
    assert_eq!(
        err,
        DecodeError::Invalid(ValidationError::HelloVersionMismatch {
            hello: 7,
            envelope: PROTOCOL_VERSION
        })
    );
    assert_eq!(
        err.to_string(),
        "invalid message: Hello.protocol_version is 7, but its envelope's version is 3"
    );
}

#[test]
fn the_first_offending_field_is_reported() {
    let e = pc(|m| {
        m.x_mm = [f64::NAN; 3];
        m.xdot_mm_s[0] = f64::INFINITY;
    });
    let Err(DecodeError::Invalid(v)) = decode(&encode(&e)) else {
        panic!()
    };
    assert_eq!(v.field(), "PositionCommand.x_mm[0]");
}

#[test]
fn senders_can_validate_before_sending() {
    assert_eq!(
        envelope(Message::ForceSample(force_sample())).validate(),
        Ok(())
    );
    let bad = fs(|m| m.force_n = 250.0);
    assert!(matches!(
        bad.validate(),
        Err(ValidationError::OutOfRange {
            field: "ForceSample.force_n",
            ..
        })
    ));
}
