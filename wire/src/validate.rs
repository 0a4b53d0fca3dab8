//! Validation of every received value (docs/ARCHITECTURE.md#safety-in-one-place-each): finite, in range, consistent.
//!
//! The ranges are sanity walls against corrupt, hostile or buggy peers, not control policy:
//! each is wider than anything a working station sends (the slave's 92 mm/s speed limit,
//! the master's 3.3 N device maximum and the estimator's own projections are enforced where
//! they belong), and narrow enough that a value inside cannot be absurd. [`decode`] applies
//! them to everything it returns; senders may call [`Validate::validate`] to catch their own
//! bugs before the peer does.
//!
//! [`decode`]: crate::decode

pub use crate::bounds::Bounds;
use crate::envelope::Envelope;
use crate::error::ValidationError;
use crate::message::{
    ContactParams, EStop, ForceSample, Heartbeat, Hello, Message, ModeAck, ModeSwitch,
    ParameterUpdate, PositionCommand, SafetyState, WaveVariable,
};
/// Positions, 3-D components and tool-axis coordinates: |x| ≤ 1000 mm (a 2 m cube around
/// the master origin, far beyond any surgical workspace).
pub const POSITION_MM: Bounds = Bounds::symmetric(1_000.0, "mm");

/// Velocities: |ẋ| ≤ 10 000 mm/s (10 m/s; the slave is limited to 92 mm/s, Table 3.1).
pub const VELOCITY_MM_S: Bounds = Bounds::symmetric(10_000.0, "mm/s");

/// Measured forces: |F| ≤ 100 N (the device renders at most 3.3 N, Table 3.4).
pub const FORCE_N: Bounds = Bounds::symmetric(100.0, "N");

/// Estimation error e = F_s − F_model: |e| ≤ 1000 N. Wider than [`FORCE_N`] because a
/// poorly fitted model can predict forces far beyond the sensor's range, and a large
/// diagnostic must not cost the parameter update it rides on.
pub const ESTIMATION_ERROR_N: Bounds = Bounds::symmetric(1_000.0, "N");

/// Stiffness K: 0 < K ≤ 1000, in N/mm (KV) or N/mmⁿ (HC). Strictly positive: only passive
/// models are published (docs/ARCHITECTURE.md#algorithms-beyond-the-thesis).
pub const STIFFNESS: Bounds = Bounds::open_closed(0.0, 1_000.0, "N/mm or N/mm^n");

/// Damping B: 0 ≤ B ≤ 100, in N·s/mm (KV) or N·s/mm⁽ⁿ⁺¹⁾ (HC). Never negative: negative
/// damping injects energy into the operator's hand.
pub const DAMPING: Bounds = Bounds::closed(0.0, 100.0, "N*s/mm or N*s/mm^(n+1)");

/// Hunt-Crossley exponent: 0 < n ≤ 5 (the live estimator projects onto [1, 3] by default;
/// its configurable floor must stay above 0).
pub const HC_EXPONENT: Bounds = Bounds::open_closed(0.0, 5.0, "");

/// Forgetting factor: 0 < λ ≤ 1 (eq. 6.7 clips it to [λ_min, 1]).
pub const FORGETTING_FACTOR: Bounds = Bounds::open_closed(0.0, 1.0, "");

/// Model confidence: 0 ≤ c ≤ 1.
pub const CONFIDENCE: Bounds = Bounds::closed(0.0, 1.0, "");

/// Wave impedance: 0.001 ≤ b ≤ 10 N·s/mm. Positive, since the transform divides by √(2b).
pub const WAVE_IMPEDANCE_N_S_MM: Bounds = Bounds::closed(1e-3, 10.0, "N*s/mm");

/// Wave value: |u|, |v| ≤ 1e5 √(N·mm/s). A wave built from values inside [`VELOCITY_MM_S`]
/// and [`FORCE_N`] is at most (b·10⁴ + 100)/√(2b) over [`WAVE_IMPEDANCE_N_S_MM`], i.e.
/// ≈ 2.2e4 at b = 10: the bound leaves more than 4× headroom.
pub const WAVE_VALUE: Bounds = Bounds::symmetric(1e5, "sqrt(N*mm/s)");

/// Wave integral: |U|, |V| ≤ 1e9 √(N·mm·s). It grows with the impulse ∫F dt; 100 N held
/// for 12 h at the smallest impedance gives ≈ 1e8, so the bound leaves 10× headroom.
pub const WAVE_INTEGRAL: Bounds = Bounds::symmetric(1e9, "sqrt(N*mm*s)");

/// Re-engagement distance: 0 < d ≤ 100 mm (the slave's default is 1 mm).
pub const ALIGN_MM: Bounds = Bounds::open_closed(0.0, 100.0, "mm");

/// Checks that a received value is what it claims to be.
pub trait Validate {
    /// `Ok` when every value is finite, in range and consistent; otherwise the first
    /// offending field, in declaration order.
    fn validate(&self) -> Result<(), ValidationError>;
}

/// Checks one value against its bounds, naming `field` in the error.
pub fn check(field: &'static str, value: f64, expected: Bounds) -> Result<(), ValidationError> {
    if !value.is_finite() {
        Err(ValidationError::NotFinite {
            field,
            value,
            expected,
        })
    } else if !expected.contains(value) {
        Err(ValidationError::OutOfRange {
            field,
            value,
            expected,
        })
    } else {
        Ok(())
    }
}

fn check_vec3(
    fields: &[&'static str; 3],
    values: &[f64; 3],
    expected: Bounds,
) -> Result<(), ValidationError> {
    fields
        .iter()
        .zip(values)
        .try_for_each(|(&field, &value)| check(field, value, expected))
}

impl Validate for PositionCommand {
    fn validate(&self) -> Result<(), ValidationError> {
        const X: [&str; 3] = [
            "PositionCommand.x_mm[0]",
            "PositionCommand.x_mm[1]",
            "PositionCommand.x_mm[2]",
        ];
        const XDOT: [&str; 3] = [
            "PositionCommand.xdot_mm_s[0]",
            "PositionCommand.xdot_mm_s[1]",
            "PositionCommand.xdot_mm_s[2]",
        ];
        check_vec3(&X, &self.x_mm, POSITION_MM)?;
        check_vec3(&XDOT, &self.xdot_mm_s, VELOCITY_MM_S)
    }
}

impl Validate for ContactParams {
    fn validate(&self) -> Result<(), ValidationError> {
        match *self {
            ContactParams::Kv { k, b } => {
                check("ParameterUpdate.params.Kv.k", k, STIFFNESS)?;
                check("ParameterUpdate.params.Kv.b", b, DAMPING)
            }
            ContactParams::Hc { k, b, n } => {
                check("ParameterUpdate.params.Hc.k", k, STIFFNESS)?;
                check("ParameterUpdate.params.Hc.b", b, DAMPING)?;
                check("ParameterUpdate.params.Hc.n", n, HC_EXPONENT)
            }
        }
    }
}

impl Validate for ParameterUpdate {
    fn validate(&self) -> Result<(), ValidationError> {
        self.params.validate()?;
        check("ParameterUpdate.surface_mm", self.surface_mm, POSITION_MM)?;
        check("ParameterUpdate.lambda", self.lambda, FORGETTING_FACTOR)?;
        check("ParameterUpdate.e_est_n", self.e_est_n, ESTIMATION_ERROR_N)?;
        check("ParameterUpdate.confidence", self.confidence, CONFIDENCE)
    }
}

impl Validate for ForceSample {
    fn validate(&self) -> Result<(), ValidationError> {
        check("ForceSample.force_n", self.force_n, FORCE_N)?;
        check("ForceSample.x_s_mm", self.x_s_mm, POSITION_MM)?;
        check("ForceSample.xdot_s_mm_s", self.xdot_s_mm_s, VELOCITY_MM_S)
    }
}

impl Validate for WaveVariable {
    fn validate(&self) -> Result<(), ValidationError> {
        check("WaveVariable.value", self.value, WAVE_VALUE)?;
        check("WaveVariable.integral", self.integral, WAVE_INTEGRAL)?;
        check("WaveVariable.x_mm", self.x_mm, POSITION_MM)?;
        check(
            "WaveVariable.b_n_s_mm",
            self.b_n_s_mm,
            WAVE_IMPEDANCE_N_S_MM,
        )
    }
}

impl Validate for Heartbeat {
    fn validate(&self) -> Result<(), ValidationError> {
        match self.echo {
            Some(echo) if echo.t_recv_us > self.t_send_us => Err(ValidationError::TimeOrder {
                earlier: "Heartbeat.echo.t_recv_us",
                earlier_us: echo.t_recv_us,
                later: "Heartbeat.t_send_us",
                later_us: self.t_send_us,
            }),
            _ => Ok(()),
        }
    }
}

/// Nothing to check on its own: every bit pattern that decodes is meaningful. The version
/// is checked against the envelope by [`Envelope`]'s validation.
impl Validate for Hello {
    fn validate(&self) -> Result<(), ValidationError> {
        Ok(())
    }
}

/// Nothing to check: every mode and sequence point is meaningful.
impl Validate for ModeSwitch {
    fn validate(&self) -> Result<(), ValidationError> {
        Ok(())
    }
}

/// Nothing to check: every mode and sequence point is meaningful.
impl Validate for ModeAck {
    fn validate(&self) -> Result<(), ValidationError> {
        Ok(())
    }
}

/// Nothing to check: every reason code, even an unknown one, must stop the robot.
impl Validate for EStop {
    fn validate(&self) -> Result<(), ValidationError> {
        Ok(())
    }
}

/// Every reason code, even an unknown one, holds the robot; the positions must be sane.
impl Validate for SafetyState {
    fn validate(&self) -> Result<(), ValidationError> {
        if let Some(hold) = self.hold_mm {
            check("SafetyState.hold_mm", hold, POSITION_MM)?;
        }
        check("SafetyState.align_mm", self.align_mm, ALIGN_MM)
    }
}

impl Validate for Message {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            Message::PositionCommand(m) => m.validate(),
            Message::ParameterUpdate(m) => m.validate(),
            Message::ForceSample(m) => m.validate(),
            Message::WaveVariable(m) => m.validate(),
            Message::Hello(m) => m.validate(),
            Message::ModeSwitch(m) => m.validate(),
            Message::ModeAck(m) => m.validate(),
            Message::EStop(m) => m.validate(),
            Message::Reset => Ok(()),
            Message::Heartbeat(m) => m.validate(),
            Message::SafetyState(m) => m.validate(),
        }
    }
}

/// The body's own checks, then those that relate it to the envelope: a [`Hello`] states
/// the envelope's version, and a [`ParameterUpdate`] never refers to a sample taken after
/// it was sent. The envelope's version itself is the codec's business (it is checked
/// before the body is decoded).
impl Validate for Envelope {
    fn validate(&self) -> Result<(), ValidationError> {
        self.body.validate()?;
        match self.body {
            Message::Hello(hello) if hello.protocol_version != self.version => {
                Err(ValidationError::HelloVersionMismatch {
                    hello: hello.protocol_version,
                    envelope: self.version,
                })
            }
            Message::ParameterUpdate(p) if p.sample_us > self.sent_us => {
                Err(ValidationError::TimeOrder {
                    earlier: "ParameterUpdate.sample_us",
                    earlier_us: p.sample_us,
                    later: "Envelope.sent_us",
                    later_us: self.sent_us,
                })
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_respect_open_and_closed_ends() {
        assert!(FORGETTING_FACTOR.contains(1.0));
        assert!(!FORGETTING_FACTOR.contains(0.0));
        assert!(FORGETTING_FACTOR.contains(f64::MIN_POSITIVE));
        assert!(!FORGETTING_FACTOR.contains(1.0 + f64::EPSILON));
        assert!(CONFIDENCE.contains(0.0) && CONFIDENCE.contains(1.0));
        assert!(!CONFIDENCE.contains(-f64::MIN_POSITIVE));
        assert!(POSITION_MM.contains(-1_000.0) && !POSITION_MM.contains(-1_000.000_001));
        assert!(!POSITION_MM.contains(f64::NAN));
        assert!(DAMPING.contains(0.0) && !DAMPING.contains(-1e-300));
        assert!(!STIFFNESS.contains(0.0) && STIFFNESS.contains(1e-6));
    }

    #[test]
    fn bounds_display_interval_notation_with_unit() {
        assert_eq!(POSITION_MM.to_string(), "[-1000, 1000] mm");
        assert_eq!(FORGETTING_FACTOR.to_string(), "(0, 1]");
        assert_eq!(WAVE_IMPEDANCE_N_S_MM.to_string(), "[0.001, 10] N*s/mm");
    }

    #[test]
    fn check_distinguishes_non_finite_from_out_of_range() {
        assert_eq!(check("f", 3.0, FORCE_N), Ok(()));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(matches!(
                check("f", bad, FORCE_N),
                Err(ValidationError::NotFinite { field: "f", .. })
            ));
        }
        assert_eq!(
            check("f", 100.5, FORCE_N),
            Err(ValidationError::OutOfRange {
                field: "f",
                value: 100.5,
                expected: FORCE_N
            })
        );
    }

    #[test]
    fn wave_value_bound_covers_every_wave_built_from_valid_inputs() {
        // max over b of (b·v_max + f_max)/√(2b) is at an end of the impedance range.
        for b in [WAVE_IMPEDANCE_N_S_MM.min, WAVE_IMPEDANCE_N_S_MM.max] {
            let u = (b * VELOCITY_MM_S.max + FORCE_N.max) / (2.0 * b).sqrt();
            assert!(u * 4.0 < WAVE_VALUE.max, "b = {b}: u = {u}");
        }
    }
}
