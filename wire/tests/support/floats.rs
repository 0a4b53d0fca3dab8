//! Every f64 a message carries, read field by field and independently of `validate`: the
//! decoder fuzzers (the libFuzzer target in `fuzz/` and `link/tests/fuzz_decoder.rs`) check
//! that nothing it accepts is non-finite.

use teleop_wire::{ContactParams, Message};

/// Every f64 a message carries, field by field (independently of `validate`).
pub fn floats(m: &Message) -> Vec<f64> {
    match m {
        Message::PositionCommand(p) => p.x_mm.iter().chain(&p.xdot_mm_s).copied().collect(),
        Message::ParameterUpdate(u) => {
            let mut v = match u.params {
                ContactParams::Kv { k, b } => vec![k, b],
                ContactParams::Hc { k, b, n } => vec![k, b, n],
            };
            v.extend([u.surface_mm, u.lambda, u.e_est_n, u.confidence]);
            v
        }
        Message::ForceSample(f) => vec![f.force_n, f.x_s_mm, f.xdot_s_mm_s],
        Message::WaveVariable(w) => vec![w.value, w.integral, w.x_mm, w.b_n_s_mm],
        Message::SafetyState(s) => s.hold_mm.into_iter().chain([s.align_mm]).collect(),
        Message::Hello(_)
        | Message::ModeSwitch(_)
        | Message::ModeAck(_)
        | Message::EStop(_)
        | Message::Reset
        | Message::Heartbeat(_) => Vec::new(),
    }
}
