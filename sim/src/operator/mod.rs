//! The human operator at the master: what moves the stylus.
//!
//! - [`OperatorKind::Palpation`]: a closed-loop hand following the chapter 5 protocol
//!   (approach, insertion to ≈ 2.9 N, palpation strokes, retraction) — [`palpation`], with the
//!   hand + stylus dynamics of [`hand`].
//! - [`OperatorKind::Sine`]: the open-loop eq. 4.11 trajectory of §4.3.2 — [`sine`].
//! - [`OperatorKind::Hold`]: the palpation hand that, once inserted, moves to the centre of its
//!   strokes and holds still there instead of stroking — the test of a rendering that must not
//!   oscillate under a still hand ([`palpation`]).
//!
//! Call [`Operator::step`] once per haptic tick with the force the device renders on the stylus;
//! it returns the stylus position and velocity along the tool axis (mm, mm/s; positive into the
//! environment). The felt force is positive when it pushes the stylus back.

pub mod hand;
pub mod palpation;
pub mod sine;

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
pub use hand::HandParams;
pub use palpation::{PalpationOperator, PalpationParams};
pub use sine::{SineOperator, SineParams};

/// Which operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorKind {
    /// Closed-loop palpation, chapter 5.
    Palpation,
    /// Open-loop eq. 4.11.
    Sine,
    /// Closed-loop insertion, then a still hand at the palpation centre.
    Hold,
}

impl OperatorKind {
    /// The name used on command lines and in files: `palpation`, `sine` or `hold`.
    pub fn name(self) -> &'static str {
        match self {
            OperatorKind::Palpation => "palpation",
            OperatorKind::Sine => "sine",
            OperatorKind::Hold => "hold",
        }
    }
}

impl FromStr for OperatorKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "palpation" => Ok(OperatorKind::Palpation),
            "sine" => Ok(OperatorKind::Sine),
            "hold" => Ok(OperatorKind::Hold),
            other => Err(ConfigError::Unknown {
                field: "operator".into(),
                value: other.into(),
                expected: "palpation, sine, hold".into(),
            }),
        }
    }
}

impl fmt::Display for OperatorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Phase of the palpation protocol (§5.1.2 names insertion, palpation and retraction).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Moving towards the surface (or resting between cycles).
    Approach,
    /// In contact, pressing slowly to the target force.
    Insertion,
    /// Palpation strokes: the phase the thesis's metrics cover.
    Palpation,
    /// Withdrawing to the start position.
    Retraction,
    /// Finished; the stylus stays at the start position.
    Done,
}

impl Phase {
    /// Its name as serde writes it: `approach`, `insertion`, `palpation`, `retraction`,
    /// `done` (the recordings' `phase` and the CSVs' `phase` column).
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Approach => "approach",
            Phase::Insertion => "insertion",
            Phase::Palpation => "palpation",
            Phase::Retraction => "retraction",
            Phase::Done => "done",
        }
    }

    /// The phase of a [`Phase::name`].
    pub fn from_name(name: &str) -> Option<Phase> {
        [
            Phase::Approach,
            Phase::Insertion,
            Phase::Palpation,
            Phase::Retraction,
            Phase::Done,
        ]
        .into_iter()
        .find(|p| p.name() == name)
    }
}

/// The stylus motion an operator produces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandOutput {
    /// Stylus position in mm.
    pub x_mm: f64,
    /// Stylus velocity in mm/s.
    pub xdot_mm_s: f64,
    /// Where the operator means the stylus to be, mm (equals `x_mm` for `sine`).
    pub x_intent_mm: f64,
}

/// Everything an operator may be configured with; each kind reads its own part.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorParams {
    /// Hand + stylus impedance (palpation).
    pub hand: HandParams,
    /// The protocol (palpation).
    pub palpation: PalpationParams,
    /// The trajectory (sine).
    pub sine: SineParams,
}

/// An operator of any kind.
#[derive(Debug, Clone)]
pub enum Operator {
    /// Closed-loop palpation (strokes, or a still hand for [`OperatorKind::Hold`]).
    Palpation(Box<PalpationOperator>),
    /// Open-loop eq. 4.11.
    Sine(SineOperator),
}

impl Operator {
    /// An operator of `kind`, its randomness seeded from `seed` (the sine kind uses none).
    pub fn new(kind: OperatorKind, seed: u64, params: OperatorParams) -> Result<Self, ConfigError> {
        match kind {
            OperatorKind::Palpation => Ok(Operator::Palpation(Box::new(PalpationOperator::new(
                seed,
                params.hand,
                params.palpation,
            )?))),
            OperatorKind::Hold => Ok(Operator::Palpation(Box::new(PalpationOperator::holding(
                seed,
                params.hand,
                params.palpation,
            )?))),
            OperatorKind::Sine => {
                params.sine.validate()?;
                Ok(Operator::Sine(SineOperator {
                    params: params.sine,
                }))
            }
        }
    }

    /// The kind.
    pub fn kind(&self) -> OperatorKind {
        match self {
            Operator::Palpation(op) if op.holds() => OperatorKind::Hold,
            Operator::Palpation(_) => OperatorKind::Palpation,
            Operator::Sine(_) => OperatorKind::Sine,
        }
    }

    /// Advance to `t_s` (s) over `dt_s` (s) with the felt force `felt_force_n` (N) held.
    pub fn step(&mut self, t_s: f64, dt_s: f64, felt_force_n: f64) -> HandOutput {
        match self {
            Operator::Palpation(op) => op.step(t_s, dt_s, felt_force_n),
            Operator::Sine(op) => op.at(t_s),
        }
    }

    /// The protocol phase. The open-loop sine counts as palpation throughout (it is the
    /// excitation the thesis's metrics cover); the hold's still phase counts as palpation.
    pub fn phase(&self) -> Phase {
        match self {
            Operator::Palpation(op) => op.phase(),
            Operator::Sine(_) => Phase::Palpation,
        }
    }

    /// Palpation strokes completed (0 for the sine).
    pub fn strokes_done(&self) -> usize {
        match self {
            Operator::Palpation(op) => op.strokes_done(),
            Operator::Sine(_) => 0,
        }
    }
}

#[cfg(test)]
mod tests;
