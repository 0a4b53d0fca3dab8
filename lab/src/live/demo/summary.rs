//! `summary.json`: the figures of a demo run, as far as what was recorded allows.
//!
//! The figures are the lab's (`teleop-lab run`'s summary): the prediction RMSE
//! (docs/ESTIMATION.md, thesis eq. 4.9–4.10) over the palpation phase, the largest slave force and
//! the uplink packet rate, beside the settings. `source` says where they come from:
//!
//! - `"mcap recordings"`: both stations recorded (`--record`). The prediction error is
//!   the lab's (`teleop-lab analyze --slave-mcap … --master-mcap …` matching): every 200 Hz
//!   slave sample against the 1 kHz master samples, the slave's times put on the master's
//!   clock with the offset the master measured. The master's recording marks the operator's
//!   clock and its phase ([`crate::live::recordings`]), and the slave samples of the
//!   palpation phase are evaluated — the window `teleop-lab run` evaluates. The largest force is over
//!   every slave sample; the uplink rate is the slave's `/messages/sent` count over the time
//!   the stack was up.
//! - `"status lines"`: the stations' once-a-second status lines in their logs. The master's
//!   (x_mm, force_n) and the slave's (depth_mm, force_n) become two records on the one clock
//!   of this machine (ẋ by central differences), and the lab's prediction error runs on them
//!   — the same eq. 4.10 matching, on 1 Hz samples instead of 200 Hz and with the master's
//!   *rendered* force, so it is coarse: a sanity figure, not the thesis's metric. The logs
//!   do not mark the palpation phase, so the samples from 10 s after the master connected
//!   are evaluated (from half-way through the connected time when the run is shorter than
//!   20 s). The largest force is the largest of the 1 Hz samples (a lower bound). The uplink
//!   rate is the master's count of messages received from the slave per second of
//!   connection (the slave's status lines carry no sent counter).

use super::status::LogLine;
use crate::mcap_read::read_station_log;
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use teleop_control::metrics::prediction::{prediction_error, PredictionError, DEFAULT_WINDOW_S};
use teleop_control::record::Record;

/// The settings of the run, as given.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Settings {
    /// Feedback mode of both stations at start-up (`mode NAME` typed on the demo's stdin
    /// switches it; the master's log says when).
    pub mode: String,
    /// One-way delay in each direction, ms.
    pub delay_ms: f64,
    /// Jitter σ in each direction, ms.
    pub jitter_ms: f64,
    /// Loss probability in each direction.
    pub loss: f64,
    /// The relay's options given besides those (`--down-delay-ms 20`, `--up-gemodel …`), as
    /// given; empty when none.
    pub netem_options: Vec<String>,
    /// The seed given to all three children.
    pub seed: u64,
    /// The environment (preset or file).
    pub env: String,
    /// The operator model.
    pub operator: String,
}

/// How one child ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChildEnd {
    /// Its process id.
    pub pid: u32,
    /// Its exit status as text.
    pub status: String,
    /// Whether the demo had to SIGKILL it.
    pub killed: bool,
    /// Its log.
    pub log: PathBuf,
}

/// The figures, from whichever source.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figures {
    /// `"status lines"` or `"mcap recordings"`.
    pub source: String,
    /// Prediction RMSE over the slave samples of the operator's palpation phase, N (the
    /// window `teleop-lab run`'s `prediction_rmse_palpation_n` evaluates); null when the
    /// phase is not known (status lines) or no sample found a master match.
    pub prediction_rmse_palpation_n: Option<f64>,
    /// Prediction RMSE over every evaluated slave sample (the recordings: the whole run, as
    /// `teleop-lab run`'s `prediction_rmse_all_n`; the status lines: the samples `evaluated`
    /// names), N; null when no sample found a master match.
    pub prediction_rmse_all_n: Option<f64>,
    /// Slave samples matched (in the palpation window when there is one, else of all).
    pub prediction_matched: usize,
    /// Slave samples evaluated without a match (likewise).
    pub prediction_unmatched: usize,
    /// Start of the evaluated samples, s after the master connected (null: none evaluated).
    pub evaluated_from_s: Option<f64>,
    /// Which samples were evaluated and why.
    pub evaluated: String,
    /// Largest measured slave force, N (null: no sample).
    pub max_force_n: Option<f64>,
    /// Uplink packets per second (null: unknown).
    pub uplink_packets_per_s: Option<f64>,
    /// What the uplink rate counts.
    pub uplink_source: String,
    /// Samples used: master and slave.
    pub samples: SampleCounts,
    /// Why the recordings were not used, when they exist but could not be.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// How many samples each side gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SampleCounts {
    /// Master samples.
    pub master: usize,
    /// Slave samples.
    pub slave: usize,
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Settings.
    #[serde(flatten)]
    pub settings: Settings,
    /// Figures.
    #[serde(flatten)]
    pub figures: Figures,
    /// Seconds from all-up to the stop.
    pub run_s: f64,
    /// What ended the run: `duration`, `signal` or `<child> exited`.
    pub stopped_by: String,
    /// How each child ended.
    pub children: std::collections::BTreeMap<String, ChildEnd>,
    /// The stations' recordings (null when a station does not record).
    pub recordings: Recordings,
    /// The relay's final counters (its JSON on stdout), or null.
    pub netem: Option<serde_json::Value>,
}

/// The recordings' paths.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Recordings {
    /// slave.mcap.
    pub slave: Option<PathBuf>,
    /// master.mcap.
    pub master: Option<PathBuf>,
}

/// A status line reduced to what the figures need.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StatusSample {
    time_s: f64,
    session: u64,
    link_up: bool,
    x_mm: f64,
    force_n: f64,
    received: Option<f64>,
}

/// The status lines of a log (`x_key` is `x_mm` for the master, `depth_mm` for the slave),
/// and the time of the first line whose message is `connected` (if given).
fn read_status(text: &str, x_key: &str, connected: &str) -> (Vec<StatusSample>, Option<f64>) {
    let mut samples = Vec::new();
    let mut connected_at = None;
    for line in text.lines() {
        let Some(l) = LogLine::parse(line) else {
            continue;
        };
        if connected_at.is_none() && !connected.is_empty() && l.body.starts_with(connected) {
            connected_at = Some(l.time_s);
        }
        if !l.is("status") {
            continue;
        }
        let (Some(x_mm), Some(force_n)) = (l.number(x_key), l.number("force_n")) else {
            continue;
        };
        samples.push(StatusSample {
            time_s: l.time_s,
            session: l.field("session").and_then(|s| s.parse().ok()).unwrap_or(0),
            link_up: l.field("link_up") == Some("true"),
            x_mm,
            force_n,
            received: l.number("received"),
        });
    }
    (samples, connected_at)
}

/// Records (times relative to `t0`) of the samples with the link up; ẋ by central
/// differences within a session (one-sided at its ends).
fn to_records(samples: &[StatusSample], t0: f64) -> Vec<Record> {
    let up: Vec<&StatusSample> = samples.iter().filter(|s| s.link_up).collect();
    let mut out = Vec::with_capacity(up.len());
    for (i, s) in up.iter().enumerate() {
        let same = |j: usize| up.get(j).filter(|o| o.session == s.session).copied();
        let prev = i.checked_sub(1).and_then(same).unwrap_or(s);
        let next = same(i + 1).unwrap_or(s);
        let dt = next.time_s - prev.time_s;
        let xdot = if dt > 0.0 {
            (next.x_mm - prev.x_mm) / dt
        } else {
            0.0
        };
        out.push(Record {
            time_s: s.time_s - t0,
            x_mm: s.x_mm,
            xdot_mm_s: xdot,
            force_n: s.force_n,
        });
    }
    out
}

/// Messages per second of connection from a cumulative counter, within each session.
fn rate_per_s(samples: &[StatusSample]) -> Option<f64> {
    let (mut count, mut time) = (0.0, 0.0);
    for w in samples.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if a.session != b.session || !a.link_up || !b.link_up {
            continue;
        }
        if let (Some(ra), Some(rb)) = (a.received, b.received) {
            if rb >= ra && b.time_s > a.time_s {
                count += rb - ra;
                time += b.time_s - a.time_s;
            }
        }
    }
    (time > 0.0).then(|| count / time)
}

/// Where evaluation starts, s after `t0`, for a connection that lasted `span_s`: 10 s, or
/// half-way when the run is shorter than 20 s.
pub fn fallback_from_s(span_s: f64) -> (f64, &'static str) {
    if span_s >= 20.0 {
        (
            10.0,
            "slave samples from 10 s after the master connected (the logs do not mark the palpation phase)",
        )
    } else {
        (
            (span_s / 2.0).max(0.0),
            "slave samples from half-way through the connection (shorter than 20 s; the logs do not mark the palpation phase)",
        )
    }
}

/// The figures from the stations' logs.
pub fn from_status_lines(master_log: &Path, slave_log: &Path) -> Figures {
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let (master, connected_at) = read_status(&read(master_log), "x_mm", "connected to the slave");
    let (slave, _) = read_status(&read(slave_log), "depth_mm", "");
    let max_force_n = slave.iter().map(|s| s.force_n).reduce(f64::max);
    let uplink = rate_per_s(&master);
    let uplink_source =
        "master status lines: messages received from the slave per second connected".to_owned();
    let t0 = connected_at.or_else(|| master.iter().find(|s| s.link_up).map(|s| s.time_s));
    let Some(t0) = t0 else {
        return Figures {
            source: "status lines".into(),
            prediction_rmse_palpation_n: None,
            prediction_rmse_all_n: None,
            prediction_matched: 0,
            prediction_unmatched: 0,
            evaluated_from_s: None,
            evaluated: "nothing: the master never connected".into(),
            max_force_n,
            uplink_packets_per_s: uplink,
            uplink_source,
            samples: SampleCounts {
                master: master.len(),
                slave: slave.len(),
            },
            note: None,
        };
    };
    let m = to_records(&master, t0);
    let s = to_records(&slave, t0);
    let span = s.last().map_or(0.0, |r| r.time_s);
    let (from_s, why) = fallback_from_s(span);
    let p = prediction_error(&s, &m, from_s, DEFAULT_WINDOW_S);
    figures(
        "status lines",
        None,
        &p,
        from_s,
        why,
        max_force_n,
        uplink,
        uplink_source,
        m.len(),
        s.len(),
    )
}

/// Builds [`Figures`] from a prediction error and the rest.
#[allow(clippy::too_many_arguments)]
pub fn figures(
    source: &str,
    palpation: Option<&PredictionError>,
    all: &PredictionError,
    from_s: f64,
    evaluated: &str,
    max_force_n: Option<f64>,
    uplink_packets_per_s: Option<f64>,
    uplink_source: String,
    master_samples: usize,
    slave_samples: usize,
) -> Figures {
    Figures {
        source: source.to_owned(),
        prediction_rmse_palpation_n: palpation.map(|p| p.rmse_n).filter(|v| v.is_finite()),
        prediction_rmse_all_n: Some(all.rmse_n).filter(|v| v.is_finite()),
        prediction_matched: palpation.unwrap_or(all).matched,
        prediction_unmatched: palpation.unwrap_or(all).unmatched,
        evaluated_from_s: Some(from_s).filter(|v| v.is_finite()),
        evaluated: evaluated.to_owned(),
        max_force_n,
        uplink_packets_per_s,
        uplink_source,
        samples: SampleCounts {
            master: master_samples,
            slave: slave_samples,
        },
        note: None,
    }
}

/// The figures from the two recordings; `up_s` is how long the stack was up (the
/// denominator of the uplink rate; the master's recording span when 0). The recordings
/// become the lab's trial output ([`crate::live::recordings`]: operator time from the
/// operator's recorded clock, the palpation phase from its recorded phase) and the lab's
/// own metric code ([`crate::trial::summarize`]) computes the prediction error over the
/// palpation phase — the window `teleop-lab run` evaluates, scored as it does for the one-way
/// `delay_ms` ([`crate::trial::lab_scoring`]). When the operator never reached palpation (a
/// short run), the slave samples of the whole run are evaluated.
pub fn from_recordings(
    slave: &Path,
    master: &Path,
    up_s: f64,
    delay_ms: f64,
) -> anyhow::Result<Figures> {
    let s = read_station_log(slave)?;
    let m = read_station_log(master)?;
    let (s_rec, m_rec) = (s.records(), m.records());
    if m_rec.is_empty() {
        anyhow::bail!("no samples in {}", master.display());
    }
    let live = crate::live::recordings::from_logs(&s, &m, None)
        .with_context(|| format!("aligning {} with {}", slave.display(), master.display()))?;
    let out = &live.output;
    let (from_s, to_s, why) = match out.palpation_s {
        Some((a, b)) => (
            a,
            b,
            format!(
                "slave samples of the operator's palpation phase, {a:.2}–{b:.2} s of operator \
                 time (from the recorded phase, as `teleop-lab run` evaluates it)"
            ),
        ),
        None => (
            0.0,
            live.covered_s,
            "every slave sample: the operator never reached its palpation phase".to_owned(),
        ),
    };
    let scoring = crate::trial::lab_scoring(delay_ms);
    let p = crate::trial::prediction_over(out, (from_s, to_s), scoring);
    let all = crate::trial::prediction_over(out, (0.0, live.covered_s), scoring);
    let palpation = out.palpation_s.is_some().then_some(&p);
    let max_force_n = s_rec.iter().map(|r| r.force_n).reduce(f64::max);
    let seconds = if up_s > 0.0 { up_s } else { live.covered_s };
    let uplink = (seconds > 0.0).then(|| live.slave_sent as f64 / seconds);
    let mut f = figures(
        "mcap recordings",
        palpation,
        &all,
        from_s,
        &why,
        max_force_n,
        uplink,
        "slave recording: messages sent (/messages/sent) per second the stack was up".into(),
        m_rec.len(),
        s_rec.len(),
    );
    if let Some(why) = s.stopped_early.as_ref().or(m.stopped_early.as_ref()) {
        f.note = Some(format!("a recording ends early: {why}"));
    }
    Ok(f)
}

/// The relay's final counters: the JSON object it prints on stdout when it stops.
pub fn netem_counters(stdout: &[String]) -> Option<serde_json::Value> {
    let start = stdout.iter().rposition(|l| l.trim() == "{")?;
    let text = stdout[start..].join("\n");
    serde_json::from_str(&text).ok()
}

impl DemoSummary {
    /// The lines printed at the end.
    pub fn report(&self) -> String {
        let f = &self.figures;
        let figure = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v:.3} N"));
        let rmse = match f.prediction_rmse_palpation_n.or(f.prediction_rmse_all_n) {
            Some(_) => format!(
                "palpation phase {}, all samples {} ({} of {} slave samples matched; {})",
                figure(f.prediction_rmse_palpation_n),
                figure(f.prediction_rmse_all_n),
                f.prediction_matched,
                f.prediction_matched + f.prediction_unmatched,
                f.evaluated
            ),
            None => format!(
                "none: no slave sample found a matching master sample ({} evaluated; {})",
                f.prediction_unmatched, f.evaluated
            ),
        };
        let mut out = format!("demo: prediction RMSE {rmse}, from the {}\n", f.source);
        if let Some(v) = f.max_force_n {
            out.push_str(&format!("demo: largest slave force {v:.3} N\n"));
        }
        if let Some(v) = f.uplink_packets_per_s {
            out.push_str(&format!(
                "demo: uplink {v:.1} packets/s ({})\n",
                f.uplink_source
            ));
        }
        match (&self.recordings.slave, &self.recordings.master) {
            (None, None) => out.push_str("demo: no recordings (the stations have no --record)\n"),
            (s, m) => {
                for (who, p) in [("slave", s), ("master", m)] {
                    if let Some(p) = p {
                        out.push_str(&format!("demo: {who} recording {}\n", p.display()));
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(t: f64, body: &str) -> String {
        let s = t.floor() as u64;
        let us = ((t - s as f64) * 1e6).round() as u64;
        format!(
            "2026-12-12T07:{:02}:{:02}.{us:06}Z  INFO x::y: {body}",
            s / 60,
            s % 60
        )
    }

    #[test]
    fn status_logs_give_figures() {
        let dir = tempfile::tempdir().unwrap();
        let mut master = vec![line(
            0.5,
            "connected to the slave peer=127.0.0.1:1 session=1",
        )];
        let mut slave = Vec::new();
        // A slow sine at 0.1 Hz sampled at 4 Hz: the slave follows 0.25 s late and feels
        // 0.5 N/mm; the master predicts 0.55 N/mm.
        for i in 0..200 {
            let t = 1.0 + f64::from(i) * 0.25;
            let x = |t: f64| 2.0 + 1.5 * (std::f64::consts::TAU * 0.1 * t).sin();
            master.push(line(
                t,
                &format!(
                    "status session=1 link_up=true mode=hc force_n={:.3} x_mm={:.2} received={}",
                    0.55 * x(t),
                    x(t),
                    200 * i
                ),
            ));
            slave.push(line(
                t,
                &format!(
                    "status session=1 link_up=true force_n={:.3} depth_mm={:.2}",
                    0.5 * x(t - 0.25),
                    x(t - 0.25)
                ),
            ));
        }
        let (m, s) = (dir.path().join("m.log"), dir.path().join("s.log"));
        std::fs::write(&m, master.join("\n")).unwrap();
        std::fs::write(&s, slave.join("\n")).unwrap();
        let f = from_status_lines(&m, &s);
        assert_eq!(f.source, "status lines");
        assert_eq!(f.evaluated_from_s, Some(10.0));
        assert_eq!(
            f.prediction_rmse_palpation_n, None,
            "the logs do not mark the phase"
        );
        let rmse = f.prediction_rmse_all_n.unwrap();
        // e = 0.05 x with x in [0.5, 3.5]: RMSE about 0.05 · rms(x) ≈ 0.11 N.
        assert!((0.05..0.2).contains(&rmse), "{rmse}");
        assert!(f.prediction_matched > 100, "{f:?}");
        assert!((f.max_force_n.unwrap() - 1.75).abs() < 0.01, "{f:?}");
        assert!(
            (f.uplink_packets_per_s.unwrap() - 800.0).abs() < 1e-6,
            "{f:?}"
        );
    }

    #[test]
    fn a_master_that_never_connected_gives_no_rmse() {
        let dir = tempfile::tempdir().unwrap();
        let m = dir.path().join("m.log");
        std::fs::write(&m, line(1.0, "connecting to the slave addr=127.0.0.1:1")).unwrap();
        let f = from_status_lines(&m, &dir.path().join("missing.log"));
        assert_eq!(f.prediction_rmse_palpation_n, None);
        assert_eq!(f.prediction_rmse_all_n, None);
        assert!(f.evaluated.contains("never connected"));
    }

    #[test]
    fn the_relay_counters_are_the_last_json_object() {
        let out: Vec<String> = [
            "noise",
            "{",
            "  \"seed\": 1,",
            "  \"up\": {\"sent\": 3}",
            "}",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let v = netem_counters(&out).unwrap();
        assert_eq!(v["up"]["sent"], 3);
        assert_eq!(netem_counters(&[]), None);
    }
}
