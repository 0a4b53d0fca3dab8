//! Prometheus text exposition (format 0.0.4): a writer for counters, gauges and
//! explicit-bucket histograms, the `/metrics` response, and a strict line checker for tests.

use axum::http::header;
use axum::response::{IntoResponse, Response};
use std::fmt::Write as _;

/// The `Content-Type` of a `/metrics` response.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// The `/metrics` response of an exposition document: `text` with [`CONTENT_TYPE`].
pub fn response(text: String) -> Response {
    ([(header::CONTENT_TYPE, CONTENT_TYPE)], text).into_response()
}

/// A histogram with explicit upper bounds (`le`), as Prometheus keeps them.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    bounds: Vec<f64>,
    /// Observations per bucket (not cumulative); the last is `+Inf`.
    counts: Vec<u64>,
    sum: f64,
    count: u64,
}

impl Histogram {
    /// An empty histogram with these finite, increasing upper bounds.
    ///
    /// # Panics
    /// If the bounds are not finite and strictly increasing (a programming error).
    pub fn new(bounds: &[f64]) -> Self {
        assert!(
            bounds.iter().all(|b| b.is_finite()) && bounds.windows(2).all(|w| w[0] < w[1]),
            "histogram bounds must be finite and strictly increasing: {bounds:?}"
        );
        Histogram {
            bounds: bounds.to_vec(),
            counts: vec![0; bounds.len() + 1],
            sum: 0.0,
            count: 0,
        }
    }

    /// Counts one observation; a non-finite one is ignored.
    pub fn observe(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        let i = self.bounds.partition_point(|&b| b < v);
        self.counts[i] += 1;
        self.sum += v;
        self.count += 1;
    }

    /// The upper bounds.
    pub fn bounds(&self) -> &[f64] {
        &self.bounds
    }

    /// Cumulative counts per bound, then the `+Inf` total.
    pub fn cumulative(&self) -> Vec<u64> {
        self.counts
            .iter()
            .scan(0u64, |acc, &n| {
                *acc += n;
                Some(*acc)
            })
            .collect()
    }

    /// The sum of the observations.
    pub fn sum(&self) -> f64 {
        self.sum
    }

    /// How many observations.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// A float as the exposition format writes it (`+Inf`, `-Inf`, `NaN`).
fn number(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == f64::INFINITY {
        "+Inf".into()
    } else if v == f64::NEG_INFINITY {
        "-Inf".into()
    } else {
        format!("{v}")
    }
}

/// Label pairs of one sample.
pub type Labels<'a> = &'a [(&'a str, &'a str)];

fn labels(common: &[(String, String)], pairs: Labels<'_>, extra: Option<(&str, &str)>) -> String {
    let all: Vec<String> = common
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .chain(pairs.iter().copied())
        .chain(extra)
        .map(|(k, v)| {
            let v = v
                .replace('\\', "\\\\")
                .replace('"', "\\\"")
                .replace('\n', "\\n");
            format!("{k}=\"{v}\"")
        })
        .collect();
    if all.is_empty() {
        String::new()
    } else {
        format!("{{{}}}", all.join(","))
    }
}

/// Writes one exposition document, family by family.
#[derive(Debug, Default)]
pub struct Exposition {
    out: String,
    common: Vec<(String, String)>,
}

impl Exposition {
    /// An empty document.
    pub fn new() -> Self {
        Exposition::default()
    }

    /// An empty document whose every sample carries `labels` first (e.g. `role="master"`).
    pub fn with_labels(labels: Labels<'_>) -> Self {
        Exposition {
            out: String::new(),
            common: labels
                .iter()
                .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
                .collect(),
        }
    }

    fn header(&mut self, name: &str, help: &str, kind: &str) {
        let help = help.replace('\\', "\\\\").replace('\n', "\\n");
        let _ = writeln!(self.out, "# HELP {name} {help}");
        let _ = writeln!(self.out, "# TYPE {name} {kind}");
    }

    /// A counter without labels (`name` should end in `_total`).
    pub fn counter(&mut self, name: &str, help: &str, value: u64) -> &mut Self {
        self.counter_family(name, help, &[(&[], value)])
    }

    /// A counter with one sample per label set.
    pub fn counter_family(
        &mut self,
        name: &str,
        help: &str,
        samples: &[(Labels<'_>, u64)],
    ) -> &mut Self {
        self.header(name, help, "counter");
        for (l, v) in samples {
            let _ = writeln!(self.out, "{name}{} {v}", labels(&self.common, l, None));
        }
        self
    }

    /// A gauge without labels (NaN when unknown).
    pub fn gauge(&mut self, name: &str, help: &str, value: f64) -> &mut Self {
        self.gauge_family(name, help, &[(&[], value)])
    }

    /// A gauge with one sample per label set.
    pub fn gauge_family(
        &mut self,
        name: &str,
        help: &str,
        samples: &[(Labels<'_>, f64)],
    ) -> &mut Self {
        self.header(name, help, "gauge");
        for (l, v) in samples {
            let _ = writeln!(
                self.out,
                "{name}{} {}",
                labels(&self.common, l, None),
                number(*v)
            );
        }
        self
    }

    /// A histogram: `_bucket{le=..}` cumulative, `_sum`, `_count`.
    pub fn histogram(&mut self, name: &str, help: &str, h: &Histogram) -> &mut Self {
        self.header(name, help, "histogram");
        let cumulative = h.cumulative();
        for (i, c) in cumulative.iter().enumerate() {
            let le = h.bounds.get(i).map_or("+Inf".to_owned(), |b| number(*b));
            let _ = writeln!(
                self.out,
                "{name}_bucket{} {c}",
                labels(&self.common, &[], Some(("le", &le)))
            );
        }
        let plain = labels(&self.common, &[], None);
        let _ = writeln!(self.out, "{name}_sum{plain} {}", number(h.sum));
        let _ = writeln!(self.out, "{name}_count{plain} {}", h.count);
        self
    }

    /// The document.
    pub fn finish(&mut self) -> String {
        std::mem::take(&mut self.out)
    }
}

/// One sample line, as [`check_exposition`] read it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedSample {
    /// The metric name (with `_bucket`, `_sum`, `_count` for histograms).
    pub name: String,
    /// The label pairs in order.
    pub labels: Vec<(String, String)>,
    /// The value.
    pub value: f64,
}

fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == ':')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
}

fn parse_value(s: &str) -> Option<f64> {
    match s {
        "+Inf" => Some(f64::INFINITY),
        "-Inf" => Some(f64::NEG_INFINITY),
        "NaN" => Some(f64::NAN),
        _ => s.parse().ok(),
    }
}

fn parse_labels(s: &str) -> Option<Vec<(String, String)>> {
    let mut out = Vec::new();
    let mut rest = s;
    while !rest.is_empty() {
        let eq = rest.find('=')?;
        let key = &rest[..eq];
        if !valid_name(key) {
            return None;
        }
        rest = rest[eq + 1..].strip_prefix('"')?;
        let mut value = String::new();
        let mut chars = rest.char_indices();
        let end = loop {
            let (i, c) = chars.next()?;
            match c {
                '\\' => match chars.next()?.1 {
                    'n' => value.push('\n'),
                    c @ ('\\' | '"') => value.push(c),
                    _ => return None,
                },
                '"' => break i,
                c => value.push(c),
            }
        };
        out.push((key.to_owned(), value));
        rest = &rest[end + 1..];
        rest = rest.strip_prefix(',').unwrap_or(rest);
    }
    Some(out)
}

/// Checks every line of an exposition document (comments `# HELP`/`# TYPE`, samples
/// `name{labels} value`), every `_bucket` series cumulative and ending in `le="+Inf"` equal
/// to `_count`; returns the samples, or the first bad line and why.
pub fn check_exposition(text: &str) -> Result<Vec<ParsedSample>, String> {
    let mut samples = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let bad = |why: &str| format!("line {}: {why}: {line:?}", n + 1);
        if line.is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix("# ") {
            let mut w = c.splitn(3, ' ');
            match (w.next(), w.next(), w.next()) {
                (Some("HELP"), Some(name), _) if valid_name(name) => {}
                (Some("TYPE"), Some(name), Some(kind))
                    if valid_name(name)
                        && ["counter", "gauge", "histogram", "summary", "untyped"]
                            .contains(&kind) => {}
                _ => return Err(bad("a comment that is neither HELP nor TYPE")),
            }
            continue;
        }
        let (series, value) = line.rsplit_once(' ').ok_or_else(|| bad("no value"))?;
        let value = parse_value(value).ok_or_else(|| bad("the value is not a number"))?;
        let (name, labels) = match series.split_once('{') {
            Some((name, rest)) => {
                let inner = rest
                    .strip_suffix('}')
                    .ok_or_else(|| bad("unclosed labels"))?;
                (name, parse_labels(inner).ok_or_else(|| bad("bad labels"))?)
            }
            None => (series, Vec::new()),
        };
        if !valid_name(name) {
            return Err(bad("bad metric name"));
        }
        samples.push(ParsedSample {
            name: name.to_owned(),
            labels,
            value,
        });
    }
    // Histograms: cumulative buckets, +Inf last and equal to _count.
    let bucket_families: std::collections::BTreeSet<&str> = samples
        .iter()
        .filter_map(|s| s.name.strip_suffix("_bucket"))
        .collect();
    for family in bucket_families {
        let buckets: Vec<&ParsedSample> = samples
            .iter()
            .filter(|s| s.name.strip_suffix("_bucket") == Some(family))
            .collect();
        let mut last = (f64::NEG_INFINITY, 0.0);
        for b in &buckets {
            let le = b
                .labels
                .iter()
                .find(|(k, _)| k == "le")
                .and_then(|(_, v)| parse_value(v))
                .ok_or_else(|| format!("{family}_bucket without a numeric le"))?;
            if le <= last.0 || b.value < last.1 {
                return Err(format!(
                    "{family}: buckets not increasing/cumulative at le={le}"
                ));
            }
            last = (le, b.value);
        }
        if last.0 != f64::INFINITY {
            return Err(format!("{family}: no le=\"+Inf\" bucket last"));
        }
        let count = samples
            .iter()
            .find(|s| s.name == format!("{family}_count"))
            .ok_or_else(|| format!("{family}: no _count"))?;
        if count.value != last.1 {
            return Err(format!(
                "{family}: +Inf bucket {} != _count {}",
                last.1, count.value
            ));
        }
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative_and_le_inclusive() {
        let mut h = Histogram::new(&[1.0, 2.0, 5.0]);
        for v in [0.5, 1.0, 1.5, 2.0, 3.0, 10.0, f64::NAN] {
            h.observe(v);
        }
        assert_eq!(h.cumulative(), vec![2, 4, 5, 6]);
        assert_eq!(h.count(), 6);
        assert!((h.sum() - 18.0).abs() < 1e-12);
    }

    #[test]
    fn the_document_passes_the_checker_and_reads_back() {
        let mut h = Histogram::new(&[0.5, 1.0]);
        h.observe(0.7);
        h.observe(3.0);
        let text = Exposition::new()
            .counter("x_sent_total", "Sent.", 7)
            .counter_family(
                "x_dropped_total",
                "Dropped \"per\" direction.",
                &[
                    (&[("direction", "down")], 1),
                    (&[("direction", "up\"q")], 2),
                ],
            )
            .gauge("x_lambda", "λ.", f64::NAN)
            .gauge("x_k", "K.", 0.25)
            .histogram("x_rtt_ms", "RTT.", &h)
            .finish();
        let samples = check_exposition(&text).unwrap();
        let get = |name: &str| samples.iter().find(|s| s.name == name).unwrap();
        assert_eq!(get("x_sent_total").value, 7.0);
        assert!(get("x_lambda").value.is_nan());
        assert_eq!(get("x_rtt_ms_count").value, 2.0);
        let up = samples
            .iter()
            .find(|s| s.name == "x_dropped_total" && s.value == 2.0)
            .unwrap();
        assert_eq!(up.labels, vec![("direction".into(), "up\"q".into())]);
        let buckets: Vec<f64> = samples
            .iter()
            .filter(|s| s.name == "x_rtt_ms_bucket")
            .map(|s| s.value)
            .collect();
        assert_eq!(buckets, vec![0.0, 1.0, 2.0]);
    }

    #[test]
    fn the_checker_refuses_bad_lines_and_non_cumulative_buckets() {
        assert!(check_exposition("x 1\n").is_ok());
        assert!(check_exposition("1x 1\n").is_err());
        assert!(check_exposition("x one\n").is_err());
        assert!(check_exposition("x{a=\"b} 1\n").is_err());
        assert!(check_exposition("# NOTE hi\n").is_err());
        let bad = "h_bucket{le=\"1\"} 3\nh_bucket{le=\"+Inf\"} 2\nh_count 2\n";
        assert!(check_exposition(bad).unwrap_err().contains("cumulative"));
        let no_inf = "h_bucket{le=\"1\"} 3\nh_count 3\n";
        assert!(check_exposition(no_inf).unwrap_err().contains("+Inf"));
    }
}
