//! Shared by the integration tests: one valid envelope of every message kind, with its
//! exact wire bytes written out by hand, field by field, from the format in `codec.rs`.
#![allow(dead_code)]

pub mod floats;

use teleop_wire::*;

/// The 18-byte header every sample uses unless it says otherwise:
/// version 3, seq 0x0102030405060708 (shows the byte order), sent_us 1 000 000.
pub const HEADER: [&str; 3] = ["0300", "0807060504030201", "40420f0000000000"];
pub const SEQ: u64 = 0x0102_0304_0506_0708;
pub const SENT_US: u64 = 1_000_000;

pub fn envelope(body: Message) -> Envelope {
    Envelope::new(SEQ, SENT_US, body)
}

pub struct Golden {
    pub name: &'static str,
    pub envelope: Envelope,
    /// The bytes after the header, as hex, one field per string.
    pub body_hex: &'static [&'static str],
}

impl Golden {
    pub fn bytes(&self) -> Vec<u8> {
        let hex: String = HEADER.iter().chain(self.body_hex).copied().collect();
        from_hex(&hex)
    }
}

pub fn from_hex(hex: &str) -> Vec<u8> {
    assert!(hex.len() % 2 == 0, "odd-length hex");
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex digit"))
        .collect()
}

pub fn position_command() -> PositionCommand {
    PositionCommand {
        x_mm: [1.0, -2.5, 0.0],
        xdot_mm_s: [10.0, 0.0, -0.5],
        model_version: Some(41),
    }
}

pub fn parameter_update_hc() -> ParameterUpdate {
    ParameterUpdate {
        params: ContactParams::Hc {
            k: 0.5,
            b: 0.01,
            n: 2.0,
        },
        surface_mm: 12.5,
        lambda: 1.0,
        e_est_n: -0.25,
        confidence: 0.75,
        valid: true,
        sample_us: 995_000,
    }
}

pub fn parameter_update_kv() -> ParameterUpdate {
    ParameterUpdate {
        params: ContactParams::Kv { k: 0.5, b: 0.01 },
        valid: false,
        ..parameter_update_hc()
    }
}

pub fn force_sample() -> ForceSample {
    ForceSample {
        force_n: 1.25,
        x_s_mm: 12.5,
        xdot_s_mm_s: -4.0,
    }
}

pub fn wave_variable() -> WaveVariable {
    WaveVariable {
        direction: WaveDirection::V,
        value: 3.0,
        integral: -1.5,
        x_mm: 20.0,
        b_n_s_mm: 0.5,
    }
}

pub fn safety_state() -> SafetyState {
    SafetyState {
        latches: Latches {
            master: Some(EStopReason::Operator),
            slave: None,
        },
        hold_mm: Some(1.8),
        align_mm: 1.0,
    }
}

pub fn heartbeat() -> Heartbeat {
    Heartbeat {
        t_send_us: 5_000,
        echo: Some(HeartbeatEcho {
            t_echo_us: 4_000,
            t_recv_us: 4_900,
        }),
    }
}

/// One of every message kind (and both shapes of the enums inside them).
pub fn goldens() -> Vec<Golden> {
    vec![
        Golden {
            name: "PositionCommand",
            envelope: envelope(Message::PositionCommand(position_command())),
            body_hex: &[
                "00000000",         // Message::PositionCommand
                "000000000000f03f", // x_mm[0] = 1.0
                "00000000000004c0", // x_mm[1] = -2.5
                "0000000000000000", // x_mm[2] = 0.0
                "0000000000002440", // xdot_mm_s[0] = 10.0
                "0000000000000000", // xdot_mm_s[1] = 0.0
                "000000000000e0bf", // xdot_mm_s[2] = -0.5
                "01",               // model_version: Some
                "2900000000000000", // 41
            ],
        },
        Golden {
            name: "ParameterUpdate (Hc)",
            envelope: envelope(Message::ParameterUpdate(parameter_update_hc())),
            body_hex: &[
                "01000000",         // Message::ParameterUpdate
                "01000000",         // ContactParams::Hc
                "000000000000e03f", // k = 0.5
                "7b14ae47e17a843f", // b = 0.01
                "0000000000000040", // n = 2.0
                "0000000000002940", // surface_mm = 12.5
                "000000000000f03f", // lambda = 1.0
                "000000000000d0bf", // e_est_n = -0.25
                "000000000000e83f", // confidence = 0.75
                "01",               // valid = true
                "b82e0f0000000000", // sample_us = 995 000
            ],
        },
        Golden {
            name: "ParameterUpdate (Kv)",
            envelope: envelope(Message::ParameterUpdate(parameter_update_kv())),
            body_hex: &[
                "01000000",         // Message::ParameterUpdate
                "00000000",         // ContactParams::Kv
                "000000000000e03f", // k = 0.5
                "7b14ae47e17a843f", // b = 0.01
                "0000000000002940", // surface_mm = 12.5
                "000000000000f03f", // lambda = 1.0
                "000000000000d0bf", // e_est_n = -0.25
                "000000000000e83f", // confidence = 0.75
                "00",               // valid = false
                "b82e0f0000000000", // sample_us = 995 000
            ],
        },
        Golden {
            name: "ForceSample",
            envelope: envelope(Message::ForceSample(force_sample())),
            body_hex: &[
                "02000000",         // Message::ForceSample
                "000000000000f43f", // force_n = 1.25
                "0000000000002940", // x_s_mm = 12.5
                "00000000000010c0", // xdot_s_mm_s = -4.0
            ],
        },
        Golden {
            name: "WaveVariable",
            envelope: envelope(Message::WaveVariable(wave_variable())),
            body_hex: &[
                "03000000",         // Message::WaveVariable
                "01000000",         // WaveDirection::V
                "0000000000000840", // value = 3.0
                "000000000000f8bf", // integral = -1.5
                "0000000000003440", // x_mm = 20.0
                "000000000000e03f", // b_n_s_mm = 0.5
            ],
        },
        Golden {
            name: "Hello",
            envelope: envelope(Message::Hello(Hello {
                protocol_version: 3,
                session_id: SessionId(0x1122_3344_5566_7788),
                role: Role::Slave,
            })),
            body_hex: &[
                "04000000",         // Message::Hello
                "0300",             // protocol_version = 3
                "8877665544332211", // session_id
                "01000000",         // Role::Slave
            ],
        },
        Golden {
            name: "ModeSwitch",
            envelope: envelope(Message::ModeSwitch(ModeSwitch {
                mode: Mode::Wave,
                at_seq: 300,
            })),
            body_hex: &[
                "05000000",         // Message::ModeSwitch
                "04000000",         // Mode::Wave
                "2c01000000000000", // at_seq = 300
            ],
        },
        Golden {
            name: "ModeAck",
            envelope: envelope(Message::ModeAck(ModeAck {
                mode: Mode::Auto,
                at_seq: 300,
            })),
            body_hex: &[
                "06000000",         // Message::ModeAck
                "05000000",         // Mode::Auto
                "2c01000000000000", // at_seq = 300
            ],
        },
        Golden {
            name: "EStop (Watchdog)",
            envelope: envelope(Message::EStop(EStop {
                reason: EStopReason::Watchdog,
            })),
            body_hex: &[
                "07000000", // Message::EStop
                "0200",     // reason code 2
            ],
        },
        Golden {
            name: "EStop (unknown code)",
            envelope: envelope(Message::EStop(EStop {
                reason: EStopReason::Other(0x1234),
            })),
            body_hex: &[
                "07000000", // Message::EStop
                "3412",     // reason code 0x1234
            ],
        },
        Golden {
            name: "Reset",
            envelope: envelope(Message::Reset),
            body_hex: &[
                "08000000", // Message::Reset
            ],
        },
        Golden {
            name: "Heartbeat (echo)",
            envelope: envelope(Message::Heartbeat(heartbeat())),
            body_hex: &[
                "09000000",         // Message::Heartbeat
                "8813000000000000", // t_send_us = 5000
                "01",               // Some
                "a00f000000000000", // t_echo_us = 4000
                "2413000000000000", // t_recv_us = 4900
            ],
        },
        Golden {
            name: "Heartbeat (no echo)",
            envelope: envelope(Message::Heartbeat(Heartbeat {
                t_send_us: 5_000,
                echo: None,
            })),
            body_hex: &[
                "09000000",         // Message::Heartbeat
                "8813000000000000", // t_send_us = 5000
                "00",               // None
            ],
        },
        Golden {
            name: "SafetyState",
            envelope: envelope(Message::SafetyState(safety_state())),
            body_hex: &[
                "0a000000",         // Message::SafetyState
                "01",               // latches.master: Some
                "0100",             // reason code 1 (operator)
                "00",               // latches.slave: None
                "01",               // hold_mm: Some
                "cdccccccccccfc3f", // 1.8
                "000000000000f03f", // align_mm = 1.0
            ],
        },
    ]
}
