//! The trial list of a sweep and its shards.
//!
//! A sweep is the grid env × mode × delay × seed, in canonical order (environments by name,
//! modes in [`MODES`](crate::report::MODES) order, delays ascending, seeds ascending), followed
//! by the uplink-comparison trials (env × `hc` × delay × seed) when `--compare-uplink` is given.
//! The list depends only on the sweep's settings — never on the order the lists were typed, the
//! machine or the shard — so `--shard K/N` picks the same trials everywhere: the K-th slice
//! holds the trials whose 0-based index i has i mod N = K − 1 (round-robin, so slices differ in
//! size by at most one and mix modes and delays alike).

use crate::report::order::mode_rank;
use crate::InputError;
use std::fmt;
use teleop_wire::Mode;

/// The delay the detail figures aim for: the sweep's delay closest to it is shown (ms).
pub const REPRESENTATIVE_DELAY_MS: f64 = 300.0;
/// The largest one-way delay a sweep accepts (as `teleop-lab run`), ms: the impairment
/// model's own bound.
pub const MAX_DELAY_MS: f64 = teleop_netem::MAX_DELAY_MS;
/// The most seeds one sweep runs per (env, mode, delay).
pub const MAX_SEEDS: u64 = 100_000;

/// The items of a comma-separated list, trimmed; empty items are an error naming `arg`.
pub fn parse_list<'a>(arg: &str, s: &'a str, what: &str) -> Result<Vec<&'a str>, InputError> {
    let items: Vec<&str> = s.split(',').map(str::trim).collect();
    if items.iter().any(|i| i.is_empty()) {
        return Err(InputError::whole(
            arg,
            format!("`{s}`"),
            format!("a comma-separated list of {what} without empty items"),
        ));
    }
    Ok(items)
}

/// `--modes`: mode names, returned in canonical order; unknown or repeated names are errors.
pub fn parse_modes(arg: &str, s: &str) -> Result<Vec<Mode>, InputError> {
    let names: Vec<&str> = Mode::ALL.iter().map(|m| m.name()).collect();
    let mut modes = Vec::new();
    for item in parse_list(arg, s, "modes")? {
        let mode: Mode = item.parse().map_err(|_| {
            InputError::whole(
                arg,
                format!("the mode `{item}`"),
                format!("one of {}", names.join(", ")),
            )
        })?;
        if modes.contains(&mode) {
            return Err(InputError::whole(
                arg,
                format!("`{item}` twice"),
                "each mode at most once",
            ));
        }
        modes.push(mode);
    }
    modes.sort_by_key(|m| mode_rank(m.name()));
    Ok(modes)
}

/// `--delays-ms`: one-way delays in [0, 60000] ms, returned ascending; repeats are errors.
pub fn parse_delays(arg: &str, s: &str) -> Result<Vec<f64>, InputError> {
    let mut delays: Vec<f64> = Vec::new();
    for item in parse_list(arg, s, "delays in ms")? {
        let d: f64 = item
            .parse()
            .ok()
            .filter(|d: &f64| d.is_finite() && (0.0..=MAX_DELAY_MS).contains(d))
            .ok_or_else(|| {
                InputError::whole(
                    arg,
                    format!("the delay `{item}`"),
                    format!("a one-way delay in [0, {MAX_DELAY_MS}] ms, e.g. `0,100,300`"),
                )
            })?;
        let d = d + 0.0; // -0 is 0
        if delays.contains(&d) {
            return Err(InputError::whole(
                arg,
                format!("the delay `{item}` twice"),
                "each delay at most once",
            ));
        }
        delays.push(d);
    }
    delays.sort_by(f64::total_cmp);
    Ok(delays)
}

/// The seeds `base .. base + count`; `count` must be in 1..=[`MAX_SEEDS`] and the range must
/// fit in u64.
pub fn seed_range(base: u64, count: u64) -> Result<Vec<u64>, InputError> {
    if !(1..=MAX_SEEDS).contains(&count) {
        return Err(InputError::whole(
            "--seeds",
            count.to_string(),
            format!("a number of seeds in 1..={MAX_SEEDS}"),
        ));
    }
    if base.checked_add(count - 1).is_none() {
        return Err(InputError::whole(
            "--seed-base",
            base.to_string(),
            format!("a base such that base + {count} − 1 fits in 64 bits"),
        ));
    }
    Ok((base..=base + (count - 1)).collect())
}

/// One slice of a sweep: the K-th of N (1-based K), as `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// K, 1-based.
    pub index: usize,
    /// N, the number of slices.
    pub count: usize,
}

impl Shard {
    /// The whole sweep: 1/1.
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// Parses `K/N` with 1 ≤ K ≤ N; errors name `arg` and the value.
    pub fn parse(arg: &str, s: &str) -> Result<Shard, InputError> {
        let expected = "K/N with whole numbers 1 ≤ K ≤ N, e.g. `2/4` (the 2nd of 4 slices; \
                        with Slurm: `$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` and --array=1-N)";
        let bad = || InputError::whole(arg, format!("`{s}`"), expected);
        let (k, n) = s.trim().split_once('/').ok_or_else(bad)?;
        let parse = |v: &str| -> Option<usize> {
            let v = v.trim();
            if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            v.parse().ok()
        };
        let (k, n) = (parse(k).ok_or_else(bad)?, parse(n).ok_or_else(bad)?);
        if n == 0 {
            return Err(InputError::whole(
                arg,
                format!("`{s}`"),
                "at least one slice (N ≥ 1)",
            ));
        }
        if k == 0 || k > n {
            return Err(InputError::whole(
                arg,
                format!("`{s}` (slice {k} of {n})"),
                format!("K between 1 and N = {n} (K is 1-based)"),
            ));
        }
        Ok(Shard { index: k, count: n })
    }

    /// Whether the trial at 0-based position `i` of the list belongs to this slice.
    pub fn contains(&self, i: usize) -> bool {
        i % self.count == self.index - 1
    }

    /// Whether this is the whole sweep.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Which uplink policy a trial runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arm {
    /// The sweep's `--uplink` (rows go to `results.csv`).
    Main,
    /// The `--compare-uplink` policy (hc only; rows go to `uplink/results.csv`).
    Compare,
}

/// One trial of the list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSpec {
    /// 0-based position in the whole list (before sharding).
    pub index: usize,
    /// Index into [`Plan::envs`].
    pub env: usize,
    /// Feedback mode.
    pub mode: Mode,
    /// One-way delay, ms.
    pub delay_ms: f64,
    /// Seed.
    pub seed: u64,
    /// Uplink policy.
    pub arm: Arm,
}

/// The grid of a sweep, normalised (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Environment names, sorted and distinct.
    pub envs: Vec<String>,
    /// Modes in canonical order.
    pub modes: Vec<Mode>,
    /// Delays ascending, ms.
    pub delays_ms: Vec<f64>,
    /// Seeds ascending.
    pub seeds: Vec<u64>,
    /// Whether the hc trials are run a second time with the comparison uplink.
    pub compare_uplink: bool,
}

impl Plan {
    /// A plan; sorts and checks the lists (environment names must be distinct).
    pub fn new(
        mut envs: Vec<String>,
        mut modes: Vec<Mode>,
        mut delays_ms: Vec<f64>,
        mut seeds: Vec<u64>,
        compare_uplink: bool,
    ) -> Result<Plan, InputError> {
        envs.sort();
        if let Some(w) = envs.windows(2).find(|w| w[0] == w[1]) {
            return Err(InputError::whole(
                "--env",
                format!("two environments named `{}`", w[0]),
                "distinct environments (a .toml file is named by its file stem)",
            ));
        }
        modes.sort_by_key(|m| mode_rank(m.name()));
        modes.dedup();
        delays_ms.sort_by(f64::total_cmp);
        delays_ms.dedup();
        seeds.sort_unstable();
        seeds.dedup();
        for (arg, empty) in [
            ("--env", envs.is_empty()),
            ("--modes", modes.is_empty()),
            ("--delays-ms", delays_ms.is_empty()),
            ("--seeds", seeds.is_empty()),
        ] {
            if empty {
                return Err(InputError::whole(arg, "nothing", "at least one value"));
            }
        }
        Ok(Plan {
            envs,
            modes,
            delays_ms,
            seeds,
            compare_uplink,
        })
    }

    /// Every trial of the sweep, in list order (see the module docs).
    pub fn trials(&self) -> Vec<TrialSpec> {
        let mut out = Vec::new();
        let mut push = |env: usize, mode: Mode, delay_ms: f64, seed: u64, arm: Arm| {
            out.push(TrialSpec {
                index: out.len(),
                env,
                mode,
                delay_ms,
                seed,
                arm,
            })
        };
        for env in 0..self.envs.len() {
            for &mode in &self.modes {
                for &d in &self.delays_ms {
                    for &s in &self.seeds {
                        push(env, mode, d, s, Arm::Main);
                    }
                }
            }
        }
        if self.compare_uplink {
            for env in 0..self.envs.len() {
                for &d in &self.delays_ms {
                    for &s in &self.seeds {
                        push(env, Mode::Hc, d, s, Arm::Compare);
                    }
                }
            }
        }
        out
    }

    /// The trials of one slice, in list order.
    pub fn shard(&self, shard: Shard) -> Vec<TrialSpec> {
        self.trials()
            .into_iter()
            .filter(|t| shard.contains(t.index))
            .collect()
    }

    /// The delay of the detail figures: the one closest to [`REPRESENTATIVE_DELAY_MS`], the
    /// longer on a tie.
    pub fn representative_delay_ms(&self) -> f64 {
        representative_delay(&self.delays_ms)
    }

    /// Whether `t` is a trial whose records the detail figures show: main arm, the
    /// representative delay, the first seed.
    pub fn is_detail_trial(&self, t: &TrialSpec) -> bool {
        t.arm == Arm::Main
            && t.delay_ms == self.representative_delay_ms()
            && Some(&t.seed) == self.seeds.first()
    }

    /// "hc 300 ms seed 2 on foam" (plus the uplink arm when it is the comparison).
    pub fn label(&self, t: &TrialSpec) -> String {
        let mut s = format!(
            "{} {} ms seed {} on {}",
            t.mode,
            crate::io::fmt_f64(t.delay_ms),
            t.seed,
            self.envs[t.env]
        );
        if t.arm == Arm::Compare {
            s.push_str(" (comparison uplink)");
        }
        s
    }
}

/// The delay of `delays` closest to [`REPRESENTATIVE_DELAY_MS`], the longer on a tie (NaN when
/// `delays` is empty).
pub fn representative_delay(delays: &[f64]) -> f64 {
    let dist = |d: f64| (d - REPRESENTATIVE_DELAY_MS).abs();
    delays.iter().copied().fold(f64::NAN, |best, d| {
        if best.is_nan() || dist(d) < dist(best) || (dist(d) == dist(best) && d > best) {
            d
        } else {
            best
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_into_canonical_order_and_bad_items_are_named() {
        let m = parse_modes("--modes", "auto, hc,direct").unwrap();
        assert_eq!(m, [Mode::Direct, Mode::Hc, Mode::Auto]);
        let d = parse_delays("--delays-ms", "400,0,50.5,-0").unwrap_err();
        assert!(d.to_string().contains("`-0` twice"), "{d}");
        assert_eq!(
            parse_delays("--delays-ms", "400, 0,50.5").unwrap(),
            [0.0, 50.5, 400.0]
        );
        let e = parse_modes("--modes", "hc,foo").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("--modes: found the mode `foo`"), "{msg}");
        assert!(msg.contains("direct, spring, kv, hc, wave, auto"), "{msg}");
        for bad in ["0,abc", "0,,100", "-5", "1e9", "nan", "inf", ""] {
            let e = parse_delays("--delays-ms", bad).unwrap_err();
            assert!(e.to_string().starts_with("--delays-ms: found "), "{e}");
        }
        assert!(parse_modes("--modes", "hc,hc").is_err());
        assert_eq!(seed_range(5, 3).unwrap(), [5, 6, 7]);
        assert!(seed_range(1, 0).is_err());
        assert!(seed_range(u64::MAX, 2).is_err());
        assert_eq!(seed_range(u64::MAX, 1).unwrap(), [u64::MAX]);
    }

    #[test]
    fn shards_parse_and_bad_ones_say_what_is_expected() {
        assert_eq!(
            Shard::parse("--shard", "2/4").unwrap(),
            Shard { index: 2, count: 4 }
        );
        assert_eq!(Shard::parse("--shard", " 1/1 ").unwrap(), Shard::WHOLE);
        for bad in [
            "3/2", "0/2", "2", "a/b", "1/0", "-1/2", "1/2/3", "+1/2", "1.0/2",
        ] {
            let e = Shard::parse("--shard", bad).unwrap_err().to_string();
            assert!(e.starts_with("--shard: found `"), "{bad}: {e}");
            assert!(e.contains(bad.trim()), "{bad}: {e}");
        }
        let e = Shard::parse("--shard", "3/2").unwrap_err().to_string();
        assert!(e.contains("K between 1 and N = 2"), "{e}");
    }

    fn plan(compare: bool) -> Plan {
        Plan::new(
            vec!["tissue".into(), "foam".into()],
            vec![Mode::Hc, Mode::Direct, Mode::Wave],
            vec![2000.0, 0.0, 200.0, 400.0],
            vec![2, 1, 3],
            compare,
        )
        .unwrap()
    }

    #[test]
    fn the_list_is_canonical_and_shards_partition_it_evenly() {
        let p = plan(true);
        let all = p.trials();
        assert_eq!(all.len(), 2 * 3 * 4 * 3 + 2 * 4 * 3);
        assert!(all.iter().enumerate().all(|(i, t)| t.index == i));
        assert_eq!(p.label(&all[0]), "direct 0 ms seed 1 on foam");
        assert_eq!(p.label(&all[1]), "direct 0 ms seed 2 on foam");
        assert_eq!(p.label(&all[3]), "direct 200 ms seed 1 on foam");
        assert_eq!(
            p.label(all.last().unwrap()),
            "hc 2000 ms seed 3 on tissue (comparison uplink)"
        );
        for n in 1..=11 {
            let mut seen = vec![0; all.len()];
            let mut sizes = Vec::new();
            for k in 1..=n {
                let s = p.shard(Shard { index: k, count: n });
                sizes.push(s.len());
                for t in s {
                    seen[t.index] += 1;
                    assert_eq!(t, all[t.index]);
                }
            }
            assert!(
                seen.iter().all(|c| *c == 1),
                "{n} slices cover each trial once"
            );
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 1, "{n}: {sizes:?}");
        }
        assert_eq!(p.trials(), plan(true).trials(), "deterministic");
    }

    #[test]
    fn the_representative_delay_is_the_closest_to_300_ms_longer_on_ties() {
        assert_eq!(representative_delay(&[0.0, 200.0, 400.0, 2000.0]), 400.0);
        assert_eq!(representative_delay(&[0.0, 250.0, 400.0]), 250.0);
        assert_eq!(representative_delay(&[300.0, 2000.0]), 300.0);
        assert_eq!(representative_delay(&[0.0]), 0.0);
        assert!(representative_delay(&[]).is_nan());
        let p = plan(true);
        let detail: Vec<String> = p
            .trials()
            .iter()
            .filter(|t| p.is_detail_trial(t))
            .map(|t| p.label(t))
            .collect();
        assert_eq!(
            detail,
            [
                "direct 400 ms seed 1 on foam",
                "hc 400 ms seed 1 on foam",
                "wave 400 ms seed 1 on foam",
                "direct 400 ms seed 1 on tissue",
                "hc 400 ms seed 1 on tissue",
                "wave 400 ms seed 1 on tissue",
            ]
        );
    }

    #[test]
    fn duplicate_environment_names_are_refused() {
        let e = Plan::new(
            vec!["x".into(), "x".into()],
            vec![Mode::Hc],
            vec![0.0],
            vec![1],
            false,
        )
        .unwrap_err();
        assert!(e.to_string().contains("two environments named `x`"), "{e}");
    }
}
