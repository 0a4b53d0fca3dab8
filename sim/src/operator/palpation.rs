//! A human operator following the chapter 5 palpation protocol (§5.1.1), in closed loop with the
//! force rendered on the stylus:
//!
//! > "the surgical slave … was gradually pressed perpendicularly into the foam until an
//! > environment force of approximately 2.9 N was observed. From there, the slave was oscillated
//! > up and down while in contact with the foam for several tens of seconds, until fully
//! > retracted from the material."
//!
//! The operator is an intention (`x_d`, `ẋ_d`) driving the hand impedance of [`super::hand`],
//! plus rules a person would follow, acting on the *perceived* force (the felt force through a
//! first-order low-pass, τ = `perception_tau_s`):
//!
//! 1. **Approach**: move the intention forward at `approach_speed_mm_s` from `start_mm` until
//!    the perceived force exceeds `contact_force_n` (0.1 N, the thesis's contact threshold).
//! 2. **Insertion**: keep pressing at a slow intended speed drawn per cycle from
//!    `insertion_speed_mm_s` until the perceived force reaches `target_force_n` (2.9 N) (or
//!    `max_insertion_s` passes; the intention never goes beyond `start_mm + max_travel_mm`).
//! 3. **Palpation** for `palpation_s`: strokes that lift from the current depth and press back
//!    to it. Per stroke, seeded: a stylus amplitude from `amplitude_mm` (1–4 mm), a frequency
//!    from `frequency_hz` (0.5–2 Hz) and an aimed force `target ± press_jitter_n`. The intended
//!    motion is `x_d = base(τ) − A_i (1 − cos 2π f τ)/2` over one period. After each stroke the
//!    operator corrects the bottom of the next one by `depth_gain_mm_per_n` × (aim − peak
//!    perceived force), at most ±`max_depth_step_mm`, blended in smoothly over the next stroke;
//!    and scales the intended amplitude A_i so that the stylus's actual excursion matches the
//!    drawn amplitude (the hand spring and the contact share the motion). So the peaks stay near
//!    the target while the material softens (the thesis's trials peaked at 2.3–3.4 N).
//! 4. **Retraction**: after the last stroke, withdraw the intention to `start_mm` at
//!    `retraction_speed_mm_s`; done when the stylus is back (within 0.2 mm, below 2 mm/s).
//!
//! With `cycles` > 1 the whole protocol repeats after `rest_s` (the phase reads `Approach` while
//! resting), as in the foam → tissue runs of §6.2.1.
//!
//! **Holding** ([`PalpationOperator::holding`], the `hold` operator): the same approach and
//! insertion, then, instead of strokes, the intention moves smoothly over [`HOLD_MOVE_S`] to
//! the palpation centre — the middle of a stroke of the mean amplitude above the insertion depth
//! (x_d = base − A̅ · gain / 2, the intended amplitude's half) — and stays there for
//! `palpation_s`: the phase reads `Palpation` from the end of that move. Then retraction.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::hand::{Hand, HandParams};
use super::{HandOutput, Phase};
use crate::error::{finite, non_negative, positive, positive_range, ConfigError};

/// Parameters of the palpation protocol. Positions in the device frame, mm (surface near 0,
/// positive into the material).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PalpationParams {
    /// Start (and end) stylus position in mm (default −5, above the surface).
    pub start_mm: f64,
    /// Intended approach speed in mm/s (default 4).
    pub approach_speed_mm_s: f64,
    /// Perceived force that means "in contact", N (default 0.1).
    pub contact_force_n: f64,
    /// Range of the intended insertion speed in mm/s, drawn per cycle (default [1.5, 2.5]; the
    /// stylus itself moves at about half that as the force builds, ~1 mm/s, as in Fig. 5.3).
    pub insertion_speed_mm_s: [f64; 2],
    /// Force at which insertion stops and palpation aims, N (default 2.9, §5.1.1).
    pub target_force_n: f64,
    /// Palpation duration in s (default 30, "several tens of seconds").
    pub palpation_s: f64,
    /// Range of the stroke amplitude (stylus lift) in mm (default [1, 4]).
    pub amplitude_mm: [f64; 2],
    /// Range of the stroke frequency in Hz (default [0.5, 2]).
    pub frequency_hz: [f64; 2],
    /// Half-width of the per-stroke variation of the aimed force, N (default 0.15).
    pub press_jitter_n: f64,
    /// Depth correction per newton of peak-force error, mm/N of intention (default 1.5).
    pub depth_gain_mm_per_n: f64,
    /// Largest depth correction per stroke, mm (default 1.5).
    pub max_depth_step_mm: f64,
    /// Intended retraction speed in mm/s (default 6).
    pub retraction_speed_mm_s: f64,
    /// Perception time constant in s (default 0.05).
    pub perception_tau_s: f64,
    /// Longest insertion in s before the operator palpates anyway (default 60; a guard for a
    /// target the rendered force cannot reach).
    pub max_insertion_s: f64,
    /// Furthest the intention goes past `start_mm`, mm (default 60; a guard for a missing
    /// surface).
    pub max_travel_mm: f64,
    /// Number of approach–palpation–retraction cycles (default 1).
    pub cycles: u32,
    /// Rest between cycles in s (default 2).
    pub rest_s: f64,
}

impl Default for PalpationParams {
    fn default() -> Self {
        PalpationParams {
            start_mm: -5.0,
            approach_speed_mm_s: 4.0,
            contact_force_n: 0.1,
            insertion_speed_mm_s: [1.5, 2.5],
            target_force_n: 2.9,
            palpation_s: 30.0,
            amplitude_mm: [1.0, 4.0],
            frequency_hz: [0.5, 2.0],
            press_jitter_n: 0.15,
            depth_gain_mm_per_n: 1.5,
            max_depth_step_mm: 1.5,
            retraction_speed_mm_s: 6.0,
            perception_tau_s: 0.05,
            max_insertion_s: 60.0,
            max_travel_mm: 60.0,
            cycles: 1,
            rest_s: 2.0,
        }
    }
}

impl PalpationParams {
    /// Check every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("palpation.start_mm", self.start_mm)?;
        positive("palpation.approach_speed_mm_s", self.approach_speed_mm_s)?;
        positive("palpation.contact_force_n", self.contact_force_n)?;
        positive_range("palpation.insertion_speed_mm_s", self.insertion_speed_mm_s)?;
        positive("palpation.target_force_n", self.target_force_n)?;
        if self.target_force_n <= self.contact_force_n {
            return Err(ConfigError::invalid(
                "palpation.target_force_n",
                self.target_force_n,
                "a force above palpation.contact_force_n",
            ));
        }
        non_negative("palpation.palpation_s", self.palpation_s)?;
        positive_range("palpation.amplitude_mm", self.amplitude_mm)?;
        positive_range("palpation.frequency_hz", self.frequency_hz)?;
        non_negative("palpation.press_jitter_n", self.press_jitter_n)?;
        non_negative("palpation.depth_gain_mm_per_n", self.depth_gain_mm_per_n)?;
        non_negative("palpation.max_depth_step_mm", self.max_depth_step_mm)?;
        positive(
            "palpation.retraction_speed_mm_s",
            self.retraction_speed_mm_s,
        )?;
        positive("palpation.perception_tau_s", self.perception_tau_s)?;
        positive("palpation.max_insertion_s", self.max_insertion_s)?;
        positive("palpation.max_travel_mm", self.max_travel_mm)?;
        if self.cycles == 0 {
            return Err(ConfigError::Invalid {
                field: "palpation.cycles".into(),
                value: "0".into(),
                expected: "at least 1".into(),
            });
        }
        non_negative("palpation.rest_s", self.rest_s)
    }
}

/// One palpation stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stroke {
    t0_s: f64,
    period_s: f64,
    /// Drawn stylus amplitude (mm).
    amp_mm: f64,
    /// Intended amplitude (mm) = amp × amplitude gain.
    amp_intent_mm: f64,
    /// Intended bottom at the start and at the end of the stroke (mm).
    base0_mm: f64,
    base1_mm: f64,
    peak_n: f64,
    x_min_mm: f64,
    x_max_mm: f64,
}

/// How long the holding operator's intention takes to move from the insertion depth to the
/// palpation centre, s.
pub const HOLD_MOVE_S: f64 = 1.0;

/// The palpation operator (see the module doc).
#[derive(Debug, Clone)]
pub struct PalpationOperator {
    p: PalpationParams,
    /// Holds still at the palpation centre instead of stroking: (start s, from mm, to mm) of
    /// the move there once inserted.
    hold: Option<Option<(f64, f64, f64)>>,
    hand: Hand,
    rng: ChaCha8Rng,
    phase: Phase,
    cycle: u32,
    rest_until_s: f64,
    x_d_mm: f64,
    xdot_d_mm_s: f64,
    f_perc_n: f64,
    v_ins_mm_s: f64,
    insertion_start_s: f64,
    contact_xd_mm: f64,
    contact_x_mm: f64,
    amp_gain: f64,
    palp_end_s: f64,
    stroke: Option<Stroke>,
    strokes_done: usize,
    /// The time of the last step, s.
    t_s: f64,
}

impl PalpationOperator {
    /// An operator at rest at `start_mm`, about to approach. Randomness from `seed` (ChaCha8).
    pub fn new(seed: u64, hand: HandParams, p: PalpationParams) -> Result<Self, ConfigError> {
        hand.validate()?;
        p.validate()?;
        Ok(PalpationOperator {
            p,
            hold: None,
            hand: Hand::new(hand, p.start_mm),
            rng: ChaCha8Rng::seed_from_u64(seed),
            phase: Phase::Approach,
            cycle: 0,
            rest_until_s: f64::NEG_INFINITY,
            x_d_mm: p.start_mm,
            xdot_d_mm_s: 0.0,
            f_perc_n: 0.0,
            v_ins_mm_s: 0.0,
            insertion_start_s: 0.0,
            contact_xd_mm: p.start_mm,
            contact_x_mm: p.start_mm,
            amp_gain: 2.0,
            palp_end_s: f64::INFINITY,
            stroke: None,
            strokes_done: 0,
            t_s: 0.0,
        })
    }

    /// An operator that inserts like [`PalpationOperator::new`], then holds still at the
    /// palpation centre for `palpation_s` instead of stroking (see the module doc).
    pub fn holding(seed: u64, hand: HandParams, p: PalpationParams) -> Result<Self, ConfigError> {
        Ok(PalpationOperator {
            hold: Some(None),
            ..PalpationOperator::new(seed, hand, p)?
        })
    }

    /// Whether this operator holds still instead of stroking.
    pub fn holds(&self) -> bool {
        self.hold.is_some()
    }

    /// The current phase of the protocol (a holding operator's move to the centre reads
    /// `Insertion`).
    pub fn phase(&self) -> Phase {
        match (self.phase, self.hold) {
            (Phase::Palpation, Some(Some((t0, _, _)))) if self.t_s < t0 + HOLD_MOVE_S => {
                Phase::Insertion
            }
            (phase, _) => phase,
        }
    }

    /// Palpation strokes completed so far (all cycles).
    pub fn strokes_done(&self) -> usize {
        self.strokes_done
    }

    /// The perceived (low-passed felt) force in N.
    pub fn perceived_force_n(&self) -> f64 {
        self.f_perc_n
    }

    fn uniform(&mut self, r: [f64; 2]) -> f64 {
        if r[1] > r[0] {
            self.rng.random_range(r[0]..=r[1])
        } else {
            r[0]
        }
    }

    fn new_stroke(&mut self, t_s: f64, base0_mm: f64, base1_mm: f64) -> Stroke {
        let amp_mm = self.uniform(self.p.amplitude_mm);
        let f_hz = self.uniform(self.p.frequency_hz);
        Stroke {
            t0_s: t_s,
            period_s: 1.0 / f_hz,
            amp_mm,
            amp_intent_mm: amp_mm * self.amp_gain,
            base0_mm,
            base1_mm,
            peak_n: self.f_perc_n,
            x_min_mm: self.hand.x_mm,
            x_max_mm: self.hand.x_mm,
        }
    }

    /// The intention over a stroke at `tau_s` into it: (x_d, ẋ_d).
    fn stroke_intent(s: &Stroke, tau_s: f64) -> (f64, f64) {
        let w = 2.0 * PI / s.period_s;
        let blend = 0.5 * (1.0 - (0.5 * w * tau_s).cos());
        let blend_dot = 0.25 * w * (0.5 * w * tau_s).sin();
        let db = s.base1_mm - s.base0_mm;
        let x = s.base0_mm + db * blend - s.amp_intent_mm * 0.5 * (1.0 - (w * tau_s).cos());
        let v = db * blend_dot - s.amp_intent_mm * 0.5 * w * (w * tau_s).sin();
        (x, v)
    }

    /// End the stroke `s`: adapt amplitude gain and depth; return the next stroke's bottom.
    fn finish_stroke(&mut self, s: &Stroke, next_aim_n: f64) -> f64 {
        self.strokes_done += 1;
        let achieved = s.x_max_mm - s.x_min_mm;
        if achieved > 0.05 {
            let ratio = (s.amp_mm / achieved).sqrt().clamp(0.7, 1.4);
            self.amp_gain = (self.amp_gain * ratio).clamp(1.0, 6.0);
        }
        let m = self.p.max_depth_step_mm;
        let step = (self.p.depth_gain_mm_per_n * (next_aim_n - s.peak_n)).clamp(-m, m);
        s.base1_mm + step
    }

    /// Advance to `t_s` over `dt_s` with `felt_force_n` (N, the force the device renders,
    /// positive pushing the stylus back) held; returns the stylus motion.
    pub fn step(&mut self, t_s: f64, dt_s: f64, felt_force_n: f64) -> HandOutput {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        let felt = if felt_force_n.is_finite() {
            felt_force_n
        } else {
            0.0
        };
        self.f_perc_n += (felt - self.f_perc_n) * (1.0 - (-dt / self.p.perception_tau_s).exp());
        let p = self.p;
        self.t_s = t_s;
        match self.phase {
            Phase::Approach => {
                if t_s < self.rest_until_s {
                    self.xdot_d_mm_s = 0.0;
                } else {
                    self.xdot_d_mm_s = p.approach_speed_mm_s;
                    self.x_d_mm += p.approach_speed_mm_s * dt;
                    if self.f_perc_n > p.contact_force_n {
                        self.phase = Phase::Insertion;
                        self.contact_xd_mm = self.x_d_mm;
                        self.contact_x_mm = self.hand.x_mm;
                        self.v_ins_mm_s = self.uniform(p.insertion_speed_mm_s);
                        self.insertion_start_s = t_s;
                    }
                }
            }
            Phase::Insertion => {
                self.xdot_d_mm_s = self.v_ins_mm_s;
                self.x_d_mm += self.v_ins_mm_s * dt;
                if self.f_perc_n >= p.target_force_n
                    || t_s - self.insertion_start_s >= p.max_insertion_s
                {
                    self.phase = Phase::Palpation;
                    let moved = self.hand.x_mm - self.contact_x_mm;
                    self.amp_gain = if moved > 0.5 {
                        ((self.x_d_mm - self.contact_xd_mm) / moved).clamp(1.0, 6.0)
                    } else {
                        2.0
                    };
                    self.palp_end_s = t_s + p.palpation_s;
                    self.xdot_d_mm_s = 0.0;
                    if let Some(hold) = self.hold.as_mut() {
                        // The centre of a stroke of the mean amplitude, above the depth reached.
                        let mean_amp = 0.5 * (p.amplitude_mm[0] + p.amplitude_mm[1]);
                        let centre = self.x_d_mm - 0.5 * mean_amp * self.amp_gain;
                        *hold = Some((t_s, self.x_d_mm, centre));
                        self.palp_end_s += HOLD_MOVE_S;
                    } else {
                        let s = self.new_stroke(t_s, self.x_d_mm, self.x_d_mm);
                        self.stroke = Some(s);
                    }
                }
            }
            Phase::Palpation if self.hold.is_some() => {
                let (t0, from, to) = self
                    .hold
                    .flatten()
                    .expect("a holding operator's palpation has its move");
                let a = ((t_s - t0) / HOLD_MOVE_S).clamp(0.0, 1.0);
                let w = PI / HOLD_MOVE_S;
                self.x_d_mm = from + (to - from) * 0.5 * (1.0 - (PI * a).cos());
                self.xdot_d_mm_s = if a < 1.0 {
                    (to - from) * 0.5 * w * (PI * a).sin()
                } else {
                    0.0
                };
                if t_s >= self.palp_end_s {
                    self.phase = Phase::Retraction;
                    self.xdot_d_mm_s = 0.0;
                }
            }
            Phase::Palpation => {
                let mut s = self.stroke.expect("palpation has a stroke");
                if t_s - s.t0_s >= s.period_s {
                    let next_aim =
                        p.target_force_n + self.uniform([-p.press_jitter_n, p.press_jitter_n]);
                    let next_base = self.finish_stroke(&s, next_aim);
                    if t_s >= self.palp_end_s {
                        self.phase = Phase::Retraction;
                        self.stroke = None;
                        self.x_d_mm = s.base1_mm;
                    } else {
                        s = self.new_stroke(t_s, s.base1_mm, next_base);
                        self.stroke = Some(s);
                    }
                }
                if let Some(s) = self.stroke.as_mut() {
                    let (x, v) = Self::stroke_intent(s, t_s - s.t0_s);
                    self.x_d_mm = x;
                    self.xdot_d_mm_s = v;
                }
            }
            Phase::Retraction => {
                if self.x_d_mm > p.start_mm {
                    self.x_d_mm = (self.x_d_mm - p.retraction_speed_mm_s * dt).max(p.start_mm);
                    self.xdot_d_mm_s = -p.retraction_speed_mm_s;
                } else {
                    self.xdot_d_mm_s = 0.0;
                    if (self.hand.x_mm - p.start_mm).abs() < 0.2 && self.hand.xdot_mm_s.abs() < 2.0
                    {
                        self.cycle += 1;
                        if self.cycle < p.cycles {
                            self.phase = Phase::Approach;
                            self.rest_until_s = t_s + p.rest_s;
                        } else {
                            self.phase = Phase::Done;
                        }
                    }
                }
            }
            Phase::Done => {
                self.x_d_mm = p.start_mm;
                self.xdot_d_mm_s = 0.0;
            }
        }
        let x_far = p.start_mm + p.max_travel_mm;
        if self.x_d_mm >= x_far {
            self.x_d_mm = x_far;
            self.xdot_d_mm_s = self.xdot_d_mm_s.min(0.0);
        }
        self.hand.step(dt, self.x_d_mm, self.xdot_d_mm_s, felt);
        if let Some(s) = self.stroke.as_mut() {
            s.peak_n = s.peak_n.max(self.f_perc_n);
            s.x_min_mm = s.x_min_mm.min(self.hand.x_mm);
            s.x_max_mm = s.x_max_mm.max(self.hand.x_mm);
        }
        HandOutput {
            x_mm: self.hand.x_mm,
            xdot_mm_s: self.hand.xdot_mm_s,
            x_intent_mm: self.x_d_mm,
        }
    }
}
