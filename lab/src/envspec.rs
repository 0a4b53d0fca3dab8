//! The compact environment syntax of `teleop-lab synth`: `hc:k=0.08,b=1.5e-4,n=1.6` or
//! `kv:k=0.2,b=0.004`.

use crate::InputError;
use teleop_control::model::{Model, Params};

/// Parses an environment spec; `arg` names the option in errors (e.g. `--env`).
pub fn parse_env_spec(arg: &str, spec: &str) -> Result<Params, InputError> {
    let bad = |found: String, expected: &str| InputError::whole(arg, found, expected.to_string());
    let (kind, rest) = spec.split_once(':').ok_or_else(|| {
        bad(
            format!("`{spec}`"),
            "MODEL:KEY=VALUE,… such as `hc:k=0.08,b=1.5e-4,n=1.6` or `kv:k=0.2,b=0.004`",
        )
    })?;
    let model: Model = kind
        .trim()
        .parse()
        .map_err(|_| bad(format!("the model `{kind}`"), "`kv` or `hc`"))?;
    let keys: &[&str] = match model {
        Model::Kv => &["k", "b"],
        Model::Hc => &["k", "b", "n"],
    };
    let mut vals = [f64::NAN; 3];
    for item in rest.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (key, value) = item
            .split_once('=')
            .ok_or_else(|| bad(format!("`{item}`"), "KEY=VALUE"))?;
        let key = key.trim();
        let idx = keys.iter().position(|k| *k == key).ok_or_else(|| {
            bad(
                format!("the key `{key}`"),
                match model {
                    Model::Kv => "one of k, b for kv (K in N/mm, B in N·s/mm)",
                    Model::Hc => "one of k, b, n for hc (K in N/mm^n, B in N·s/mm^(n+1))",
                },
            )
        })?;
        let v: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| bad(format!("`{key}={}`", value.trim()), "a finite number"))?;
        vals[idx] = v;
    }
    if let Some(missing) = keys
        .iter()
        .zip(vals)
        .find(|(_, v)| v.is_nan())
        .map(|(k, _)| k)
    {
        return Err(bad(
            format!("`{spec}` without `{missing}`"),
            "every parameter given, e.g. `hc:k=0.08,b=1.5e-4,n=1.6`",
        ));
    }
    let p = match model {
        Model::Kv => Params::kv(vals[0], vals[1]),
        Model::Hc => Params::hc(vals[0], vals[1], vals[2]),
    };
    if p.k <= 0.0 || p.b < 0.0 || (model == Model::Hc && p.n <= 0.0) {
        return Err(bad(
            format!("`{spec}`"),
            "k > 0, b >= 0 and n > 0 (a passive environment)",
        ));
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_models() {
        let p = parse_env_spec("--env", "hc:k=0.08,b=1.5e-4,n=1.6").unwrap();
        assert_eq!(p, Params::hc(0.08, 1.5e-4, 1.6));
        let p = parse_env_spec("--env", "kv: b=0.004 , k=0.2").unwrap();
        assert_eq!((p.model, p.k, p.b), (Model::Kv, 0.2, 0.004));
    }

    #[test]
    fn errors_name_what_is_wrong() {
        let e = |s| parse_env_spec("--env", s).unwrap_err().to_string();
        assert!(e("foam").contains("found `foam`"));
        assert!(e("xx:k=1").contains("the model `xx`"));
        assert!(e("kv:k=1,n=2").contains("the key `n`"));
        assert!(e("hc:k=1,b=0").contains("without `n`"));
        assert!(e("hc:k=1,b=0,n=abc").contains("`n=abc`"));
        assert!(e("hc:k=-1,b=0,n=1").contains("passive"));
    }
}
