//! `sweep.json`: what a sweep directory was made with. Every shard writes it; `merge` reads it
//! back to check that the shards belong to one sweep, and to judge the targets and write the
//! report's notes exactly as the unsharded sweep would.

use super::plan::Shard;
use crate::io::fmt_f64;
use crate::InputError;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The manifest's file name inside a sweep directory.
pub const MANIFEST_FILE: &str = "sweep.json";

/// The manifest format this build writes and reads.
pub const FORMAT: u32 = 1;

/// An environment of the sweep, as the targets need to know it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvInfo {
    /// The name rows carry (preset name or file stem).
    pub name: String,
    /// What `--env` said: the preset or the .toml path.
    pub spec: String,
    /// The kind: `kv`, `hc`, `foam`, `layered` or `switch`.
    pub kind: String,
    /// True for a plain Hunt-Crossley environment (the model matches the material exactly).
    pub pure_hc: bool,
    /// True when the environment changes during the trial (chapter 6's swap).
    pub switches: bool,
}

/// Everything that decides a sweep's rows (the shard and `--jobs` do not).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSettings {
    /// The environments, sorted by name.
    pub envs: Vec<EnvInfo>,
    /// Mode names, canonical order.
    pub modes: Vec<String>,
    /// One-way delays, ascending, ms.
    pub delays_ms: Vec<f64>,
    /// Number of seeds.
    pub seeds: u64,
    /// The first seed.
    pub seed_base: u64,
    /// `palpation` or `sine`.
    pub operator: String,
    /// Trial length, s.
    pub duration_s: f64,
    /// Jitter σ in each direction, ms.
    pub jitter_ms: f64,
    /// Loss probability in each direction.
    pub loss: f64,
    /// The relay's other options, as given (`--down-delay-ms 20`, `--gemodel 1%,25%`, …;
    /// absent from sweeps made before them).
    #[serde(default)]
    pub netem_options: Vec<String>,
    /// The uplink policy of the main trials.
    pub uplink: String,
    /// The uplink policy the hc trials are repeated with, if any.
    pub compare_uplink: Option<String>,
}

/// The contents of `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: u32,
    /// The sweep's settings.
    pub settings: SweepSettings,
    /// The slice this directory holds; `None` for a whole sweep or a merge.
    pub shard: Option<Shard>,
    /// Trials in `results.csv`.
    pub trials: usize,
    /// Trials in `uplink/results.csv`.
    pub uplink_trials: usize,
    /// The git commit the lab was built from ([`teleop_build_info::GIT_COMMIT`]; empty in a
    /// manifest written before it was recorded).
    #[serde(default)]
    pub git_commit: String,
    /// The lab's version ([`teleop_build_info::VERSION`]).
    #[serde(default)]
    pub version: String,
}

impl Manifest {
    /// Writes `dir/sweep.json`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("plain data") + "\n";
        let path = dir.join(MANIFEST_FILE);
        crate::report::write_atomic(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Reads `dir/sweep.json`; a missing file says that `dir` is not a sweep directory.
    pub fn read(dir: &Path) -> anyhow::Result<Manifest> {
        let path = dir.join(MANIFEST_FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(InputError::whole(
                    dir.display().to_string(),
                    format!("no {MANIFEST_FILE}"),
                    "a directory written by `teleop-lab sweep` (or `teleop-lab merge`)",
                )
                .into())
            }
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        let m: Manifest = serde_json::from_str(&text).map_err(|e| {
            InputError::whole(
                path.display().to_string(),
                format!("unreadable JSON ({e})"),
                format!("the {MANIFEST_FILE} that `teleop-lab sweep` writes"),
            )
        })?;
        if m.format != FORMAT {
            return Err(InputError::whole(
                path.display().to_string(),
                format!("format {}", m.format),
                format!("format {FORMAT} (written by another version of teleop-lab?)"),
            )
            .into());
        }
        Ok(m)
    }
}

impl SweepSettings {
    /// The first setting in which `self` and `other` differ: (name, self's value, other's).
    pub fn difference(&self, other: &SweepSettings) -> Option<(String, String, String)> {
        let a = serde_json::to_value(self).expect("plain data");
        let b = serde_json::to_value(other).expect("plain data");
        let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else {
            return None;
        };
        a.iter().find_map(|(k, va)| {
            let vb = b.get(k).cloned().unwrap_or(serde_json::Value::Null);
            (*va != vb).then(|| (k.clone(), va.to_string(), vb.to_string()))
        })
    }

    /// The command line that reproduces the sweep (without `--jobs`, `--shard` and `--out`).
    pub fn command_line(&self) -> String {
        let envs: Vec<&str> = self.envs.iter().map(|e| e.spec.as_str()).collect();
        let delays: Vec<String> = self.delays_ms.iter().map(|d| fmt_f64(*d)).collect();
        let mut s = format!(
            "teleop-lab sweep --modes {} --delays-ms {} --seeds {} --seed-base {} --env {} \
             --operator {} --duration-s {} --jitter-ms {}",
            self.modes.join(","),
            delays.join(","),
            self.seeds,
            self.seed_base,
            envs.join(","),
            self.operator,
            fmt_f64(self.duration_s),
            fmt_f64(self.jitter_ms),
        );
        // --gemodel takes the place of --loss (one loss model per direction).
        if !self.netem_options.iter().any(|o| o == "--gemodel") {
            s.push_str(&format!(" --loss {}", fmt_f64(self.loss)));
        }
        for option in &self.netem_options {
            s.push(' ');
            s.push_str(option);
        }
        s.push_str(&format!(" --uplink {}", self.uplink));
        if let Some(c) = &self.compare_uplink {
            s.push_str(&format!(" --compare-uplink {c}"));
        }
        s
    }

    /// The number of trials of the whole sweep: (main, uplink comparison).
    pub fn planned_trials(&self) -> (usize, usize) {
        let grid = self.delays_ms.len() * self.seeds as usize;
        let main = self.envs.len() * self.modes.len() * grid;
        let compare = if self.compare_uplink.is_some() {
            self.envs.len() * grid
        } else {
            0
        };
        (main, compare)
    }

    /// The environment called `name`, if the sweep has one.
    pub fn env(&self, name: &str) -> Option<&EnvInfo> {
        self.envs.iter().find(|e| e.name == name)
    }

    /// The report's notes: settings, how to reproduce, what the detail figures show.
    pub fn notes(&self) -> Vec<String> {
        let envs: Vec<String> = self
            .envs
            .iter()
            .map(|e| {
                if e.spec == e.name {
                    format!("`{}` ({})", e.name, e.kind)
                } else {
                    format!("`{}` ({}, from `{}`)", e.name, e.kind, e.spec)
                }
            })
            .collect();
        let mut settings = format!(
            "Settings: environment {}; operator `{}`; {} s per trial; jitter {} ms and loss {} \
             in each direction; uplink `{}`.",
            envs.join(", "),
            self.operator,
            fmt_f64(self.duration_s),
            fmt_f64(self.jitter_ms),
            fmt_f64(self.loss),
            self.uplink
        );
        if !self.netem_options.is_empty() {
            settings.push_str(&format!(
                " The network's other options (the relay's, over the above): `{}`.",
                self.netem_options.join(" ")
            ));
        }
        if let Some(c) = &self.compare_uplink {
            settings.push_str(&format!(
                " The hc trials were also run with uplink `{c}`: their rows are in \
                 [uplink/results.csv](uplink/results.csv) and [uplink/report.md](uplink/report.md), \
                 and the comparison is judged below."
            ));
        }
        let rep = super::plan::representative_delay(&self.delays_ms);
        vec![
            settings,
            format!("Reproduce with `{}`.", self.command_line()),
            format!(
                "The force–indentation, force–time and parameter figures show seed {} at {} ms, \
                 the swept delay closest to {} ms. Targets are judged on the mean over seeds; a \
                 target whose trials are not in this sweep is marked \"not run\" (neither met \
                 nor missed), its figure saying what to add. Wall-clock times are in `timing.txt`, not here, so \
                 that this report is identical for identical inputs.",
                self.seed_base,
                fmt_f64(rep),
                fmt_f64(super::plan::REPRESENTATIVE_DELAY_MS)
            ),
            format!(
                "Prediction RMSE is scored delay-aware: at a one-way delay D the slave samples of \
                 the operator's palpation phase shifted by D (the slave is there D later), each \
                 matched to the master record searched back max({} s, 2D + {} s) — the \
                 reference of docs/ESTIMATION.md (no shift, {} s) at 0 ms; `teleop-lab analyze \
                 --lookback-s` gives the same look-back offline. Frame: the tissue frame — the \
                 master's stylus position less its position offset (re-indexed at the first \
                 contact, master-core/src/reindex.rs), so master and slave forces are compared \
                 at the same tissue depth; with no offset it is the raw master position. The \
                 first contact is reported apart (results.csv, summary.json: unmodelled_peak_n, \
                 first_contact_peak_n, overshoot_mm, felt_after_s, palpation_surface_error_mm, \
                 palpation_offset_mm, insertion_e_est_max_n).",
                fmt_f64(teleop_control::metrics::prediction::DEFAULT_WINDOW_S),
                fmt_f64(teleop_control::metrics::prediction::DELAY_AWARE_MARGIN_S),
                fmt_f64(teleop_control::metrics::prediction::DEFAULT_WINDOW_S),
            ),
        ]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Settings for tests: two seeds of 60-s palpation trials on an ideal network, the hc
    /// trials compared with a 5 % deadband uplink.
    pub(crate) fn example(envs: Vec<EnvInfo>, modes: &[&str], delays_ms: &[f64]) -> SweepSettings {
        SweepSettings {
            envs,
            modes: modes.iter().map(|m| m.to_string()).collect(),
            delays_ms: delays_ms.to_vec(),
            seeds: 2,
            seed_base: 1,
            operator: "palpation".into(),
            duration_s: 60.0,
            jitter_ms: 0.0,
            loss: 0.0,
            netem_options: Vec::new(),
            uplink: "every".into(),
            compare_uplink: Some("deadband:0.05".into()),
        }
    }

    fn settings() -> SweepSettings {
        let foam = EnvInfo {
            name: "foam".into(),
            spec: "foam".into(),
            kind: "foam".into(),
            pure_hc: false,
            switches: false,
        };
        example(vec![foam], &["hc", "auto"], &[0.0, 300.0])
    }

    #[test]
    fn manifests_round_trip_and_differences_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let m = Manifest {
            format: FORMAT,
            settings: settings(),
            shard: Some(Shard { index: 2, count: 3 }),
            trials: 4,
            uplink_trials: 1,
            git_commit: teleop_build_info::GIT_COMMIT.into(),
            version: teleop_build_info::VERSION.into(),
        };
        m.write(dir.path()).unwrap();
        assert_eq!(Manifest::read(dir.path()).unwrap(), m);
        let mut other = settings();
        other.duration_s = 10.0;
        let (k, a, b) = settings().difference(&other).unwrap();
        assert_eq!(
            (k.as_str(), a.as_str(), b.as_str()),
            ("duration_s", "60.0", "10.0")
        );
        assert_eq!(settings().difference(&settings()), None);
        let e = Manifest::read(&dir.path().join("nope")).unwrap_err();
        assert!(e.to_string().contains("no sweep.json"), "{e}");
        std::fs::write(dir.path().join(MANIFEST_FILE), "{}").unwrap();
        let e = Manifest::read(dir.path()).unwrap_err();
        assert!(e.downcast_ref::<InputError>().is_some(), "{e}");
    }

    #[test]
    fn the_command_line_reproduces_the_settings() {
        assert_eq!(
            settings().command_line(),
            "teleop-lab sweep --modes hc,auto --delays-ms 0,300 --seeds 2 --seed-base 1 \
             --env foam --operator palpation --duration-s 60 --jitter-ms 0 --loss 0 \
             --uplink every --compare-uplink deadband:0.05"
        );
        let notes = settings().notes();
        assert!(notes[2].contains("seed 1 at 300 ms"), "{}", notes[2]);
        // The relay's other options are kept as given; --gemodel replaces --loss.
        let mut s = settings();
        s.netem_options = ["--down-delay-ms", "20", "--gemodel", "0.01,0.25,1,0"]
            .map(String::from)
            .to_vec();
        let line = s.command_line();
        assert!(
            line.contains("--jitter-ms 0 --down-delay-ms 20 --gemodel 0.01,0.25,1,0 --uplink"),
            "{line}"
        );
        assert!(!line.contains("--loss"), "{line}");
        assert!(
            s.notes()[0].contains("`--down-delay-ms 20 --gemodel"),
            "{}",
            s.notes()[0]
        );
        assert_eq!(
            s.difference(&settings()).map(|d| d.0),
            Some("netem_options".to_owned()),
            "shards with other network options are not one sweep"
        );
    }
}
