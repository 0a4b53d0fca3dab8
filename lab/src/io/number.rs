//! Float formatting for the CSV outputs.

/// Full round-trip precision (Rust's `{}`), with `nan`, `inf` and `-inf` spelled as
/// `docs/ESTIMATION.md` and numpy/pandas read them.
pub fn fmt_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".to_string()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.to_string()
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::fmt_f64;

    #[test]
    fn round_trips_and_spells_nan() {
        for v in [0.1, 1.0 / 3.0, -2.5e-300, 123456789.125, 0.0] {
            assert_eq!(fmt_f64(v).parse::<f64>().unwrap(), v);
        }
        assert_eq!(fmt_f64(f64::NAN), "nan");
        assert_eq!(fmt_f64(f64::NEG_INFINITY), "-inf");
    }
}
