//! The energy tank at the master port: passivity that never touches the force sample.
//!
//! After the two-layer approach of Franken, Stramigioli, Misra, Secchi and Macchelli,
//! "Bilateral telemanipulation with time delays: a two-layer approach combining passivity and
//! transparency" (IEEE Transactions on Robotics 27(4), 2011): the transparency layer — the
//! virtual environment the master renders from the slave's estimate — may do only what an
//! energy tank can pay for.
//!
//! **Why the environment must be paid for.** A force that depends on the stylus position alone
//! and never pulls is passive: whatever the hand does, it gets back at most what it put in. The
//! rendered environment breaks this only when it *changes* under a pressed stylus — a model that
//! arrives after the stylus is already inside, a stiffer estimate, a surface that moves, a fade
//! or blend weight that rises — because each such change raises the energy stored under the
//! stylus, U(x) = ∫ F_elastic dx, by energy the hand never put in.
//!
//! **The spring that is rendered** ([`VirtualSpring`]) is the estimated model (K, B, n on its
//! surface, scaled by a gain, saturated at the device's limit) *cut* at a depth c at or below
//! the surface: above the cut nothing is felt, below it the model's force is reached over a
//! ramp of stiffness at most `ramp_n_mm` (2 N/mm: twice the Phantom Omni's rated z stiffness,
//! 1.02 N/mm in the thesis's Table 3.4, which halved the palpation error the shallow ramp left
//! at 1–2 s of delay, docs/BENCHMARKS.md) and followed exactly beyond. A cut at the surface is the model
//! itself; a cut at the stylus stores nothing. So every change of the estimate is taken at once
//! — the force at a deeply pressed stylus is the model's — and the cut is placed as shallow as
//! the tank can pay for: between the two, the energy a change would add is removed from the
//! shallow layer of the environment, which the hand reaches only when it lifts.
//!
//! **The tank** T (mJ) books, every tick:
//! - *income*: the work of the force held over the last step, F·Δx, less what the spring's
//!   stored energy changed along it, ΔU — what the rendering dissipated beyond the spring: its
//!   damping, the clip at zero, the slew limit, `auto`'s wave share, less what the sampled
//!   spring's late switch at each encoder count cost ([`EnergyTank::observe`], which also says
//!   why the books put the stylus on the last count edge it crossed and not on the reading);
//!   negative when the rendering was active on balance;
//! - *changes*: a new estimate, gain or cut that raises U under the stylus is paid from T, one
//!   that lowers it refunded — priced at the worse of the books' position and the far edge of
//!   the count the stylus reads, since the true stylus is in between. The cut rises (towards the
//!   surface) only as far as T less a reserve of T₀/2 can pay, so the small losses of the next
//!   ticks do not push it straight back down; it deepens only when T cannot hold it where it
//!   is; and when the stylus is above it, it follows the stylus up, paying nothing.
//!
//! So E = Σ F·Δx, the energy the port absorbed, is U + T − T₀ on the books at every step
//! ([`EnergyTank::port_energy_mj`]), and since U ≥ 0 and the layer keeps T ≥ 0, the port never
//! returns more than the initial level T₀ beyond what it absorbed — whatever the operator, the
//! delay or the estimate do — up to what the books cannot see, which they price on the safe
//! side. The force each tick is the rendered spring's (plus its damping); the tank changes only
//! which spring that is.

use crate::model::{Model, Params};

/// How the rendered spring is shaped: the device's force limit, and the ramp below a cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringShape {
    /// The device's force limit, N (the elastic force saturates here).
    pub f_max_n: f64,
    /// The steepest ramp from a cut to the model's force, N/mm.
    pub ramp_n_mm: f64,
    /// The shortest ramp, mm.
    pub ramp_min_mm: f64,
}

impl Default for SpringShape {
    /// The Phantom Omni: 3.3 N (Table 3.4), a ramp of at most 2 N/mm (twice its rated z
    /// stiffness) over at least 0.5 mm (nine encoder counts).
    fn default() -> Self {
        SpringShape {
            f_max_n: 3.3,
            ramp_n_mm: 2.0,
            ramp_min_mm: 0.5,
        }
    }
}

/// What the estimate asks the master to render: a contact model on a surface, with a gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelTarget {
    /// The contact model (K, B, n).
    pub params: Params,
    /// Where the virtual tissue begins, mm (penetration p = x − surface).
    pub surface_mm: f64,
    /// The force scale (the fade, and in `auto` the HC blend weight), 0–1.
    pub gain: f64,
}

/// The virtual environment's elastic part as rendered: the model, cut at `cut_mm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualSpring {
    /// The model, surface and gain rendered.
    pub model: ModelTarget,
    /// Where the felt environment begins, mm (≥ the surface).
    pub cut_mm: f64,
    /// The shape.
    pub shape: SpringShape,
}

/// ∫ₐᵇ pⁿ dp for 0 ≤ a ≤ b.
fn int_pow(a: f64, b: f64, n: f64) -> f64 {
    (b.powf(n + 1.0) - a.powf(n + 1.0)) / (n + 1.0)
}

impl VirtualSpring {
    /// The model's exponent: n for Hunt-Crossley, 1 for Kelvin-Voigt.
    fn exponent(&self) -> f64 {
        match self.model.params.model {
            Model::Kv => 1.0,
            Model::Hc => self.model.params.n,
        }
    }

    /// gain · K, 0 unless a positive finite.
    fn stiffness(&self) -> f64 {
        let k = self.model.gain * self.model.params.k;
        if k.is_finite() && k > 0.0 {
            k
        } else {
            0.0
        }
    }

    /// The cut's depth below the surface, mm (≥ 0).
    fn cut_depth(&self) -> f64 {
        (self.cut_mm - self.model.surface_mm).max(0.0)
    }

    /// The saturated model force at penetration `p` ≥ 0, N.
    fn capped(&self, p: f64) -> f64 {
        (self.stiffness() * p.powf(self.exponent())).min(self.shape.f_max_n)
    }

    /// The ramp's length, mm: the model's force at the cut over the ramp stiffness, at least
    /// `ramp_min_mm`.
    fn ramp_mm(&self) -> f64 {
        let f_cut = self.capped(self.cut_depth());
        (f_cut / self.shape.ramp_n_mm).max(self.shape.ramp_min_mm)
    }

    /// The ramp weight at the stylus `x_mm`: 0 above the cut, rising linearly to 1 a ramp's
    /// length below it.
    pub fn weight(&self, x_mm: f64) -> f64 {
        ((x_mm - self.cut_mm.max(self.model.surface_mm)) / self.ramp_mm()).clamp(0.0, 1.0)
    }

    /// The elastic force at the stylus `x_mm`, N: min(gain · K pⁿ, f_max) times the ramp
    /// weight (0 above the cut).
    pub fn force_n(&self, x_mm: f64) -> f64 {
        let p = x_mm - self.model.surface_mm;
        if !(p > 0.0 && self.stiffness() > 0.0 && self.exponent() > 0.0) {
            return 0.0;
        }
        self.capped(p) * self.weight(x_mm)
    }

    /// The slope of the elastic force at `x_mm`, N/mm, the one inwards at a kink (0 above the
    /// cut and where saturated beyond the ramp).
    pub fn slope_n_mm(&self, x_mm: f64) -> f64 {
        let p = x_mm - self.model.surface_mm;
        let (k, n) = (self.stiffness(), self.exponent());
        let w = self.weight(x_mm);
        // At the cut itself, the slope a step inwards meets (the ramp's).
        if !(p > 0.0 && k > 0.0 && n > 0.0 && x_mm >= self.cut_mm) {
            return 0.0;
        }
        let m = k * p.powf(n);
        let dm = if m < self.shape.f_max_n {
            k * n * p.powf(n - 1.0)
        } else {
            0.0
        };
        let dw = if w < 1.0 { 1.0 / self.ramp_mm() } else { 0.0 };
        m.min(self.shape.f_max_n) * dw + dm * w
    }

    /// The energy stored under the stylus at `x_mm`, mJ: ∫ from the cut to `x_mm` of
    /// [`VirtualSpring::force_n`], in closed form.
    pub fn energy_mj(&self, x_mm: f64) -> f64 {
        let (k, n) = (self.stiffness(), self.exponent());
        let d = self.cut_depth();
        let big_p = x_mm - self.model.surface_mm;
        if !(big_p > d && k > 0.0 && n > 0.0 && big_p.is_finite()) {
            return 0.0;
        }
        let f_max = self.shape.f_max_n;
        let l = self.ramp_mm();
        let p_cap = (f_max / k).powf(1.0 / n);
        // ∫ₐᵇ min(k pⁿ, f_max) dp and ∫ₐᵇ min(k pⁿ, f_max) (p − d)/l dp, a ≤ b.
        let plain = |a: f64, b: f64| -> f64 {
            let s = a.min(p_cap);
            let e = b.min(p_cap);
            let mut u = 0.0;
            if e > s {
                u += k * int_pow(s, e, n);
            }
            if b > a.max(p_cap) {
                u += f_max * (b - a.max(p_cap));
            }
            u
        };
        let ramped = |a: f64, b: f64| -> f64 {
            let s = a.min(p_cap);
            let e = b.min(p_cap);
            let mut u = 0.0;
            if e > s {
                u += k * (int_pow(s, e, n + 1.0) - d * int_pow(s, e, n)) / l;
            }
            let s2 = a.max(p_cap);
            if b > s2 {
                u += f_max * ((b - d).powi(2) - (s2 - d).powi(2)) / (2.0 * l);
            }
            u
        };
        let ramp_end = d + l;
        let u = ramped(d, big_p.min(ramp_end))
            + if big_p > ramp_end {
                plain(ramp_end, big_p)
            } else {
                0.0
            };
        u.max(0.0)
    }
}

/// The tank's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TankConfig {
    /// The initial level T₀, mJ: the port never returns more than this beyond what it absorbed.
    pub initial_mj: f64,
    /// The shape of the springs rendered.
    pub shape: SpringShape,
    /// The position encoder's count, mm (the Phantom Omni's 0.055): the spring's energy is
    /// known only at the counts, so the tank keeps back what half a count of the force at the
    /// stylus could hide, and credits the zero-order-hold correction for steps of up to two
    /// counts ([`EnergyTank::observe`]).
    pub resolution_mm: f64,
}

impl Default for TankConfig {
    /// 0.03 mJ, the Phantom Omni's spring shape and count.
    fn default() -> Self {
        TankConfig {
            initial_mj: 0.03,
            shape: SpringShape::default(),
            resolution_mm: 0.055,
        }
    }
}

/// What the tank has booked since it started, mJ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TankBooks {
    /// Σ income (negative when the rendering was active on balance).
    pub income_mj: f64,
    /// Σ what changes cost.
    pub paid_mj: f64,
    /// Σ what changes gave back.
    pub refunded_mj: f64,
    /// Ticks on which the cut had to stay below the surface for want of energy.
    pub deferred_ticks: u64,
    /// The lowest level the tank reached, mJ.
    pub min_level_mj: f64,
}

/// The energy tank and the spring it lets the master render.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyTank {
    initial_mj: f64,
    level_mj: f64,
    shape: SpringShape,
    resolution_mm: f64,
    spring: Option<VirtualSpring>,
    /// The last reading and the stylus position estimated within its count, mm.
    position: Option<(f64, f64)>,
    /// Ticks since the count last changed.
    ticks_in_count: u32,
    /// The force applied since the last tick, N, and where the stylus was estimated then.
    held: Option<(f64, f64)>,
    books: TankBooks,
}

/// Whether a step of `step_mm` is one or more whole counts of `r` > 0 (to 0.1 % of a count),
/// as a quantised reading moves.
fn whole_counts(step_mm: f64, r: f64) -> bool {
    let counts = step_mm.abs() / r;
    counts >= 0.999 && (counts - counts.round()).abs() < 1e-3
}

/// Bisection steps for the cut (2⁻²⁴ of the interval: below a nanometre).
const BISECTIONS: u32 = 24;

impl EnergyTank {
    /// A tank for `cfg` (a negative or non-finite level or count counts as 0).
    pub fn new(cfg: TankConfig) -> Self {
        let non_negative = |v: f64| if v.is_finite() { v.max(0.0) } else { 0.0 };
        let initial_mj = non_negative(cfg.initial_mj);
        EnergyTank {
            initial_mj,
            level_mj: initial_mj,
            shape: cfg.shape,
            resolution_mm: non_negative(cfg.resolution_mm),
            spring: None,
            position: None,
            ticks_in_count: 0,
            held: None,
            books: TankBooks {
                min_level_mj: initial_mj,
                ..TankBooks::default()
            },
        }
    }

    /// Where the books put the stylus, mm. A quantised reading moves in whole counts r, so
    /// books kept on the readings would charge every count ½ F′·r² whichever way the stylus
    /// goes (F′ the spring's slope) — a stylus stroking slowly would drain the tank. The
    /// stylus is known exactly only when the count changes: it is then on the edge between
    /// the two counts. So the books put it on the last edge it crossed, and a count crossed
    /// is booked as the whole count traversed under the force held at its end — which is
    /// what the true stylus did, but for the part of the tick after the crossing, when the
    /// force was still the old count's: that is booked too, as |ΔF_spring| times a tick's
    /// motion — the smaller of |`dx_smooth`| and a count over the ticks since the last
    /// crossing (a stylus hovering on an edge moves far less than the velocity estimate's
    /// one-count steps say). Returns the estimate and what the late switch cost, mJ.
    fn track(&mut self, reading_mm: f64, dx_smooth_mm: f64) -> (f64, f64) {
        let r = self.resolution_mm;
        let (x_hat, crossed) = match self.position {
            Some((last, x_hat)) if last == reading_mm => (x_hat, false),
            // A step that is not a whole number of counts (smaller than one, or a fast stylus
            // read finely): the reading is finer than `resolution_mm` says, and is the stylus.
            Some((last, _)) if r <= 0.0 || !whole_counts(reading_mm - last, r) => {
                (reading_mm, false)
            }
            Some((last, _)) => (reading_mm - (reading_mm - last).signum() * 0.5 * r, true),
            None => (reading_mm, false),
        };
        self.ticks_in_count = self.ticks_in_count.saturating_add(1);
        let late = match (self.position, self.spring) {
            (Some((last, _)), Some(s)) if crossed && dx_smooth_mm.is_finite() => {
                let step = dx_smooth_mm.abs().min(r / f64::from(self.ticks_in_count));
                (s.force_n(reading_mm) - s.force_n(last)).abs() * step
            }
            _ => 0.0,
        };
        if crossed {
            self.ticks_in_count = 0;
        }
        self.position = Some((reading_mm, x_hat));
        (x_hat, late)
    }

    /// The stylus now reads `x_mm`, having moved about `dx_smooth_mm` over the tick by a smooth
    /// measure (the device's velocity × the tick): books the step's income, the work of the
    /// force held over it less the change of the spring's energy along it, F·Δx − ΔU, on the
    /// position the books put the stylus at (the last count edge crossed), less what the
    /// force's late switch at a crossing cost. A non-finite reading books nothing and forgets
    /// the step.
    pub fn observe(&mut self, x_mm: f64, dx_smooth_mm: f64) {
        if !x_mm.is_finite() {
            self.held = None;
            self.position = None;
            return;
        }
        let (x, late) = self.track(x_mm, dx_smooth_mm);
        let Some((f_held, x_prev)) = self.held else {
            return;
        };
        let du = self
            .spring
            .map_or(0.0, |s| s.energy_mj(x) - s.energy_mj(x_prev));
        let income = f_held * (x - x_prev) - du - late;
        if income.is_finite() {
            self.level_mj += income;
            self.books.income_mj += income;
            self.note_level();
        }
    }

    /// The last reading, mm (NaN before one).
    fn reading_mm(&self) -> f64 {
        self.position.map_or(f64::NAN, |p| p.0)
    }

    /// Where the books put the stylus, mm (see [`EnergyTank::observe`]).
    pub fn position_mm(&self) -> Option<f64> {
        self.position.map(|p| p.1)
    }

    /// Renders `target` from now on, with the stylus at the last reading (the surface moving by at most `max_surface_step_mm` from where it is rendered; the first
    /// model, or one of another kind, on its own surface at once): the estimate and the gain
    /// are taken as they are, and the cut is put as shallow as the tank can pay for — at the
    /// surface if it can pay for everything — and at most at the stylus, where the spring
    /// stores nothing. What the new spring stores under the stylus beyond the old one is
    /// paid, what it stores less is refunded; the level never pays for more than it holds
    /// less what half a count of the new force could hide, and a level below that is refunded
    /// from the spring as far as it holds energy. No target removes the spring. Returns the
    /// spring rendered from now on.
    pub fn update(
        &mut self,
        target: Option<ModelTarget>,
        max_surface_step_mm: f64,
    ) -> Option<VirtualSpring> {
        // Changes are priced where the books put the stylus, so that E = U + T − T₀ holds on
        // the books exactly.
        let x_mm = self.position_mm().unwrap_or(f64::NAN);
        let Some(target) = target
            .filter(|t| t.params.is_finite() && t.surface_mm.is_finite() && t.gain.is_finite())
        else {
            if let Some(old) = self.spring.take() {
                let du = Self::change_cost(
                    self.resolution_mm,
                    Some(&old),
                    None,
                    x_mm,
                    self.reading_mm(),
                );
                self.book_change(du);
            }
            return None;
        };
        if !x_mm.is_finite() {
            return self.spring;
        }
        let target = ModelTarget {
            gain: target.gain.clamp(0.0, 1.0),
            ..target
        };
        let old = self.spring;
        let surface_mm = match old {
            Some(s) if s.model.params.model == target.params.model => {
                let step = max_surface_step_mm.max(0.0);
                let from = s.model.surface_mm;
                from + (target.surface_mm - from).clamp(-step, step)
            }
            // The first model, or another kind: no surface to migrate from.
            _ => target.surface_mm,
        };
        let model = ModelTarget {
            surface_mm,
            ..target
        };
        let at = |cut_mm: f64| VirtualSpring {
            model,
            cut_mm: cut_mm.max(surface_mm),
            shape: self.shape,
        };
        let old_same = old.filter(|s| s.model.params.model == target.params.model);
        let level = self.level_mj;
        let reserve = 0.5 * self.initial_mj;
        let (resolution_mm, reading_mm) = (self.resolution_mm, self.reading_mm());
        let price = |cut_mm: f64| {
            Self::change_cost(
                resolution_mm,
                old.as_ref(),
                Some(&at(cut_mm)),
                x_mm,
                reading_mm,
            )
        };
        let lowest = x_mm.max(surface_mm);
        // Where the cut was (a fresh spring: at the stylus; the stylus above it: at the stylus).
        let was = old_same
            .map_or(lowest, |s| s.cut_mm)
            .clamp(surface_mm, lowest);
        // The shallowest cut in [from, to] priced within `budget`; `to` if none is: the price
        // falls as the cut deepens.
        let shallowest = |from: f64, to: f64, budget: f64| -> f64 {
            if price(from) <= budget {
                return from;
            }
            let (mut shallow, mut deep) = (from, to);
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (shallow + deep);
                if price(mid) <= budget {
                    deep = mid;
                } else {
                    shallow = mid;
                }
            }
            deep
        };
        let cut = if price(surface_mm) <= level - reserve {
            surface_mm
        } else if price(was) <= level {
            // Rise as far as the level less a reserve pays, so that the small losses of the
            // next ticks do not push the cut straight back down.
            if price(was) <= level - reserve {
                shallowest(surface_mm, was, level - reserve)
            } else {
                was
            }
        } else {
            // The level cannot hold the spring where it is: deepen the cut until it can.
            shallowest(was, lowest, level)
        };
        if cut > surface_mm {
            self.books.deferred_ticks += 1;
        }
        let next = at(cut);
        self.book_change(price(cut));
        self.spring = Some(next);
        self.spring
    }

    /// The force `force_n` (N) is applied from now until the next [`EnergyTank::observe`].
    pub fn hold(&mut self, force_n: f64) {
        self.held = match self.position_mm() {
            Some(x) if force_n.is_finite() => Some((force_n, x)),
            _ => None,
        };
    }

    /// What replacing the spring `old` by `new` adds under the stylus, mJ: the more of what
    /// it adds at the books' position `x_mm` (an edge of the count `reading_mm`, see
    /// [`EnergyTank::observe`]) and at the count's far edge, since the true stylus is somewhere
    /// between — so a change is never booked cheaper than it may be.
    fn change_cost(
        resolution_mm: f64,
        old: Option<&VirtualSpring>,
        new: Option<&VirtualSpring>,
        x_mm: f64,
        reading_mm: f64,
    ) -> f64 {
        let du = |x: f64| new.map_or(0.0, |s| s.energy_mj(x)) - old.map_or(0.0, |s| s.energy_mj(x));
        let far = if reading_mm == x_mm {
            x_mm + 0.5 * resolution_mm
        } else {
            x_mm + (reading_mm - x_mm).signum() * resolution_mm
        };
        du(x_mm).max(du(far))
    }

    fn book_change(&mut self, du: f64) {
        if !du.is_finite() {
            return;
        }
        self.level_mj -= du;
        if du > 0.0 {
            self.books.paid_mj += du;
        } else {
            self.books.refunded_mj -= du;
        }
        self.note_level();
    }

    fn note_level(&mut self) {
        self.books.min_level_mj = self.books.min_level_mj.min(self.level_mj);
    }

    /// The spring rendered now, if any.
    pub fn spring(&self) -> Option<VirtualSpring> {
        self.spring
    }

    /// The tank's level T, mJ.
    pub fn level_mj(&self) -> f64 {
        self.level_mj
    }

    /// The initial level T₀, mJ.
    pub fn initial_mj(&self) -> f64 {
        self.initial_mj
    }

    /// What the tank has booked.
    pub fn books(&self) -> TankBooks {
        self.books
    }

    /// The port energy the books imply now, E = U + T − T₀ (mJ), U at the estimated stylus.
    pub fn port_energy_mj(&self) -> f64 {
        let u = match (self.spring, self.position_mm()) {
            (Some(s), Some(x)) => s.energy_mj(x),
            _ => 0.0,
        };
        u + self.level_mj - self.initial_mj
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spring(params: Params, surface_mm: f64, cut_mm: f64, gain: f64) -> VirtualSpring {
        VirtualSpring {
            model: ModelTarget {
                params,
                surface_mm,
                gain,
            },
            cut_mm,
            shape: SpringShape::default(),
        }
    }

    /// ∫ force over [from, x] by the midpoint rule on `n` panels.
    fn quadrature(s: &VirtualSpring, from: f64, x: f64, n: usize) -> f64 {
        let h = (x - from) / n as f64;
        (0..n)
            .map(|i| s.force_n(from + (i as f64 + 0.5) * h) * h)
            .sum()
    }

    #[test]
    fn the_stored_energy_is_the_integral_of_the_force() {
        let cases = [
            spring(Params::hc(0.08, 1.5e-4, 1.6), 0.0, 0.0, 1.0),
            spring(Params::hc(0.08, 1.5e-4, 1.6), 0.5, 3.0, 1.0),
            spring(Params::hc(0.3, 0.0, 2.4), -1.0, 1.5, 0.7),
            spring(Params::hc(0.2, 0.0, 0.8), 0.0, 0.2, 1.0),
            spring(Params::kv(0.35, 0.001), 0.16, 0.16, 1.0),
            spring(Params::kv(0.35, 0.001), 0.16, 4.0, 0.4),
            spring(Params::kv(2.0, 0.0), 0.0, 1.0, 1.0),
        ];
        for s in cases {
            for x in [-1.0, 0.31, 1.01, 2.03, 3.21, 4.07, 6.01, 9.03, 15.01] {
                let exact = s.energy_mj(x);
                let numeric = quadrature(&s, s.model.surface_mm.min(x), x, 200_000);
                assert!(
                    (exact - numeric).abs() < 1e-6 * (1.0 + numeric),
                    "{s:?} at {x}: {exact} vs {numeric}"
                );
                // The slope is the force's derivative.
                let h = 1e-6;
                let fd = (s.force_n(x + h) - s.force_n(x - h)) / (2.0 * h);
                if (s.force_n(x + h) - s.force_n(x - h)).abs() > 0.0 && fd.is_finite() {
                    assert!(
                        (s.slope_n_mm(x) - fd).abs() < 1e-4 * (1.0 + fd.abs()),
                        "{s:?} at {x}: slope {} vs {fd}",
                        s.slope_n_mm(x)
                    );
                }
            }
        }
    }

    fn tank(initial_mj: f64, resolution_mm: f64) -> EnergyTank {
        EnergyTank::new(TankConfig {
            initial_mj,
            shape: SpringShape::default(),
            resolution_mm,
        })
    }

    fn hc(k: f64, surface_mm: f64) -> ModelTarget {
        ModelTarget {
            params: Params::hc(k, 0.0, 1.5),
            surface_mm,
            gain: 1.0,
        }
    }

    #[test]
    fn a_model_that_arrives_with_the_stylus_inside_stores_nothing_under_it() {
        let mut t = tank(0.0, 0.0);
        t.observe(4.0, 0.0);
        let s = t.update(Some(hc(0.2, 0.0)), 0.002).unwrap();
        assert_eq!(s.cut_mm, 4.0, "cut at the stylus");
        assert_eq!((s.force_n(4.0), s.energy_mj(4.0)), (0.0, 0.0));
        // Deeper, the model's force is reached over the ramp and followed exactly beyond it.
        let l = s.ramp_mm();
        assert!((s.force_n(4.0 + 0.5 * l) - 0.5 * 0.2 * (4.0 + 0.5 * l).powf(1.5)).abs() < 1e-12);
        assert_eq!(
            s.force_n(4.0 + l + 1.0),
            (0.2 * (5.0 + l).powf(1.5)).min(3.3)
        );
        assert_eq!(t.level_mj(), 0.0);
    }

    #[test]
    fn a_stiffer_estimate_is_paid_in_full_when_the_tank_can_and_cut_in_when_it_cannot() {
        // A spring the hand pressed 6 mm into (the tank paid nothing: it started outside).
        for (level, full) in [(10.0, true), (0.0, false)] {
            let mut t = tank(level, 0.0);
            t.observe(-1.0, 0.0);
            t.update(Some(hc(0.1, 0.0)), 0.002);
            for i in 0..=700 {
                let x = -1.0 + 0.01 * i as f64;
                let f = t.spring().unwrap().force_n(x);
                t.hold(f);
                t.observe(x + 0.01, 0.01);
                t.update(Some(hc(0.1, 0.0)), 0.002);
            }
            let x = 6.0;
            let e_before = t.port_energy_mj();
            let s = t.update(Some(hc(0.2, 0.0)), 0.002).unwrap();
            // The force at the stylus is the new model's either way; the books balance.
            assert!(
                (s.force_n(x) - 0.2 * x.powf(1.5)).abs() < 1e-9,
                "{}",
                s.force_n(x)
            );
            assert!((t.port_energy_mj() - e_before).abs() < 1e-9);
            if full {
                assert_eq!(s.cut_mm, 0.0);
                assert!(t.level_mj() < level - 1.0, "paid {}", level - t.level_mj());
            } else {
                assert!(
                    s.cut_mm > 0.5 && t.level_mj().abs() < 1e-6,
                    "{s:?} {}",
                    t.level_mj()
                );
                assert!(t.books().deferred_ticks > 0);
            }
        }
    }

    #[test]
    fn the_cut_follows_a_lifted_stylus_up_for_free_and_damping_fills_the_tank() {
        let mut t = tank(0.0, 0.0);
        t.observe(4.0, 0.0);
        t.update(Some(hc(0.2, 0.0)), 0.002);
        // Lifted to 2 mm (above the cut): the cut rises to it, nothing paid.
        t.hold(0.0);
        t.observe(2.0, -2.0);
        let s = t.update(Some(hc(0.2, 0.0)), 0.002).unwrap();
        assert_eq!((s.cut_mm, t.level_mj()), (2.0, 0.0));
        // Pressing 0.1 mm in against a force 1 N above the spring's: ≈ 0.1 mJ of income.
        let f = s.force_n(2.0);
        t.hold(f + 1.0);
        t.observe(2.1, 0.1);
        let expected = (f + 1.0) * 0.1 - s.energy_mj(2.1);
        assert!((t.level_mj() - expected).abs() < 1e-12);
        assert!((t.books().income_mj - expected).abs() < 1e-12 && expected > 0.0);
    }

    #[test]
    fn slow_strokes_over_a_quantised_encoder_do_not_drain_the_books() {
        // A stylus stroking ±1 mm at 1.25 Hz across a fixed spring, read in 0.055-mm counts:
        // the encoder's own books lose ½ F′ r² per count crossed; these only what the force's
        // late switch costs — the zero-order hold's true ½ F′ (ẋΔt)² a tick, which the master
        // renders damping against — booked at twice its mean.
        let r = 0.055;
        let mut t = tank(0.0, r);
        t.observe(-1.0, 0.0);
        t.update(Some(hc(0.3, -1.0)), 0.0);
        let (mut enc, mut last_q, mut last_f) = (0.0, f64::NAN, 0.0);
        for i in 0..20_000 {
            let x = 2.0 + (i as f64 * 2.0 * std::f64::consts::PI * 1.25e-3).sin();
            let v = 2.0
                * std::f64::consts::PI
                * 1.25
                * (i as f64 * 2.0 * std::f64::consts::PI * 1.25e-3).cos();
            let q = r * (x / r).round();
            t.observe(q, v * 1e-3);
            let s = t.update(Some(hc(0.3, -1.0)), 0.0).unwrap();
            let f = s.force_n(q);
            if last_q.is_finite() {
                enc += last_f * (q - last_q) - (s.energy_mj(q) - s.energy_mj(last_q));
            }
            (last_q, last_f) = (q, f);
            t.hold(f);
        }
        let books = t.books().income_mj;
        println!("encoder books {enc} mJ, tank books {books} mJ");
        assert!(enc < -0.3, "the encoder's books lose {enc} mJ");
        assert!(books > 0.25 * enc && books < 0.0, "{books} vs {enc}");
    }

    #[test]
    fn a_fine_reading_that_moves_more_than_a_count_is_the_stylus_not_a_count_edge() {
        let r = 0.055;
        let mut t = tank(0.0, r);
        t.observe(1.0, 0.0);
        // A fast stylus read finely: 0.0589 mm in a tick is no whole number of counts.
        t.observe(1.0589, 0.0589);
        assert_eq!(t.position_mm(), Some(1.0589));
        // A quantised reading two counts on: the stylus is on the edge it last crossed.
        t.observe(1.0589 + 2.0 * r, 2.0 * r);
        let x = t.position_mm().unwrap();
        assert!((x - (1.0589 + 1.5 * r)).abs() < 1e-12, "{x}");
    }
}
