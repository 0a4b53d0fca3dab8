//! The first-contact guard: until the master renders a model, the slave does not follow the
//! operator deep into the tissue.
//!
//! Under a long delay the operator feels nothing for a round trip after the tool touches: the
//! first model reaches the master D after the slave published it, and the first command that
//! says the master renders it reaches the slave D later still. Meanwhile an operator looking for
//! the force keeps inserting, and a slave that follows would press the tissue as far as the
//! hand went (8.4 N at 2 s each way, docs/BENCHMARKS.md). So in the modes whose feedback is a
//! model (kv, hc, auto), while the newest command says the master renders none
//! ([`teleop_wire::PositionCommand::model_version`] is `None`), the target goes at most
//! `guard_mm` past the detected surface — the bilateral consistency of model-mediated
//! telemanipulation (Mitra and Niemeyer, 2008: the slave executes only what is consistent with
//! the model the master renders). The master re-indexes its position offset when the model
//! arrives (`master-core`), so the surface it renders sits where the stylus is and the slave
//! follows from the surface on (docs/ARCHITECTURE.md#first-contact).

use teleop_wire::Mode;

/// The goal the slave may take towards the commanded `goal_mm` (positive into the tissue) from
/// its target `target_mm`: `goal_mm`, or with the guard on — a model mode, a surface detected
/// at `surface_mm`, a master that renders no model, `guard_mm` > 0 — at most `guard_mm` past
/// the surface, or where the target already is if that is deeper (the guard stops the tool
/// going deeper; it never pulls it out). Returns the goal and whether the guard held it back.
pub fn guarded_goal(
    goal_mm: f64,
    target_mm: f64,
    mode: Mode,
    surface_mm: Option<f64>,
    master_renders_model: bool,
    guard_mm: f64,
) -> (f64, bool) {
    let model_mode = matches!(mode, Mode::Kv | Mode::Hc | Mode::Auto);
    match surface_mm {
        Some(surface) if model_mode && !master_renders_model && guard_mm > 0.0 => {
            let limit = (surface + guard_mm).max(target_mm);
            if goal_mm > limit {
                (limit, true)
            } else {
                (goal_mm, false)
            }
        }
        _ => (goal_mm, false),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_the_goal_past_the_surface_until_the_master_renders_a_model() {
        let g = |goal, target, mode, renders, guard| {
            guarded_goal(goal, target, mode, Some(2.0), renders, guard)
        };
        assert_eq!(g(9.0, 2.5, Mode::Hc, false, 1.0), (3.0, true));
        assert_eq!(g(9.0, 2.5, Mode::Kv, false, 1.0), (3.0, true));
        assert_eq!(g(9.0, 2.5, Mode::Auto, false, 1.0), (3.0, true));
        // Already deeper (the master stopped rendering: a fade): held there, not pulled out.
        assert_eq!(g(9.0, 5.0, Mode::Hc, false, 1.0), (5.0, true));
        assert_eq!(g(4.0, 5.0, Mode::Hc, false, 1.0), (4.0, false));
        // Shallower than the limit, or lifting: the goal as it is.
        assert_eq!(g(2.5, 2.5, Mode::Hc, false, 1.0), (2.5, false));
        assert_eq!(g(-4.0, 2.5, Mode::Hc, false, 1.0), (-4.0, false));
        // The master renders a model: follow.
        assert_eq!(g(9.0, 2.5, Mode::Hc, true, 1.0), (9.0, false));
        // No surface yet, a mode without a model, the guard off.
        assert_eq!(
            guarded_goal(9.0, 2.5, Mode::Hc, None, false, 1.0),
            (9.0, false)
        );
        for mode in [Mode::Direct, Mode::Spring, Mode::Wave] {
            assert_eq!(g(9.0, 2.5, mode, false, 1.0), (9.0, false));
        }
        assert_eq!(g(9.0, 2.5, Mode::Hc, false, 0.0), (9.0, false));
    }
}
