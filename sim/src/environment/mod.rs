//! Contact environments along the tool axis: what the slave's tool touches.
//!
//! | kind | law | file |
//! |---|---|---|
//! | `kv` | Kelvin-Voigt K p + B ṗ (eq. 4.1) | [`kv_hc`] |
//! | `hc` | Hunt-Crossley K pⁿ + B pⁿ ṗ (eq. 4.2) | [`kv_hc`] |
//! | `foam` | HC with trapped air: stiffer first insertion, slow recovery (§5.1.2) | [`foam`] |
//! | `layered` | HC layers by depth, force continuous across boundaries | [`layered`] |
//! | `switch` | one environment swapped for another at a time (§6.2.1) | [`switch`] |
//!
//! Penetration is `p = x_tool − surface_mm` (mm, positive inside); the force is in N, positive
//! pushing the tool out, and never negative. Environments load from TOML
//! ([`Environment::from_toml_str`], schema in [`config`]) or by name ([`Environment::preset`],
//! [`presets`]).
//!
//! ```
//! use teleop_sim::environment::Environment;
//! let mut env = Environment::from_toml_str("kind = \"hc\"\nk = 0.08\nb = 1.5e-4\nn = 1.6\n").unwrap();
//! let f = env.force_n(0.0, 9.0, 0.0);
//! assert!((f - 0.08 * 9f64.powf(1.6)).abs() < 1e-12);
//! let err = Environment::from_toml_str("kind = \"hc\"\nk = 0.08\nb = 1.5e-4\nnn = 1.6\n").unwrap_err();
//! assert!(err.to_string().contains("nn"));
//! ```

pub mod config;
pub mod foam;
pub mod kv_hc;
pub mod layered;
pub mod presets;
pub mod switch;
pub mod transcendental;

use std::fmt;

use teleop_control::model::Params;

use crate::error::ConfigError;
pub use foam::{Foam, FoamParams};
pub use kv_hc::{Hc, Kv};
pub use layered::{Layer, Layered};
pub use switch::Switch;

/// A contact environment. Stateful kinds (`foam`, `switch` of a foam) need `&mut self` and
/// non-decreasing time.
#[derive(Debug, Clone, PartialEq)]
pub enum Environment {
    /// Kelvin-Voigt.
    Kv(Kv),
    /// Hunt-Crossley.
    Hc(Hc),
    /// Foam with an air-expulsion/restitution state.
    Foam(Foam),
    /// Hunt-Crossley layers by depth.
    Layered(Layered),
    /// Swap at a time.
    Switch(Switch),
}

/// What an environment looks like to a report at a given time and tool position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Description {
    /// The kind in force (`kv`, `hc`, `foam`, `layered`; a switch reports its active side).
    pub kind: &'static str,
    /// The equivalent model parameters: KV for `kv`; HC otherwise — for `foam` the air-expelled
    /// law that palpation sees (what an estimator should converge to), for `layered` the layer
    /// at the tool's depth.
    pub params: Params,
    /// Surface position in mm.
    pub surface_mm: f64,
}

impl Environment {
    /// A built-in environment by name: `foam`, `tissue`, `foam-to-tissue` (see [`presets`]).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        presets::by_name(name)
    }

    /// Parse and validate an environment from TOML text (schema: [`config`]).
    pub fn from_toml_str(s: &str) -> Result<Self, ConfigError> {
        config::from_toml_str(s)
    }

    /// Contact force in N (≥ 0) at time `t_s` (s), tool position `x_tool_mm` (mm) and tool
    /// velocity `xdot_mm_s` (mm/s). Non-finite inputs give 0.
    pub fn force_n(&mut self, t_s: f64, x_tool_mm: f64, xdot_mm_s: f64) -> f64 {
        if !(x_tool_mm.is_finite() && xdot_mm_s.is_finite()) {
            return 0.0;
        }
        let f = match self {
            Environment::Kv(e) => e.force_n(x_tool_mm, xdot_mm_s),
            Environment::Hc(e) => e.force_n(x_tool_mm, xdot_mm_s),
            Environment::Foam(e) => e.force_n(t_s, x_tool_mm, xdot_mm_s),
            Environment::Layered(e) => e.force_n(x_tool_mm, xdot_mm_s),
            Environment::Switch(e) => e.force_n(t_s, x_tool_mm, xdot_mm_s),
        };
        if f.is_finite() {
            f.max(0.0)
        } else {
            0.0
        }
    }

    /// Every transcendental function of the contact law exact at every call when `on` — the
    /// integration before the caches of [`transcendental`], kept as the baseline of the tests
    /// and the trial bench — or cached (the default, a few parts in 10¹⁵ from it).
    pub fn set_reference_physics(&mut self, on: bool) {
        match self {
            Environment::Kv(_) => {}
            Environment::Hc(e) => e.set_reference_physics(on),
            Environment::Foam(e) => e.set_reference_physics(on),
            Environment::Layered(e) => e.set_reference_physics(on),
            Environment::Switch(e) => {
                e.from.set_reference_physics(on);
                e.to.set_reference_physics(on);
            }
        }
    }

    /// The kind name as written in TOML.
    pub fn kind(&self) -> &'static str {
        match self {
            Environment::Kv(_) => "kv",
            Environment::Hc(_) => "hc",
            Environment::Foam(_) => "foam",
            Environment::Layered(_) => "layered",
            Environment::Switch(_) => "switch",
        }
    }

    /// Surface position in mm of the environment active at `t_s`.
    pub fn surface_mm(&self, t_s: f64) -> f64 {
        match self {
            Environment::Kv(e) => e.surface_mm,
            Environment::Hc(e) => e.surface_mm,
            Environment::Foam(e) => e.params.surface_mm,
            Environment::Layered(e) => e.surface_mm,
            Environment::Switch(e) => e.active(t_s).surface_mm(t_s),
        }
    }

    /// The equivalent model parameters at `t_s` with the tool at `x_tool_mm` (for reports and
    /// for comparing estimates with the truth).
    pub fn describe(&self, t_s: f64, x_tool_mm: f64) -> Description {
        match self {
            Environment::Kv(e) => Description {
                kind: "kv",
                params: Params::kv(e.k, e.b),
                surface_mm: e.surface_mm,
            },
            Environment::Hc(e) => Description {
                kind: "hc",
                params: Params::hc(e.k, e.b, e.n),
                surface_mm: e.surface_mm,
            },
            Environment::Foam(e) => Description {
                kind: "foam",
                params: Params::hc(e.params.k, e.params.b, e.params.n),
                surface_mm: e.params.surface_mm,
            },
            Environment::Layered(e) => {
                let l = e.layers()[e.layer_index(x_tool_mm - e.surface_mm)];
                Description {
                    kind: "layered",
                    params: Params::hc(l.k, l.b, l.n),
                    surface_mm: e.surface_mm,
                }
            }
            Environment::Switch(e) => e.active(t_s).describe(t_s, x_tool_mm),
        }
    }
}

impl fmt::Display for Environment {
    /// A one-line summary with every parameter and its unit.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Environment::Kv(e) => write!(
                f,
                "kv(K = {} N/mm, B = {} N·s/mm, surface {} mm)",
                e.k, e.b, e.surface_mm
            ),
            Environment::Hc(e) => write!(
                f,
                "hc(K = {} N/mm^n, B = {} N·s/mm^(n+1), n = {}, surface {} mm)",
                e.k, e.b, e.n, e.surface_mm
            ),
            Environment::Foam(e) => {
                let p = &e.params;
                write!(
                    f,
                    "foam(palpation K = {}, B = {}, n = {}; fresh K = {}, B = {}, n = {}; \
                     expel depth {} mm, tau {} s, travel {} mm; recovery tau {} s; surface {} mm)",
                    p.k,
                    p.b,
                    p.n,
                    p.k_air,
                    p.b_air,
                    p.n_air,
                    p.expel_depth_mm,
                    p.expel_tau_s,
                    p.expel_travel_mm,
                    p.recover_tau_s,
                    p.surface_mm
                )
            }
            Environment::Layered(e) => {
                write!(f, "layered(surface {} mm", e.surface_mm)?;
                for l in e.layers() {
                    write!(
                        f,
                        "; from {} mm: K = {}, B = {}, n = {}",
                        l.depth_mm, l.k, l.b, l.n
                    )?;
                }
                write!(f, ")")
            }
            Environment::Switch(e) => write!(f, "switch at {} s: {} -> {}", e.at_s, e.from, e.to),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_control::model::{hc_force, kv_force};

    #[test]
    fn kv_and_hc_match_teleop_control_and_never_go_negative() {
        let mut kv = Environment::Kv(Kv {
            k: 0.2,
            b: 0.01,
            surface_mm: 1.0,
        });
        let mut hc = Environment::Hc(Hc::new(0.08, 1.5e-4, 1.6, 1.0));
        let mut hc_exact = hc.clone();
        hc_exact.set_reference_physics(true);
        for i in 0..120 {
            let x = -1.0 + i as f64 * 0.1;
            for v in [-400.0, -20.0, 0.0, 15.0] {
                let fk = kv.force_n(0.0, x, v);
                let fh = hc.force_n(0.0, x, v);
                assert!(fk >= 0.0 && fh >= 0.0);
                assert_eq!(fk, kv_force(0.2, 0.01, x - 1.0, v).max(0.0));
                // The exact law, and the cached power within a few parts in 10¹⁵ of it.
                let want = hc_force(0.08, 1.5e-4, 1.6, x - 1.0, v).max(0.0);
                assert_eq!(hc_exact.force_n(0.0, x, v), want);
                assert!((fh - want).abs() <= 1e-14 * want, "{x} {v}: {fh} vs {want}");
            }
        }
        assert_eq!(kv.force_n(0.0, 0.5, 10.0), 0.0);
        assert_eq!(hc.force_n(0.0, f64::NAN, 0.0), 0.0);
    }

    proptest::proptest! {
        /// Every kind, every input: the force is finite and never negative.
        #[test]
        fn force_is_never_negative(
            steps in proptest::collection::vec((-5.0f64..25.0, -500.0f64..500.0, 0.0f64..0.5), 1..60),
        ) {
            let layered = "kind = \"layered\"\n[[layers]]\ndepth_mm = 0.0\nk = 0.3\nb = 3e-4\nn = 1.2\n\
                           [[layers]]\ndepth_mm = 2.0\nk = 0.1\nb = 1e-3\nn = 1.5\n";
            let mut envs = [
                Environment::Kv(Kv { k: 0.2, b: 0.01, surface_mm: 0.0 }),
                Environment::Hc(Hc::new(0.08, 1.5e-4, 1.6, 0.0)),
                Environment::preset("foam").unwrap(),
                Environment::preset("foam-to-tissue").unwrap(),
                Environment::from_toml_str(layered).unwrap(),
            ];
            for env in envs.iter_mut() {
                let mut t = 25.0;
                for &(x, v, dt) in &steps {
                    t += dt;
                    let f = env.force_n(t, x, v);
                    proptest::prop_assert!(f.is_finite() && f >= 0.0, "{} at x {} v {}: {}", env, x, v, f);
                }
            }
        }
    }

    #[test]
    fn describe_reports_equivalent_params() {
        let d = Environment::preset("foam").unwrap().describe(0.0, 5.0);
        assert_eq!(d.kind, "foam");
        assert_eq!((d.params.k, d.params.b, d.params.n), (0.08, 1.5e-4, 1.6));
        let s = Environment::preset("foam-to-tissue").unwrap().to_string();
        assert!(s.starts_with("switch at 30 s: foam("), "{s}");
    }
}
