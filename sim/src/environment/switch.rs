//! An environment swapped for another at a given time: chapter 6's foam → simulated tissue
//! experiment (§6.2.1), where the foam was replaced by the tissue sample midway through a run.

use super::Environment;

/// `from` before `at_s`, `to` from `at_s` on (t ≥ at_s). Each keeps its own surface and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    /// Swap time in s.
    pub at_s: f64,
    /// The environment before the swap.
    pub from: Box<Environment>,
    /// The environment after the swap.
    pub to: Box<Environment>,
}

impl Switch {
    /// The environment active at `t_s`.
    pub fn active(&self, t_s: f64) -> &Environment {
        if t_s < self.at_s {
            &self.from
        } else {
            &self.to
        }
    }

    /// Contact force in N (≥ 0) of the environment active at `t_s`.
    pub fn force_n(&mut self, t_s: f64, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        if t_s < self.at_s {
            self.from.force_n(t_s, x_tool_mm, xdot_mm_s)
        } else {
            self.to.force_n(t_s, x_tool_mm, xdot_mm_s)
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::environment::Environment;

    #[test]
    fn swaps_at_at_s() {
        let mut env = Environment::from_toml_str(
            r#"
            kind = "switch"
            at_s = 2.5
            [from]
            kind = "kv"
            k = 0.1
            b = 0.0
            [to]
            kind = "hc"
            k = 0.2
            b = 0.0
            n = 1.5
            surface_mm = 1.0
            "#,
        )
        .unwrap();
        assert!((env.force_n(0.0, 4.0, 0.0) - 0.4).abs() < 1e-12);
        assert!((env.force_n(2.4999, 4.0, 0.0) - 0.4).abs() < 1e-12);
        let after = 0.2 * 3.0f64.powf(1.5);
        assert!((env.force_n(2.5, 4.0, 0.0) - after).abs() < 1e-12);
        assert!((env.force_n(10.0, 4.0, 0.0) - after).abs() < 1e-12);
        assert_eq!(env.surface_mm(0.0), 0.0);
        assert_eq!(env.surface_mm(3.0), 1.0);
        assert_eq!(env.describe(1.0, 4.0).kind, "kv");
        assert_eq!(env.describe(3.0, 4.0).kind, "hc");
    }

    #[test]
    fn foam_to_tissue_preset_swaps_at_30_s() {
        let mut env = Environment::preset("foam-to-tissue").unwrap();
        let mut tissue = Environment::preset("tissue").unwrap();
        let before = env.force_n(29.9, 5.0, 0.0);
        let after = env.force_n(30.0, 5.0, 0.0);
        assert!(after != before);
        assert_eq!(after, tissue.force_n(30.0, 5.0, 0.0));
    }
}
