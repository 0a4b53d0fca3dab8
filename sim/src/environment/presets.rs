//! Built-in environments, chosen to resemble the thesis's materials.
//!
//! The thesis plots its estimated parameters (Figs. 4.7, 4.9, 6.14, 6.21) but prints no values,
//! so the numbers below are working values that reproduce the behaviour the text does state:
//!
//! - **`foam`** (the polyurethane foam of chapters 4–6). Palpation (air-expelled) law
//!   Hunt-Crossley K = 0.08 N/mm^n, B = 1.5e-4 N·s/mm^(n+1), n = 1.6: 2.9 N at 9.4 mm, so the
//!   chapter 5 protocol ("pressed … until an environment force of approximately 2.9 N", §5.1.1)
//!   works at a 6–10 mm depth and palpation peaks land in the 2.3–3.4 N of Tables 5.2–5.5.
//!   The damping is small beside the stiffness (B ṗ/K ≈ 0.02 at 10 mm/s), as the thesis's
//!   unfiltered estimates (B_HC ≈ 9e-6 … 1e-4, §4.3.2) suggest. Fresh foam (first insertion):
//!   K = 0.4, n = 1.1 — stiffer and more linear (§5.1.2) — blended by the air state with
//!   p_e = 8 mm, τ_e = 20 s, d_e = 40 mm, τ_r = 20 s (see [`super::foam`]): a ~1 mm/s insertion
//!   reaches 2.9 N near 7 mm, and palpation then softens the foam by about a third within ten
//!   seconds, like the "drops off sharply" of Fig. 5.2.
//! - **`tissue`** (the TSC-10 simulated tissue of §6.2.1): Hunt-Crossley K = 0.2 N/mm^n,
//!   B = 2.5e-4 N·s/mm^(n+1), n = 1.3 — stiffer and less non-linear than the foam (Fig. 6.9
//!   contrasts the two profiles). K = 0.2 rather than 0.15 keeps the tissue stiffer than the
//!   palpated foam over the whole working range (with 0.15 the two laws cross at 8 mm); 2.9 N is
//!   reached at 7.8 mm.
//! - **`foam-to-tissue`**: `foam`, swapped for `tissue` at 30 s (§6.2.1; the thesis's runs
//!   swapped at 24–45 s).

use super::{Environment, Foam, FoamParams, Hc, Switch};
use crate::error::ConfigError;

/// The preset names.
pub const PRESETS: &[&str] = &["foam", "tissue", "foam-to-tissue"];

/// Swap time of `foam-to-tissue` in s.
pub const FOAM_TO_TISSUE_AT_S: f64 = 30.0;

/// The `foam` preset's parameters.
pub fn foam_params() -> FoamParams {
    FoamParams {
        k: 0.08,
        b: 1.5e-4,
        n: 1.6,
        k_air: 0.4,
        b_air: 1.5e-4,
        n_air: 1.1,
        expel_depth_mm: 8.0,
        expel_tau_s: 20.0,
        expel_travel_mm: 40.0,
        recover_tau_s: 20.0,
        surface_mm: 0.0,
    }
}

/// The `tissue` preset.
pub fn tissue() -> Hc {
    Hc::new(0.2, 2.5e-4, 1.3, 0.0)
}

/// A preset by name.
pub fn by_name(name: &str) -> Result<Environment, ConfigError> {
    match name {
        "foam" => Ok(Environment::Foam(Foam::new(foam_params()))),
        "tissue" => Ok(Environment::Hc(tissue())),
        "foam-to-tissue" => Ok(Environment::Switch(Switch {
            at_s: FOAM_TO_TISSUE_AT_S,
            from: Box::new(by_name("foam")?),
            to: Box::new(by_name("tissue")?),
        })),
        other => Err(ConfigError::Unknown {
            field: "preset".to_string(),
            value: other.to_string(),
            expected: PRESETS.join(", "),
        }),
    }
}

/// `env` with its surface (every side of a switch) moved to `surface_mm`.
pub(crate) fn with_surface(env: Environment, surface_mm: f64) -> Environment {
    match env {
        Environment::Kv(mut e) => {
            e.surface_mm = surface_mm;
            Environment::Kv(e)
        }
        Environment::Hc(mut e) => {
            e.surface_mm = surface_mm;
            Environment::Hc(e)
        }
        Environment::Foam(e) => Environment::Foam(Foam::new(FoamParams {
            surface_mm,
            ..e.params
        })),
        Environment::Layered(mut e) => {
            e.surface_mm = surface_mm;
            Environment::Layered(e)
        }
        Environment::Switch(s) => Environment::Switch(Switch {
            at_s: s.at_s,
            from: Box::new(with_surface(*s.from, surface_mm)),
            to: Box::new(with_surface(*s.to, surface_mm)),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load_and_resemble_the_thesis() {
        for name in PRESETS {
            let env = Environment::preset(name).unwrap();
            assert!(!env.to_string().is_empty());
        }
        // Palpated foam: 2.9 N between 6 and 10 mm.
        let f = |k: f64, n: f64, x: f64| k * x.powf(n);
        assert!(f(0.08, 1.6, 6.0) < 2.9 && f(0.08, 1.6, 10.0) > 2.9);
        // Tissue stiffer than palpated foam from 0.5 to 15 mm, and reaches 2.9 N shallower.
        for i in 1..30 {
            let x = i as f64 * 0.5;
            assert!(f(0.2, 1.3, x) > f(0.08, 1.6, x), "{x}");
        }
        // Fresh foam stiffer than palpated foam.
        let mut fresh = Environment::preset("foam").unwrap();
        assert!(fresh.force_n(0.0, 6.0, 0.0) > 1.5 * f(0.08, 1.6, 6.0));
        assert!(Environment::preset("granite").is_err());
    }
}
