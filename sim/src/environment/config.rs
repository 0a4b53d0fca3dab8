//! The environment's TOML schema, parsing and validation.
//!
//! Every table has a `kind`; unknown keys are rejected by name, and a key the kind does not use
//! is an error too. Units are in the key names or as documented here.
//!
//! ```toml
//! kind = "kv"            # Kelvin-Voigt (eq. 4.1)
//! k = 0.2                # N/mm, > 0
//! b = 0.005              # N·s/mm, >= 0
//! surface_mm = 0.0       # optional, default 0
//! ```
//! ```toml
//! kind = "hc"            # Hunt-Crossley (eq. 4.2)
//! k = 0.08               # N/mm^n, > 0
//! b = 1.5e-4             # N·s/mm^(n+1), >= 0
//! n = 1.6                # in [0.5, 3]
//! ```
//! ```toml
//! kind = "foam"          # foam.rs: k, b, n are the air-expelled (palpation) law
//! k = 0.08
//! b = 1.5e-4
//! n = 1.6
//! # optional, defaults = preset "foam":
//! k_air = 0.4            # fresh-foam law (first insertion)
//! b_air = 1.5e-4
//! n_air = 1.1
//! expel_depth_mm = 8.0   # > 0
//! expel_tau_s = 20.0     # > 0
//! expel_travel_mm = 40.0 # > 0
//! recover_tau_s = 20.0   # > 0
//! ```
//! ```toml
//! kind = "layered"       # layered.rs; depths strictly increasing, the first 0
//! [[layers]]
//! depth_mm = 0.0
//! k = 0.3
//! b = 3e-4
//! n = 1.2
//! [[layers]]
//! depth_mm = 2.0
//! k = 0.1
//! b = 1e-4
//! n = 1.5
//! ```
//! ```toml
//! kind = "switch"        # switch.rs; no surface of its own
//! at_s = 30.0            # >= 0
//! [from]
//! kind = "preset"        # any environment table, or a preset by name
//! name = "foam"
//! [to]
//! kind = "preset"
//! name = "tissue"
//! surface_mm = 0.5       # a preset's surface may be overridden
//! ```

use serde::Deserialize;

use super::{presets, Environment, Foam, FoamParams, Hc, Kv, Layer, Layered, Switch};
use crate::error::{finite, in_range, non_negative, positive, ConfigError};

/// The kinds a table may name.
pub const KINDS: &[&str] = &["kv", "hc", "foam", "layered", "switch", "preset"];

/// Range accepted for a Hunt-Crossley exponent n.
pub const N_RANGE: (f64, f64) = (0.5, 3.0);

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnv {
    kind: String,
    name: Option<String>,
    surface_mm: Option<f64>,
    k: Option<f64>,
    b: Option<f64>,
    n: Option<f64>,
    k_air: Option<f64>,
    b_air: Option<f64>,
    n_air: Option<f64>,
    expel_depth_mm: Option<f64>,
    expel_tau_s: Option<f64>,
    expel_travel_mm: Option<f64>,
    recover_tau_s: Option<f64>,
    layers: Option<Vec<RawLayer>>,
    at_s: Option<f64>,
    from: Option<Box<RawEnv>>,
    to: Option<Box<RawEnv>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLayer {
    depth_mm: f64,
    k: f64,
    b: f64,
    n: f64,
}

/// Parse and validate TOML text into an [`Environment`].
pub fn from_toml_str(s: &str) -> Result<Environment, ConfigError> {
    let raw: RawEnv = toml::from_str(s).map_err(|e| ConfigError::Toml(e.to_string()))?;
    build(&raw, "")
}

impl RawEnv {
    /// (key, present) for every optional key.
    fn present(&self) -> [(&'static str, bool); 16] {
        [
            ("name", self.name.is_some()),
            ("surface_mm", self.surface_mm.is_some()),
            ("k", self.k.is_some()),
            ("b", self.b.is_some()),
            ("n", self.n.is_some()),
            ("k_air", self.k_air.is_some()),
            ("b_air", self.b_air.is_some()),
            ("n_air", self.n_air.is_some()),
            ("expel_depth_mm", self.expel_depth_mm.is_some()),
            ("expel_tau_s", self.expel_tau_s.is_some()),
            ("expel_travel_mm", self.expel_travel_mm.is_some()),
            ("recover_tau_s", self.recover_tau_s.is_some()),
            ("layers", self.layers.is_some()),
            ("at_s", self.at_s.is_some()),
            ("from", self.from.is_some()),
            ("to", self.to.is_some()),
        ]
    }
}

fn only(raw: &RawEnv, path: &str, allowed: &[&str]) -> Result<(), ConfigError> {
    for (key, present) in raw.present() {
        if present && !allowed.contains(&key) {
            return Err(ConfigError::NotAllowed {
                field: format!("{path}{key}"),
                kind: raw.kind.clone(),
            });
        }
    }
    Ok(())
}

fn need(v: Option<f64>, path: &str, key: &str, kind: &str) -> Result<f64, ConfigError> {
    v.ok_or_else(|| ConfigError::Missing {
        field: format!("{path}{key}"),
        kind: kind.to_string(),
    })
}

fn surface(raw: &RawEnv, path: &str) -> Result<f64, ConfigError> {
    let s = raw.surface_mm.unwrap_or(0.0);
    finite(&format!("{path}surface_mm"), s)?;
    Ok(s)
}

/// Check K > 0, B >= 0, n in [`N_RANGE`].
fn check_kbn(path: &str, sfx: &str, k: f64, b: f64, n: Option<f64>) -> Result<(), ConfigError> {
    positive(&format!("{path}k{sfx}"), k)?;
    non_negative(&format!("{path}b{sfx}"), b)?;
    if let Some(n) = n {
        in_range(&format!("{path}n{sfx}"), n, N_RANGE.0, N_RANGE.1)?;
    }
    Ok(())
}

fn build(raw: &RawEnv, path: &str) -> Result<Environment, ConfigError> {
    let kind = raw.kind.as_str();
    match kind {
        "kv" => {
            only(raw, path, &["surface_mm", "k", "b"])?;
            let k = need(raw.k, path, "k", kind)?;
            let b = need(raw.b, path, "b", kind)?;
            check_kbn(path, "", k, b, None)?;
            Ok(Environment::Kv(Kv {
                k,
                b,
                surface_mm: surface(raw, path)?,
            }))
        }
        "hc" => {
            only(raw, path, &["surface_mm", "k", "b", "n"])?;
            let k = need(raw.k, path, "k", kind)?;
            let b = need(raw.b, path, "b", kind)?;
            let n = need(raw.n, path, "n", kind)?;
            check_kbn(path, "", k, b, Some(n))?;
            Ok(Environment::Hc(Hc::new(k, b, n, surface(raw, path)?)))
        }
        "foam" => {
            only(
                raw,
                path,
                &[
                    "surface_mm",
                    "k",
                    "b",
                    "n",
                    "k_air",
                    "b_air",
                    "n_air",
                    "expel_depth_mm",
                    "expel_tau_s",
                    "expel_travel_mm",
                    "recover_tau_s",
                ],
            )?;
            let d = presets::foam_params();
            let p = FoamParams {
                k: need(raw.k, path, "k", kind)?,
                b: need(raw.b, path, "b", kind)?,
                n: need(raw.n, path, "n", kind)?,
                k_air: raw.k_air.unwrap_or(d.k_air),
                b_air: raw.b_air.unwrap_or(d.b_air),
                n_air: raw.n_air.unwrap_or(d.n_air),
                expel_depth_mm: raw.expel_depth_mm.unwrap_or(d.expel_depth_mm),
                expel_tau_s: raw.expel_tau_s.unwrap_or(d.expel_tau_s),
                expel_travel_mm: raw.expel_travel_mm.unwrap_or(d.expel_travel_mm),
                recover_tau_s: raw.recover_tau_s.unwrap_or(d.recover_tau_s),
                surface_mm: surface(raw, path)?,
            };
            check_kbn(path, "", p.k, p.b, Some(p.n))?;
            check_kbn(path, "_air", p.k_air, p.b_air, Some(p.n_air))?;
            positive(&format!("{path}expel_depth_mm"), p.expel_depth_mm)?;
            positive(&format!("{path}expel_tau_s"), p.expel_tau_s)?;
            positive(&format!("{path}expel_travel_mm"), p.expel_travel_mm)?;
            positive(&format!("{path}recover_tau_s"), p.recover_tau_s)?;
            Ok(Environment::Foam(Foam::new(p)))
        }
        "layered" => {
            only(raw, path, &["surface_mm", "layers"])?;
            let raw_layers = raw.layers.as_ref().ok_or_else(|| ConfigError::Missing {
                field: format!("{path}layers"),
                kind: kind.to_string(),
            })?;
            if raw_layers.is_empty() {
                return Err(ConfigError::Invalid {
                    field: format!("{path}layers"),
                    value: "[]".to_string(),
                    expected: "at least one [[layers]] table".to_string(),
                });
            }
            let mut layers = Vec::with_capacity(raw_layers.len());
            for (i, l) in raw_layers.iter().enumerate() {
                let lp = format!("{path}layers[{i}].");
                check_kbn(&lp, "", l.k, l.b, Some(l.n))?;
                let depth_field = format!("{lp}depth_mm");
                if i == 0 {
                    if l.depth_mm != 0.0 {
                        return Err(ConfigError::invalid(
                            depth_field,
                            l.depth_mm,
                            "0 (the first layer starts at the surface)",
                        ));
                    }
                } else {
                    let prev = raw_layers[i - 1].depth_mm;
                    if !(l.depth_mm.is_finite() && l.depth_mm > prev) {
                        return Err(ConfigError::invalid(
                            depth_field,
                            l.depth_mm,
                            &format!("a finite depth > the previous layer's {prev} mm"),
                        ));
                    }
                }
                layers.push(Layer {
                    depth_mm: l.depth_mm,
                    k: l.k,
                    b: l.b,
                    n: l.n,
                });
            }
            Ok(Environment::Layered(Layered::new(
                layers,
                surface(raw, path)?,
            )))
        }
        "switch" => {
            only(raw, path, &["at_s", "from", "to"])?;
            let at_s = need(raw.at_s, path, "at_s", kind)?;
            non_negative(&format!("{path}at_s"), at_s)?;
            let side = |r: &Option<Box<RawEnv>>, key: &str| -> Result<Environment, ConfigError> {
                let r = r.as_ref().ok_or_else(|| ConfigError::Missing {
                    field: format!("{path}{key}"),
                    kind: "switch".to_string(),
                })?;
                build(r, &format!("{path}{key}."))
            };
            Ok(Environment::Switch(Switch {
                at_s,
                from: Box::new(side(&raw.from, "from")?),
                to: Box::new(side(&raw.to, "to")?),
            }))
        }
        "preset" => {
            only(raw, path, &["name", "surface_mm"])?;
            let name = raw.name.as_deref().ok_or_else(|| ConfigError::Missing {
                field: format!("{path}name"),
                kind: kind.to_string(),
            })?;
            let mut env = presets::by_name(name)?;
            if let Some(s) = raw.surface_mm {
                finite(&format!("{path}surface_mm"), s)?;
                env = presets::with_surface(env, s);
            }
            Ok(env)
        }
        other => Err(ConfigError::Unknown {
            field: format!("{path}kind"),
            value: other.to_string(),
            expected: KINDS.join(", "),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(s: &str) -> String {
        from_toml_str(s).unwrap_err().to_string()
    }

    #[test]
    fn every_kind_loads() {
        for s in [
            "kind = \"kv\"\nk = 0.2\nb = 0.01\n",
            "kind = \"hc\"\nk = 0.08\nb = 1.5e-4\nn = 1.6\nsurface_mm = -2.0\n",
            "kind = \"foam\"\nk = 0.08\nb = 1.5e-4\nn = 1.6\nrecover_tau_s = 40.0\n",
            "kind = \"layered\"\n[[layers]]\ndepth_mm = 0.0\nk = 0.3\nb = 3e-4\nn = 1.2\n\
             [[layers]]\ndepth_mm = 2.0\nk = 0.1\nb = 1e-4\nn = 1.5\n",
            "kind = \"switch\"\nat_s = 30.0\n[from]\nkind = \"preset\"\nname = \"foam\"\n\
             [to]\nkind = \"preset\"\nname = \"tissue\"\nsurface_mm = 0.5\n",
            "kind = \"preset\"\nname = \"foam-to-tissue\"\n",
        ] {
            let env = from_toml_str(s).unwrap_or_else(|e| panic!("{s}: {e}"));
            assert!(!env.to_string().is_empty());
        }
        let env = from_toml_str(
            "kind = \"switch\"\nat_s = 30.0\n[from]\nkind = \"preset\"\nname = \"foam\"\n\
             [to]\nkind = \"preset\"\nname = \"tissue\"\nsurface_mm = 0.5\n",
        )
        .unwrap();
        assert_eq!(env.surface_mm(31.0), 0.5);
    }

    #[test]
    fn unknown_keys_fail_naming_the_key() {
        let e = err("kind = \"hc\"\nk = 0.08\nb = 1.5e-4\nn = 1.6\nstiffness = 2.0\n");
        assert!(e.contains("stiffness"), "{e}");
        let e =
            err("kind = \"layered\"\n[[layers]]\ndepth_mm = 0.0\nk = 0.3\nb = 3e-4\nnn = 1.2\n");
        assert!(e.contains("nn"), "{e}");
        let e = err("kind = \"switch\"\nat_s = 1.0\n[from]\nkind = \"kv\"\nk = 1.0\nbb = 0.0\n");
        assert!(e.contains("bb"), "{e}");
    }

    #[test]
    fn keys_of_another_kind_and_missing_keys_are_named() {
        let e = err("kind = \"kv\"\nk = 0.2\nb = 0.01\nn = 1.5\n");
        assert!(e.contains("n is not used by kind = \"kv\""), "{e}");
        let e = err("kind = \"hc\"\nk = 0.2\nb = 0.01\n");
        assert!(e.contains("missing n"), "{e}");
        let e = err("kind = \"switch\"\nat_s = 1.0\n[from]\nkind = \"kv\"\nk = 1.0\nb = 0.0\n");
        assert!(e.contains("missing to"), "{e}");
        let e = err("kind = \"switch\"\nat_s = 1.0\n[from]\nkind = \"hc\"\nk = 1.0\nb = 0.0\n[to]\nkind = \"kv\"\nk = 1.0\nb = 0.0\n");
        assert!(e.contains("missing from.n"), "{e}");
        let e = err("kind = \"jelly\"\n");
        assert!(
            e.contains("unknown kind \"jelly\"") && e.contains("foam"),
            "{e}"
        );
        let e = err("kind = \"preset\"\nname = \"granite\"\n");
        assert!(e.contains("granite") && e.contains("foam-to-tissue"), "{e}");
    }

    #[test]
    fn bad_values_name_field_value_and_expectation() {
        let e = from_toml_str("kind = \"hc\"\nk = -0.08\nb = 1.5e-4\nn = 1.6\n").unwrap_err();
        assert_eq!(
            e,
            ConfigError::Invalid {
                field: "k".into(),
                value: "-0.08".into(),
                expected: "a finite number > 0".into()
            }
        );
        let e = err("kind = \"hc\"\nk = 0.08\nb = 1.5e-4\nn = 7.0\n");
        assert!(
            e.contains("invalid n = 7: expected a number in [0.5, 3]"),
            "{e}"
        );
        let e = err("kind = \"kv\"\nk = 0.2\nb = nan\n");
        assert!(e.contains("invalid b = NaN"), "{e}");
        let e = err(
            "kind = \"layered\"\n[[layers]]\ndepth_mm = 0.0\nk = 0.3\nb = 3e-4\nn = 1.2\n\
                     [[layers]]\ndepth_mm = 0.0\nk = 0.1\nb = 1e-4\nn = 1.5\n",
        );
        assert!(e.contains("layers[1].depth_mm = 0"), "{e}");
        let e = err("kind = \"layered\"\n[[layers]]\ndepth_mm = 1.0\nk = 0.3\nb = 3e-4\nn = 1.2\n");
        assert!(e.contains("layers[0].depth_mm = 1"), "{e}");
        let e = err("kind = \"layered\"\nlayers = []\n");
        assert!(e.contains("layers"), "{e}");
        let e = err("kind = \"switch\"\nat_s = -1.0\n[from]\nkind = \"kv\"\nk = 1.0\nb = 0.0\n[to]\nkind = \"kv\"\nk = 1.0\nb = 0.0\n");
        assert!(e.contains("at_s = -1"), "{e}");
        let e = err("kind = \"switch\"\nat_s = 1.0\n[from]\nkind = \"foam\"\nk = 0.1\nb = 0.0\nn = 1.5\nexpel_tau_s = 0.0\n[to]\nkind = \"kv\"\nk = 1.0\nb = 0.0\n");
        assert!(e.contains("from.expel_tau_s = 0"), "{e}");
        let e = err("kind = \"hc\"\nk = \"soft\"\nb = 0.0\nn = 1.5\n");
        assert!(e.contains("k"), "{e}");
    }
}
