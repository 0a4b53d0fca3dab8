//! Property tests: every valid message round-trips; nothing the network can send makes
//! `decode` panic; whatever `decode` accepts is valid and canonical.

mod support;

use proptest::prelude::*;
use teleop_wire::validate::*;
use teleop_wire::*;

/// Values in `b`, with its ends and ±0 (when inside) tried often.
fn within(b: Bounds) -> impl Strategy<Value = f64> {
    let lo = if b.min_inclusive {
        b.min
    } else {
        // The smallest double above `min`, for the open ends used here (min = 0).
        assert_eq!(b.min, 0.0);
        f64::from_bits(1)
    };
    let mut edges = vec![lo, b.max];
    if b.contains(0.0) {
        edges.extend([0.0, -0.0]);
    }
    prop_oneof![
        1 => proptest::sample::select(edges),
        4 => lo..=b.max,
    ]
}

fn vec3(b: Bounds) -> impl Strategy<Value = [f64; 3]> {
    [within(b), within(b), within(b)]
}

fn position_command() -> impl Strategy<Value = PositionCommand> {
    (
        vec3(POSITION_MM),
        vec3(VELOCITY_MM_S),
        proptest::option::of(any::<u64>()),
    )
        .prop_map(|(x_mm, xdot_mm_s, model_version)| PositionCommand {
            x_mm,
            xdot_mm_s,
            model_version,
        })
}

fn contact_params() -> impl Strategy<Value = ContactParams> {
    prop_oneof![
        (within(STIFFNESS), within(DAMPING)).prop_map(|(k, b)| ContactParams::Kv { k, b }),
        (within(STIFFNESS), within(DAMPING), within(HC_EXPONENT))
            .prop_map(|(k, b, n)| ContactParams::Hc { k, b, n }),
    ]
}

/// A parameter update whose sample is no later than `sent_us`.
fn parameter_update(sent_us: u64) -> impl Strategy<Value = ParameterUpdate> {
    (
        contact_params(),
        within(POSITION_MM),
        within(FORGETTING_FACTOR),
        within(ESTIMATION_ERROR_N),
        within(CONFIDENCE),
        any::<bool>(),
        0..=sent_us,
    )
        .prop_map(
            |(params, surface_mm, lambda, e_est_n, confidence, valid, sample_us)| ParameterUpdate {
                params,
                surface_mm,
                lambda,
                e_est_n,
                confidence,
                valid,
                sample_us,
            },
        )
}

fn force_sample() -> impl Strategy<Value = ForceSample> {
    (within(FORCE_N), within(POSITION_MM), within(VELOCITY_MM_S)).prop_map(
        |(force_n, x_s_mm, xdot_s_mm_s)| ForceSample {
            force_n,
            x_s_mm,
            xdot_s_mm_s,
        },
    )
}

fn wave_variable() -> impl Strategy<Value = WaveVariable> {
    (
        prop_oneof![Just(WaveDirection::U), Just(WaveDirection::V)],
        within(WAVE_VALUE),
        within(WAVE_INTEGRAL),
        within(POSITION_MM),
        within(WAVE_IMPEDANCE_N_S_MM),
    )
        .prop_map(
            |(direction, value, integral, x_mm, b_n_s_mm)| WaveVariable {
                direction,
                value,
                integral,
                x_mm,
                b_n_s_mm,
            },
        )
}

fn mode() -> impl Strategy<Value = Mode> {
    proptest::sample::select(Mode::ALL.to_vec())
}

fn heartbeat() -> impl Strategy<Value = Heartbeat> {
    (
        any::<u64>(),
        proptest::option::of((any::<u64>(), any::<u64>())),
    )
        .prop_map(|(t_send_us, echo)| Heartbeat {
            t_send_us,
            echo: echo.map(|(t_echo_us, t_recv)| HeartbeatEcho {
                t_echo_us,
                t_recv_us: t_recv.min(t_send_us),
            }),
        })
}

fn message(sent_us: u64) -> impl Strategy<Value = Message> {
    prop_oneof![
        position_command().prop_map(Message::PositionCommand),
        parameter_update(sent_us).prop_map(Message::ParameterUpdate),
        force_sample().prop_map(Message::ForceSample),
        wave_variable().prop_map(Message::WaveVariable),
        (any::<u64>(), any::<bool>()).prop_map(|(id, master)| Message::Hello(Hello {
            protocol_version: PROTOCOL_VERSION,
            session_id: SessionId(id),
            role: if master { Role::Master } else { Role::Slave },
        })),
        (mode(), any::<u64>())
            .prop_map(|(mode, at_seq)| Message::ModeSwitch(ModeSwitch { mode, at_seq })),
        (mode(), any::<u64>())
            .prop_map(|(mode, at_seq)| Message::ModeAck(ModeAck { mode, at_seq })),
        any::<u16>().prop_map(|code| Message::EStop(EStop {
            reason: EStopReason::from(code)
        })),
        Just(Message::Reset),
        heartbeat().prop_map(Message::Heartbeat),
        (
            proptest::option::of(any::<u16>()),
            proptest::option::of(any::<u16>()),
            proptest::option::of(-1000.0..=1000.0f64),
            0.001..=100.0f64,
        )
            .prop_map(|(master, slave, hold_mm, align_mm)| Message::SafetyState(
                SafetyState {
                    latches: Latches {
                        master: master.map(EStopReason::from),
                        slave: slave.map(EStopReason::from),
                    },
                    hold_mm,
                    align_mm,
                }
            )),
    ]
}

fn valid_envelope() -> impl Strategy<Value = Envelope> {
    (any::<u64>(), any::<u64>()).prop_flat_map(|(seq, sent_us)| {
        message(sent_us).prop_map(move |body| Envelope::new(seq, sent_us, body))
    })
}

/// The fixed encoded size of each message kind.
fn encoded_len(m: &Message) -> usize {
    18 + 4
        + match m {
            Message::PositionCommand(c) => {
                6 * 8 + 1 + if c.model_version.is_some() { 8 } else { 0 }
            }
            Message::ParameterUpdate(p) => {
                4 + match p.params {
                    ContactParams::Kv { .. } => 2 * 8,
                    ContactParams::Hc { .. } => 3 * 8,
                } + 4 * 8
                    + 1
                    + 8
            }
            Message::ForceSample(_) => 3 * 8,
            Message::WaveVariable(_) => 4 + 4 * 8,
            Message::Hello(_) => 2 + 8 + 4,
            Message::ModeSwitch(_) | Message::ModeAck(_) => 4 + 8,
            Message::EStop(_) => 2,
            Message::Reset => 0,
            Message::Heartbeat(h) => 8 + 1 + if h.echo.is_some() { 16 } else { 0 },
            Message::SafetyState(s) => {
                let latch = |l: Option<EStopReason>| 1 + if l.is_some() { 2 } else { 0 };
                latch(s.latches.master)
                    + latch(s.latches.slave)
                    + 1
                    + if s.hold_mm.is_some() { 8 } else { 0 }
                    + 8
            }
        }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    #[test]
    fn every_valid_envelope_round_trips(e in valid_envelope()) {
        prop_assert_eq!(e.validate(), Ok(()));
        let bytes = encode(&e);
        prop_assert_eq!(bytes.len(), encoded_len(&e.body), "{}", e.body.name());
        let back = decode(&bytes);
        prop_assert_eq!(&back, &Ok(e));
        // Bit-exact, not just ==: -0.0 stays -0.0.
        prop_assert_eq!(encode(&back.unwrap()), bytes);
    }

    #[test]
    fn decoding_random_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..1100)) {
        if let Ok(e) = decode(&bytes) {
            prop_assert_eq!(e.validate(), Ok(()));
            prop_assert_eq!(encode(&e), bytes);
        }
    }

    #[test]
    fn decoding_random_bodies_never_panics(
        tag in 0u32..13,
        body in proptest::collection::vec(any::<u8>(), 0..120),
    ) {
        // A right version and a plausible message tag, so the body parser is exercised.
        let mut bytes = encode(&Envelope::new(0, 0, Message::Reset));
        bytes.truncate(18);
        bytes.extend(tag.to_le_bytes());
        bytes.extend(&body);
        if let Ok(e) = decode(&bytes) {
            prop_assert_eq!(e.validate(), Ok(()));
            prop_assert_eq!(encode(&e), bytes);
        }
    }

    #[test]
    fn truncated_or_corrupted_envelopes_are_refused_or_valid_and_canonical(
        e in valid_envelope(),
        at in any::<prop::sample::Index>(),
        byte in any::<u8>(),
        cut in any::<prop::sample::Index>(),
    ) {
        let good = encode(&e);
        // Any strict prefix of a valid envelope is truncated.
        let len = cut.index(good.len());
        prop_assert_eq!(decode(&good[..len]), Err(DecodeError::Truncated { len }));
        let mut bytes = good;
        let i = at.index(bytes.len());
        bytes[i] = byte;
        match decode(&bytes) {
            Ok(d) => {
                prop_assert_eq!(d.validate(), Ok(()));
                prop_assert_eq!(encode(&d), bytes.clone());
            }
            Err(err) => prop_assert!(!matches!(err, DecodeError::Oversize { .. }), "{:?}", err),
        }
    }

    #[test]
    fn a_non_finite_force_is_never_accepted(
        e in force_sample(),
        which in 0usize..3,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ) {
        let mut m = e;
        let field = match which {
            0 => { m.force_n = bad; "ForceSample.force_n" }
            1 => { m.x_s_mm = bad; "ForceSample.x_s_mm" }
            _ => { m.xdot_s_mm_s = bad; "ForceSample.xdot_s_mm_s" }
        };
        let err = decode(&encode(&support::envelope(Message::ForceSample(m)))).unwrap_err();
        prop_assert!(
            matches!(err, DecodeError::Invalid(ValidationError::NotFinite { field: f, .. }) if f == field),
            "{:?}", err
        );
    }
}
