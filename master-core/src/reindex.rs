//! The first contact's re-index: the position offset between master and slave, as a clutch
//! makes it, and how fast it may close.
//!
//! Under a delay D the first model reaches the master a round trip after the tool touched, with
//! the stylus already some way inside (≈ 2D times the insertion speed). Rendering the model on
//! its estimated surface would store the energy of that whole depth under the hand at once — a
//! push the hand never paid for. Instead the master renders the model's surface *at the
//! stylus* (nothing stored: no tank payment, no cut) and shifts the position commands by the
//! difference — the offset o = rendered surface − estimated surface — so the slave is put at
//! the same tissue depth the hand feels: the master at x commands x − o, and the force felt at x
//! is the model's at the slave's depth x − o − surface. The offset then closes (the rendered
//! surface migrates to the estimated one) only as far as that costs nothing or is paid:
//! - freely while the stylus is above where the surface moves (nothing is stored there);
//! - otherwise only while the stylus moves inward, with the force at the stylus at most
//!   `force_max_n`, at most `speed_mm_s`, adding at most `power_mw`, and no more than the energy
//!   tank's `budget_mj` can pay — in telesurgery terms, the closing is felt as a slightly
//!   stiffer push during an insertion, never as a push back on a still hand.
//!
//! A surface moving *deeper* lowers the energy under the stylus: it migrates at the ordinary
//! `migration_mm_s`. (The independent simulation of issue 14 found 1.5 N, 1.5 mm/s and 1 mW.)

use teleop_control::tank::{ModelTarget, SpringShape, VirtualSpring};

/// The slowest inward motion that closes the offset under the stylus, mm/s: a still hand's
/// velocity estimate dithers around 0 by the encoder's counts, and must not creep the surface.
pub const MIN_INWARD_MM_S: f64 = 0.5;

/// Bisections of [`reindexed_surface_mm`]: 2⁻⁴⁰ of the depth.
const BISECTIONS: u32 = 40;

/// Where a model that arrives with no model rendered is put, mm: on its own surface
/// (`target.surface_mm`) if the energy it would store under the stylus at `x_mm` (and half a
/// count of `resolution_mm` deeper) is within `budget_mj`, else as shallow as the budget pays —
/// at most at the stylus, where it stores nothing. So a tank that holds the energy (a model
/// re-rendered after the energy was refunded) renders the model as estimated, and a first
/// contact under a delay (a tank of a few µJ, the stylus millimetres inside) sits at the stylus.
pub fn reindexed_surface_mm(
    target: ModelTarget,
    shape: SpringShape,
    x_mm: f64,
    resolution_mm: f64,
    budget_mj: f64,
) -> f64 {
    let x_far = x_mm + 0.5 * resolution_mm.max(0.0);
    let stored = |surface_mm: f64| {
        VirtualSpring {
            model: ModelTarget {
                surface_mm,
                ..target
            },
            cut_mm: surface_mm,
            shape,
        }
        .energy_mj(x_far)
    };
    let (mut shallow, mut deep) = (target.surface_mm, x_mm.max(target.surface_mm));
    if stored(shallow) <= budget_mj {
        return shallow;
    }
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (shallow + deep);
        if stored(mid) <= budget_mj {
            deep = mid;
        } else {
            shallow = mid;
        }
    }
    deep
}

/// Bounds on closing the offset under a pressed stylus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetBleed {
    /// The rendered surface's migration where it costs nothing, mm/s.
    pub migration_mm_s: f64,
    /// Largest closing speed under the stylus, mm/s.
    pub speed_mm_s: f64,
    /// Closes only while the spring's force at the stylus is at most this, N.
    pub force_max_n: f64,
    /// Largest power the closing adds, mW.
    pub power_mw: f64,
}

/// How far the rendered surface may move this tick of `dt_s` towards `estimated_mm`, mm, for
/// the rendered spring `spring`, the stylus at `x_mm` moving at `xdot_mm_s` (positive inward),
/// with `budget_mj` of the tank's level free to pay.
pub fn surface_step_mm(
    spring: &VirtualSpring,
    estimated_mm: f64,
    x_mm: f64,
    xdot_mm_s: f64,
    budget_mj: f64,
    bleed: &OffsetBleed,
    dt_s: f64,
) -> f64 {
    let rendered_mm = spring.model.surface_mm;
    if spring.model.gain.is_nan() || spring.model.gain <= 0.0 {
        // Nothing felt (faded out: a latch, a silent slave): the offset the hand knows holds.
        return 0.0;
    }
    let free_mm = bleed.migration_mm_s * dt_s;
    if estimated_mm >= rendered_mm || x_mm <= estimated_mm {
        // Deeper, or rising while the stylus stays above the whole move: nothing is added.
        return free_mm;
    }
    // Rising towards the stylus: free down to the stylus, paid beyond it.
    let above_mm = rendered_mm - x_mm.max(estimated_mm);
    if above_mm > 0.0 {
        return above_mm.min(free_mm);
    }
    if xdot_mm_s.is_nan() || xdot_mm_s < MIN_INWARD_MM_S {
        return 0.0;
    }
    let force_n = spring.force_n(x_mm);
    if force_n.is_nan() || force_n > bleed.force_max_n {
        return 0.0;
    }
    // No faster than the stylus itself moves in.
    let step = bleed.speed_mm_s.min(xdot_mm_s) * dt_s;
    if force_n <= 0.0 {
        return step;
    }
    // ΔU ≈ F · step (mJ = N · mm): within the power bound and what the tank can pay.
    let paid = (bleed.power_mw * dt_s).min(budget_mj.max(0.0));
    step.min(paid / force_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_control::model::Params;

    const BLEED: OffsetBleed = OffsetBleed {
        migration_mm_s: 2.0,
        speed_mm_s: 1.5,
        force_max_n: 1.5,
        power_mw: 1.0,
    };

    fn spring(surface_mm: f64) -> VirtualSpring {
        VirtualSpring {
            model: ModelTarget {
                params: Params::kv(0.5, 0.0),
                surface_mm,
                gain: 1.0,
            },
            cut_mm: surface_mm,
            shape: SpringShape::default(),
        }
    }

    #[test]
    fn a_first_model_sits_as_deep_as_the_budget_pays_and_at_most_at_the_stylus() {
        let target = spring(0.0).model;
        let shape = SpringShape::default();
        // 0.5 N/mm, the stylus 6 mm in: 9 mJ to render on its surface.
        assert_eq!(reindexed_surface_mm(target, shape, 6.0, 0.0, 10.0), 0.0);
        assert!((reindexed_surface_mm(target, shape, 6.0, 0.0, 0.0) - 6.0).abs() < 1e-9);
        // 1 mJ pays about 2 mm (½ · 0.5 · 2² = 1, a little more with the 0.5-mm ramp below
        // the surface), all of it.
        let s = reindexed_surface_mm(target, shape, 6.0, 0.0, 1.0);
        assert!((3.9..4.0).contains(&s), "{s}");
        let u = spring(s).energy_mj(6.0);
        assert!((0.999_999..=1.0).contains(&u), "{u}");
        // The stylus above the surface: the surface.
        assert_eq!(reindexed_surface_mm(target, shape, -3.0, 0.055, 0.0), 0.0);
    }

    #[test]
    fn closes_freely_above_the_stylus_and_only_inward_and_paid_below_it() {
        let dt = 0.001;
        let s = spring(10.0);
        // Estimated deeper than rendered: free.
        assert_eq!(surface_step_mm(&s, 12.0, 11.0, 0.0, 0.0, &BLEED, dt), 0.002);
        // The stylus above the rendered surface: free (the whole migration step), and above
        // the estimated one too.
        assert_eq!(surface_step_mm(&s, 4.0, 8.0, 0.0, 0.0, &BLEED, dt), 0.002);
        assert_eq!(surface_step_mm(&s, 4.0, 3.0, 0.0, 0.0, &BLEED, dt), 0.002);
        // 1 µm above it: only down to the stylus.
        let step = surface_step_mm(&s, 4.0, 9.999, 0.0, 0.0, &BLEED, dt);
        assert!((step - 0.001).abs() < 1e-9, "{step}");
        // The stylus 2 mm below the rendered surface, moving out or still: the offset stays.
        assert_eq!(surface_step_mm(&s, 4.0, 12.0, 0.0, 1.0, &BLEED, dt), 0.0);
        assert_eq!(surface_step_mm(&s, 4.0, 12.0, -1.0, 1.0, &BLEED, dt), 0.0);
        // Moving in at 1 N (2 mm deep at 0.5 N/mm): 1 mW over 1 ms at 1 N is 1 µm.
        let step = surface_step_mm(&s, 4.0, 12.0, 1.0, 1.0, &BLEED, dt);
        assert!((step - 0.001).abs() < 1e-12, "{step}");
        // ... and no more than the tank can pay.
        let step = surface_step_mm(&s, 4.0, 12.0, 1.0, 0.0002, &BLEED, dt);
        assert!((step - 0.0002).abs() < 1e-12, "{step}");
        // Pressed above 1.5 N (4 mm deep): the offset stays.
        assert_eq!(surface_step_mm(&s, 4.0, 14.0, 1.0, 1.0, &BLEED, dt), 0.0);
        // At the surface itself (no force): the speed bound, and the stylus's own speed.
        assert!((surface_step_mm(&s, 4.0, 10.0, 2.0, 1.0, &BLEED, dt) - 0.0015).abs() < 1e-12);
        assert!((surface_step_mm(&s, 4.0, 10.0, 0.8, 1.0, &BLEED, dt) - 0.0008).abs() < 1e-12);
        // A still hand's dither: nothing.
        assert_eq!(surface_step_mm(&s, 4.0, 10.0, 0.3, 1.0, &BLEED, dt), 0.0);
        // Faded out: nothing either way.
        let mut faded = s;
        faded.model.gain = 0.0;
        assert_eq!(surface_step_mm(&faded, 4.0, 8.0, 2.0, 1.0, &BLEED, dt), 0.0);
        assert_eq!(
            surface_step_mm(&faded, 12.0, 8.0, 2.0, 1.0, &BLEED, dt),
            0.0
        );
    }
}
