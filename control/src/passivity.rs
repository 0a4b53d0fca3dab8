//! An energy-budgeted passivity controller at a one-port (time-domain passivity, TDPA-style).
//!
//! The observer accumulates the energy the port has absorbed, E = Σ F_{k−1} (x_k − x_{k−1})
//! (N·mm = mJ), from the force actually applied over each step and the displacement that
//! followed. While E ≥ 0 the force passes untouched. Once the port has returned more than it
//! absorbed (E < 0) — energy that appeared from delay, changing parameters or a migrating
//! surface — the force is scaled by clamp(1 + E/E_ref, 0, 1) on every step that would return
//! energy (F and the expected displacement of opposite sign): the returned power falls
//! continuously to zero as E approaches −E_ref, so E stays above −E_ref (plus one step's work,
//! as every TDPA acts one step late). The scale drops at once but recovers only at
//! `recovery_per_step`, so that a hand moving back and forth at the floor does not see the
//! force snap between full and reduced at every reversal (a relay that would sustain the
//! oscillation). Steps that absorb energy restore E. A bang-bang limit (F = −E/Δx) chatters at E = 0, and each chatter leaks energy
//! through the one-step lag and a real device's position quantisation; this one does not.
//!
//! Energy the caller knows it puts into the virtual environment can be charged with
//! [`PassivityController::spend`].

/// The passivity observer and controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassivityController {
    /// The energy deficit at which returned power reaches zero, mJ.
    pub e_ref_mj: f64,
    /// How much the scale may recover per step (0.005: 0.2 s to full at 1 kHz).
    pub recovery_per_step: f64,
    scale: f64,
    energy_mj: f64,
    last: Option<(f64, f64)>,
    active: u64,
}

impl Default for PassivityController {
    fn default() -> Self {
        PassivityController::new(0.5)
    }
}

impl PassivityController {
    /// A controller that lets E dip to −`e_ref_mj` (mJ) at most.
    pub fn new(e_ref_mj: f64) -> Self {
        PassivityController {
            e_ref_mj,
            recovery_per_step: 0.005,
            scale: 1.0,
            energy_mj: 0.0,
            last: None,
            active: 0,
        }
    }

    /// Observes the port position `x_mm` now (after the force chosen last step acted) and
    /// returns `force_n`, scaled down if it would return energy the budget does not hold.
    /// `dx_expected_mm` is the displacement expected over the next step (ẋ·dt from a smooth
    /// velocity estimate: a quantised position difference is often 0).
    #[inline]
    pub fn step(&mut self, x_mm: f64, force_n: f64, dx_expected_mm: f64) -> f64 {
        if let Some((x_prev, f_prev)) = self.last {
            self.energy_mj += f_prev * (x_mm - x_prev);
        }
        let allowed = if force_n * dx_expected_mm < 0.0 {
            (1.0 + self.energy_mj / self.e_ref_mj).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.scale = allowed.min(self.scale + self.recovery_per_step);
        let f = force_n * self.scale;
        if self.scale < 1.0 {
            self.active += 1;
        }
        self.last = Some((x_mm, f));
        f
    }

    /// Records the force actually applied this step when a later stage (a slew limiter)
    /// changed what [`PassivityController::step`] returned; the observer integrates this one.
    pub fn applied(&mut self, force_n: f64) {
        if let Some((_, f)) = self.last.as_mut() {
            *f = force_n;
        }
    }

    /// Takes `mj` from the budget (energy the controller puts into the virtual environment).
    pub fn spend(&mut self, mj: f64) {
        if mj.is_finite() && mj > 0.0 {
            self.energy_mj -= mj;
        }
    }

    /// Energy absorbed so far net of what was spent, mJ.
    pub fn energy_mj(&self) -> f64 {
        self.energy_mj
    }

    /// Steps on which the controller reduced the force.
    pub fn active_steps(&self) -> u64 {
        self.active
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives the port along `xs` with the force law `f(x)`; returns (true E min, true E end).
    fn drive(pc: &mut PassivityController, xs: &[f64], f: impl Fn(f64) -> f64) -> (f64, f64) {
        let mut e: f64 = 0.0;
        let mut e_min: f64 = 0.0;
        let mut applied = pc.step(xs[0], f(xs[0]), 0.0);
        for w in xs.windows(2) {
            e += applied * (w[1] - w[0]);
            e_min = e_min.min(e);
            applied = pc.step(w[1], f(w[1]), w[1] - w[0]);
        }
        (e_min, e)
    }

    #[test]
    fn a_spring_that_appeared_inside_cannot_push_the_hand_out() {
        // The hand sits at 5 mm when a 0.3 N/mm spring appears (surface at 0): 3.75 mJ that
        // the hand never put in. Retracting, the controller gives back at most E_ref of it.
        let mut pc = PassivityController::default();
        let xs: Vec<f64> = (0..=500).map(|i| 5.0 - 0.01 * i as f64).collect();
        let (e_min, _) = drive(&mut pc, &xs, |x| 0.3 * x.max(0.0));
        assert!(
            e_min > -(0.5 + 0.015 + 1e-9),
            "E min = {e_min}: E_ref plus one step"
        );
        assert!(pc.active_steps() > 400);
    }

    #[test]
    fn a_passive_spring_is_left_alone() {
        // In 5 mm and out again: what went in comes out. A sampled (zero-order-hold) spring is
        // slightly active — it returns Σ k x_{k−1} |Δx| > k x²/2 — a deficit far below E_ref,
        // so the controller trims only the very last steps, if any.
        let mut pc = PassivityController::default();
        let xs: Vec<f64> = (0..=1000)
            .map(|i| {
                if i <= 500 {
                    0.01 * i as f64
                } else {
                    0.01 * (1000 - i) as f64
                }
            })
            .collect();
        let (e_min, e_end) = drive(&mut pc, &xs, |x| 0.3 * x);
        assert!(pc.active_steps() < 50, "{}", pc.active_steps());
        assert!(e_min > -0.02 && e_end > -0.02, "{e_min} {e_end}");
    }

    #[test]
    fn an_oscillating_hand_cannot_pump_energy_out() {
        // A spring that appeared inside, and a hand that jiggles around 5 mm for a long time:
        // the returned energy stays bounded, whatever the number of cycles.
        let mut pc = PassivityController::default();
        let xs: Vec<f64> = (0..20_000)
            .map(|i| 5.0 + 0.2 * (i as f64 * 0.2).sin())
            .collect();
        let (e_min, _) = drive(&mut pc, &xs, |x| 0.3 * x);
        assert!(e_min > -0.6, "E min = {e_min}");
        let before = pc.energy_mj();
        pc.spend(1.0);
        assert!((pc.energy_mj() - (before - 1.0)).abs() < 1e-12);
    }
}
