//! The sweep's acceptance targets, judged from the rows that exist.
//!
//! Every target is always listed. One whose trials are not in the rows is marked "not run"
//! (neither met nor missed) with a figure that starts "not measured in this sweep" and says
//! what to add — a target is never hidden, and never passed without a measurement. Figures are means over seeds.
//!
//! | target | rows |
//! |---|---|
//! | hc and auto prediction RMSE ≤ 0.05 N at 300 ms on `foam` | palpation operator |
//! | hc and auto prediction RMSE ≤ 0.04 N at 300 ms on a pure Hunt-Crossley env (`tissue`) | palpation |
//! | hc RMSE at 2000 ms ≤ 1.2 × hc RMSE at 0 ms, per env | palpation |
//! | hc < spring < direct in mean RMSE at 300 ms, per env | palpation |
//! | passivity min E(t) ≥ −0.05 mJ in every trial of hc, kv, wave, auto | any operator |
//! | comparison deadband uplink: ≥ 90 % fewer packets than `every`, per env, every delay | palpation |
//! | … at ≤ 10 % higher prediction RMSE, per env, every delay | palpation |

use super::settings::SweepSettings;
use crate::io::fmt_f64;
use crate::report::markdown::{fmt_sig, mean_std};
use crate::report::stats::Stats;
use crate::report::TargetCheck;
use crate::summary::TrialSummary;

/// The delay of the RMSE targets, ms.
pub const TARGET_DELAY_MS: f64 = 300.0;
/// RMSE bound on `foam`, N.
pub const FOAM_RMSE_N: f64 = 0.05;
/// RMSE bound on a pure Hunt-Crossley environment, N.
pub const PURE_HC_RMSE_N: f64 = 0.04;
/// The long and short delays of the delay-robustness target, ms.
pub const ROBUST_DELAYS_MS: (f64, f64) = (2000.0, 0.0);
/// The allowed growth of hc's RMSE from 0 to 2000 ms.
pub const ROBUST_RATIO: f64 = 1.2;
/// How far below zero E(t) may dip in a passive trial, mJ: a third of an encoder count's work at
/// 3 N (docs/ARCHITECTURE.md), what the master's energy tank cannot see (issue 14).
pub const PASSIVITY_TOL_MJ: f64 = 0.05;
/// The modes that must be passive.
pub const PASSIVE_MODES: [&str; 4] = ["hc", "kv", "wave", "auto"];
/// Required packet reduction of the deadband uplink (fraction).
pub const UPLINK_REDUCTION: f64 = 0.90;
/// Allowed RMSE increase of the deadband uplink (fraction).
pub const UPLINK_RMSE_INCREASE: f64 = 0.10;

const NOT_MEASURED: &str = "not measured in this sweep";

/// All targets for `rows` (the main trials) and `uplink_rows` (the comparison trials).
pub fn targets(
    settings: &SweepSettings,
    rows: &[TrialSummary],
    uplink_rows: &[TrialSummary],
) -> Vec<TargetCheck> {
    let palpation = settings.operator == "palpation";
    let mut out = Vec::new();
    let gate = |name: String, target: String| -> Option<TargetCheck> {
        (!palpation).then(|| {
            not_measured(
                name,
                target,
                &format!(
                    "operator `{}`; the target is defined for --operator palpation",
                    settings.operator
                ),
            )
        })
    };
    let envs = env_names(rows);

    // Prediction RMSE at 300 ms on foam and on pure HC environments.
    let pure_hc: Vec<&str> = envs
        .iter()
        .copied()
        .filter(|e| settings.env(e).is_some_and(|i| i.pure_hc))
        .collect();
    for mode in ["hc", "auto"] {
        let target = format!("≤ {FOAM_RMSE_N} N");
        let name = format!("{mode} prediction RMSE at 300 ms, `foam`");
        out.push(gate(name.clone(), target.clone()).unwrap_or_else(|| {
            rmse_bound(rows, name, target, "foam", mode, FOAM_RMSE_N, "--env foam")
        }));
        let target = format!("≤ {PURE_HC_RMSE_N} N");
        if pure_hc.is_empty() {
            let name = format!("{mode} prediction RMSE at 300 ms, pure Hunt-Crossley env");
            out.push(gate(name.clone(), target.clone()).unwrap_or_else(|| {
                not_measured(
                    name,
                    target.clone(),
                    "no pure Hunt-Crossley environment (add --env tissue)",
                )
            }));
        }
        for env in &pure_hc {
            let name = format!("{mode} prediction RMSE at 300 ms, `{env}` (pure Hunt-Crossley)");
            let check = gate(name.clone(), target.clone()).unwrap_or_else(|| {
                rmse_bound(rows, name, target.clone(), env, mode, PURE_HC_RMSE_N, "")
            });
            out.push(check);
        }
    }

    // Delay robustness and the ordering, per environment.
    let per_env: Vec<&str> = if envs.is_empty() { vec![""] } else { envs };
    for env in &per_env {
        let (long, short) = ROBUST_DELAYS_MS;
        let name = format!(
            "hc prediction RMSE at {} ms vs {} ms{}",
            fmt_f64(long),
            fmt_f64(short),
            env_suffix(env)
        );
        let target = format!("≤ {ROBUST_RATIO} × RMSE at {} ms", fmt_f64(short));
        out.push(
            gate(name.clone(), target.clone())
                .unwrap_or_else(|| robustness(rows, name, target, env)),
        );

        let name = format!(
            "ordering hc < spring < direct, mean RMSE at 300 ms{}",
            env_suffix(env)
        );
        let target = "hc < spring < direct".to_string();
        out.push(
            gate(name.clone(), target.clone()).unwrap_or_else(|| ordering(rows, name, target, env)),
        );
    }

    // Passivity, any operator, every delay and environment.
    for mode in PASSIVE_MODES {
        out.push(passivity(rows, mode));
    }

    // The deadband uplink against the every-sample uplink.
    out.extend(uplink_targets(settings, rows, uplink_rows, palpation));
    out
}

fn env_names(rows: &[TrialSummary]) -> Vec<&str> {
    let mut v: Vec<&str> = rows.iter().map(|t| t.env.as_str()).collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn env_suffix(env: &str) -> String {
    if env.is_empty() {
        String::new()
    } else {
        format!(", `{env}`")
    }
}

fn not_measured(name: String, target: String, why: &str) -> TargetCheck {
    TargetCheck {
        name: format!("{name} — not measured"),
        figure: format!("{NOT_MEASURED}: {why}"),
        target,
        met: false,
        not_run: true,
    }
}

/// The statistics of `prediction_rmse_palpation_n` over the rows of (env, mode, delay), or why there are
/// none.
fn rmse_at(rows: &[TrialSummary], env: &str, mode: &str, delay: f64) -> Result<Stats, String> {
    metric_at(rows, env, mode, delay, |t| t.prediction_rmse_palpation_n)
}

fn metric_at(
    rows: &[TrialSummary],
    env: &str,
    mode: &str,
    delay: f64,
    f: impl Fn(&TrialSummary) -> f64,
) -> Result<Stats, String> {
    if !rows.iter().any(|t| t.env == env) {
        return Err(format!("no `{env}` trials"));
    }
    if !rows.iter().any(|t| t.env == env && t.mode == mode) {
        return Err(format!(
            "no `{mode}` trials on `{env}` (add {mode} to --modes)"
        ));
    }
    let cell: Vec<f64> = rows
        .iter()
        .filter(|t| t.env == env && t.mode == mode && t.delay_ms == delay)
        .map(f)
        .collect();
    if cell.is_empty() {
        return Err(format!(
            "no {} ms `{mode}` trials on `{env}` (add {} to --delays-ms)",
            fmt_f64(delay),
            fmt_f64(delay)
        ));
    }
    Ok(Stats::of(cell))
}

fn n_figure(s: &Stats, unit: &str) -> String {
    let seeds = if s.n == 1 {
        "1 seed".to_string()
    } else {
        format!("{} seeds", s.n)
    };
    format!("{} {unit} ({seeds})", mean_std(s))
}

fn rmse_bound(
    rows: &[TrialSummary],
    name: String,
    target: String,
    env: &str,
    mode: &str,
    bound: f64,
    hint: &str,
) -> TargetCheck {
    match rmse_at(rows, env, mode, TARGET_DELAY_MS) {
        Err(why) => {
            let why = if hint.is_empty() || rows.iter().any(|t| t.env == env) {
                why
            } else {
                format!("{why} (add {hint})")
            };
            not_measured(name, target, &why)
        }
        Ok(s) => TargetCheck {
            name,
            figure: n_figure(&s, "N"),
            target,
            met: s.finite > 0 && s.mean <= bound,
            not_run: false,
        },
    }
}

fn robustness(rows: &[TrialSummary], name: String, target: String, env: &str) -> TargetCheck {
    let (long, short) = ROBUST_DELAYS_MS;
    let (a, b) = match (
        rmse_at(rows, env, "hc", long),
        rmse_at(rows, env, "hc", short),
    ) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(why), _) | (_, Err(why)) => return not_measured(name, target, &why),
    };
    let ratio = a.mean / b.mean;
    let figure = format!(
        "×{} ({} N at {} ms, {} N at {} ms)",
        fmt_sig(ratio, 3),
        fmt_sig(a.mean, 3),
        fmt_f64(long),
        fmt_sig(b.mean, 3),
        fmt_f64(short)
    );
    TargetCheck {
        name,
        figure,
        target,
        met: a.finite > 0 && b.finite > 0 && a.mean <= ROBUST_RATIO * b.mean,
        not_run: false,
    }
}

fn ordering(rows: &[TrialSummary], name: String, target: String, env: &str) -> TargetCheck {
    let mut means = Vec::new();
    for mode in ["hc", "spring", "direct"] {
        match rmse_at(rows, env, mode, TARGET_DELAY_MS) {
            Ok(s) => means.push((mode, s.mean)),
            Err(why) => return not_measured(name, target, &why),
        }
    }
    let rel = |a: f64, b: f64| if a < b { "<" } else { "≥" };
    let figure = format!(
        "{} {} {} {} {} {} {} {} N",
        means[0].0,
        fmt_sig(means[0].1, 3),
        rel(means[0].1, means[1].1),
        means[1].0,
        fmt_sig(means[1].1, 3),
        rel(means[1].1, means[2].1),
        means[2].0,
        fmt_sig(means[2].1, 3),
    );
    TargetCheck {
        name,
        figure,
        target,
        met: means[0].1 < means[1].1 && means[1].1 < means[2].1,
        not_run: false,
    }
}

fn passivity(rows: &[TrialSummary], mode: &str) -> TargetCheck {
    let name = format!("{mode} passive in every trial (passivity min E(t))");
    let target = format!("≥ -{PASSIVITY_TOL_MJ} mJ");
    let trials: Vec<&TrialSummary> = rows.iter().filter(|t| t.mode == mode).collect();
    if trials.is_empty() {
        return not_measured(
            name,
            target,
            &format!("no `{mode}` trials (add {mode} to --modes)"),
        );
    }
    let failing =
        |t: &&&TrialSummary| t.passivity_min_mj.is_nan() || t.passivity_min_mj < -PASSIVITY_TOL_MJ;
    let bad = trials.iter().filter(failing).count();
    // The worst trial: NaN counts as worst (it cannot be shown passive).
    let worst = trials
        .iter()
        .min_by(|a, b| {
            let key = |t: &TrialSummary| {
                if t.passivity_min_mj.is_nan() {
                    f64::NEG_INFINITY
                } else {
                    t.passivity_min_mj
                }
            };
            key(a).total_cmp(&key(b))
        })
        .expect("not empty");
    let figure = format!(
        "min {} mJ (`{}`, {} ms, seed {}); {bad} of {} trials below",
        fmt_sig(worst.passivity_min_mj, 4),
        worst.env,
        fmt_f64(worst.delay_ms),
        worst.seed,
        trials.len()
    );
    TargetCheck {
        name,
        figure,
        target,
        met: bad == 0,
        not_run: false,
    }
}

/// Per delay: (delay, mean over paired seeds of the comparison value, of the baseline value).
type Paired = Vec<(f64, f64, f64)>;

fn paired(
    rows: &[TrialSummary],
    uplink_rows: &[TrialSummary],
    env: &str,
    f: impl Fn(&TrialSummary) -> f64,
) -> Paired {
    let mut delays: Vec<f64> = uplink_rows
        .iter()
        .filter(|t| t.env == env && t.mode == "hc")
        .map(|t| t.delay_ms)
        .collect();
    delays.sort_by(f64::total_cmp);
    delays.dedup();
    let mut out = Vec::new();
    for d in delays {
        let mut cmp = Vec::new();
        let mut base = Vec::new();
        for u in uplink_rows
            .iter()
            .filter(|t| t.env == env && t.mode == "hc" && t.delay_ms == d)
        {
            if let Some(b) = rows
                .iter()
                .find(|t| t.env == env && t.mode == "hc" && t.delay_ms == d && t.seed == u.seed)
            {
                cmp.push(f(u));
                base.push(f(b));
            }
        }
        if !cmp.is_empty() {
            out.push((d, Stats::of(cmp).mean, Stats::of(base).mean));
        }
    }
    out
}

fn uplink_targets(
    settings: &SweepSettings,
    rows: &[TrialSummary],
    uplink_rows: &[TrialSummary],
    palpation: bool,
) -> Vec<TargetCheck> {
    let policy = settings.compare_uplink.as_deref().unwrap_or("deadband");
    let packets_name = |env: &str| {
        format!(
            "`{policy}` uplink packets vs `every`, hc{}",
            env_suffix(env)
        )
    };
    let rmse_name = |env: &str| {
        format!(
            "`{policy}` uplink prediction RMSE vs `every`, hc{}",
            env_suffix(env)
        )
    };
    let packets_target = format!("≥ {:.0} % fewer at every delay", UPLINK_REDUCTION * 100.0);
    let rmse_target = format!(
        "≤ {:.0} % higher at every delay",
        UPLINK_RMSE_INCREASE * 100.0
    );
    let why = if settings.compare_uplink.is_none() {
        Some("no comparison trials (add --compare-uplink deadband:R)".to_string())
    } else if settings.uplink != "every" {
        Some(format!(
            "the main trials' uplink is `{}`, the baseline must be `every`",
            settings.uplink
        ))
    } else if !palpation {
        Some(format!(
            "operator `{}`; the target is defined for --operator palpation",
            settings.operator
        ))
    } else {
        None
    };
    let envs = env_names(uplink_rows);
    if let Some(why) = why.or_else(|| envs.is_empty().then(|| "no comparison trials".to_string())) {
        return vec![
            not_measured(packets_name(""), packets_target, &why),
            not_measured(rmse_name(""), rmse_target, &why),
        ];
    }
    let mut out = Vec::new();
    for env in envs {
        let pk = paired(rows, uplink_rows, env, |t| t.uplink_packets_per_s);
        let rm = paired(rows, uplink_rows, env, |t| t.prediction_rmse_palpation_n);
        if pk.is_empty() {
            let why = format!("no `every` hc trials on `{env}` to pair the comparison with");
            out.push(not_measured(
                packets_name(env),
                packets_target.clone(),
                &why,
            ));
            out.push(not_measured(rmse_name(env), rmse_target.clone(), &why));
            continue;
        }
        // Packets: the smallest reduction over the delays.
        let red = |(_, c, b): &(f64, f64, f64)| 1.0 - c / b;
        let worst = pk
            .iter()
            .min_by(|a, b| nan_low(red(a)).total_cmp(&nan_low(red(b))))
            .expect("not empty");
        out.push(TargetCheck {
            name: packets_name(env),
            figure: format!(
                "{} % fewer at worst ({} ms: {} vs {} packets/s; {} delays)",
                fmt_sig(red(worst) * 100.0, 3),
                fmt_f64(worst.0),
                fmt_sig(worst.1, 4),
                fmt_sig(worst.2, 4),
                pk.len()
            ),
            target: packets_target.clone(),
            met: pk.iter().all(|p| red(p) >= UPLINK_REDUCTION),
            not_run: false,
        });
        // RMSE: the largest increase over the delays.
        let inc = |(_, c, b): &(f64, f64, f64)| c / b - 1.0;
        let worst = rm
            .iter()
            .max_by(|a, b| nan_high(inc(a)).total_cmp(&nan_high(inc(b))))
            .expect("not empty");
        out.push(TargetCheck {
            name: rmse_name(env),
            figure: format!(
                "{}{} % at worst ({} ms: {} vs {} N; {} delays)",
                if inc(worst) >= 0.0 { "+" } else { "" },
                fmt_sig(inc(worst) * 100.0, 3),
                fmt_f64(worst.0),
                fmt_sig(worst.1, 3),
                fmt_sig(worst.2, 3),
                rm.len()
            ),
            target: rmse_target.clone(),
            met: rm.iter().all(|p| inc(p) <= UPLINK_RMSE_INCREASE),
            not_run: false,
        });
    }
    out
}

fn nan_low(v: f64) -> f64 {
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v
    }
}

fn nan_high(v: f64) -> f64 {
    if v.is_nan() {
        f64::INFINITY
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::settings::EnvInfo;

    fn info(name: &str, pure_hc: bool) -> EnvInfo {
        EnvInfo {
            name: name.into(),
            spec: name.into(),
            kind: if pure_hc { "hc" } else { "foam" }.into(),
            pure_hc,
            switches: false,
        }
    }

    fn settings() -> SweepSettings {
        crate::sweep::settings::tests::example(
            vec![info("foam", false), info("tissue", true)],
            &["direct", "spring", "hc", "auto"],
            &[0.0, 300.0, 2000.0],
        )
    }

    fn row(env: &str, mode: &str, delay_ms: f64, seed: u64, rmse: f64) -> TrialSummary {
        TrialSummary {
            mode: mode.into(),
            delay_ms,
            seed,
            env: env.into(),
            prediction_rmse_palpation_n: rmse,
            prediction_bias_palpation_n: 0.5 * rmse,
            prediction_rmse_all_n: 2.0 * rmse,
            estimation_rmse_n: 0.05,
            max_force_n: 2.9,
            rms_speed_mm_s: 10.0,
            energy_absorbed_mj: 5.0,
            passivity_min_mj: 0.0,
            uplink_packets_per_s: 200.0,
            first_contact: crate::report::testutil::first_contact(seed as f64),
            wall_ms: 80.0,
        }
    }

    fn grid() -> Vec<TrialSummary> {
        let mut v = Vec::new();
        for env in ["foam", "tissue"] {
            for (mode, base) in [
                ("direct", 1.0),
                ("spring", 0.2),
                ("hc", 0.03),
                ("auto", 0.035),
            ] {
                for d in [0.0, 300.0, 2000.0] {
                    for s in [1, 2] {
                        v.push(row(env, mode, d, s, base + d * 1e-6 + s as f64 * 1e-3));
                    }
                }
            }
        }
        v
    }

    fn uplink(rows: &[TrialSummary], packets: f64, rmse_factor: f64) -> Vec<TrialSummary> {
        rows.iter()
            .filter(|t| t.mode == "hc")
            .map(|t| TrialSummary {
                uplink_packets_per_s: packets,
                prediction_rmse_palpation_n: t.prediction_rmse_palpation_n * rmse_factor,
                ..t.clone()
            })
            .collect()
    }

    fn find<'a>(t: &'a [TargetCheck], name: &str) -> &'a TargetCheck {
        t.iter().find(|c| c.name == name).unwrap_or_else(|| {
            panic!(
                "no {name:?} in {:#?}",
                t.iter().map(|c| &c.name).collect::<Vec<_>>()
            )
        })
    }

    #[test]
    fn a_good_sweep_meets_every_target() {
        let rows = grid();
        let t = targets(&settings(), &rows, &uplink(&rows, 15.0, 1.05));
        let missed: Vec<_> = t.iter().filter(|c| !c.met).collect();
        // kv and wave are not in the rows: their passivity is not measured.
        let names: Vec<&str> = missed.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "kv passive in every trial (passivity min E(t)) — not measured",
                "wave passive in every trial (passivity min E(t)) — not measured",
            ]
        );
        let c = find(&t, "hc prediction RMSE at 300 ms, `foam`");
        assert_eq!(c.figure, "0.03180 ± 0.00071 N (2 seeds)");
        assert_eq!(c.target, "≤ 0.05 N");
        let c = find(
            &t,
            "auto prediction RMSE at 300 ms, `tissue` (pure Hunt-Crossley)",
        );
        assert!(c.met && c.target == "≤ 0.04 N", "{c:?}");
        let c = find(
            &t,
            "ordering hc < spring < direct, mean RMSE at 300 ms, `foam`",
        );
        assert_eq!(c.figure, "hc 0.0318 < spring 0.202 < direct 1.00 N");
        let c = find(
            &t,
            "`deadband:0.05` uplink packets vs `every`, hc, `tissue`",
        );
        assert!(c.met, "{c:?}");
        assert!(
            c.figure.starts_with("92.5 % fewer at worst"),
            "{}",
            c.figure
        );
        let c = find(
            &t,
            "`deadband:0.05` uplink prediction RMSE vs `every`, hc, `foam`",
        );
        assert!(c.met && c.figure.starts_with("+5.00 % at worst"), "{c:?}");
    }

    #[test]
    fn misses_are_reported_with_their_figures() {
        let mut rows = grid();
        for r in rows.iter_mut().filter(|r| r.env == "foam") {
            if r.mode == "hc" && r.delay_ms == 300.0 {
                r.prediction_rmse_palpation_n = 0.3; // above spring, above 0.05
            }
            if r.mode == "hc" && r.delay_ms == 2000.0 {
                r.prediction_rmse_palpation_n = 0.1; // > 1.2 × 0.03
            }
            if r.mode == "auto" && r.delay_ms == 2000.0 && r.seed == 2 {
                r.passivity_min_mj = -2.5;
            }
            if r.mode == "hc" && r.delay_ms == 0.0 && r.seed == 1 {
                r.passivity_min_mj = f64::NAN;
            }
        }
        let t = targets(&settings(), &rows, &uplink(&rows, 40.0, 1.2));
        for name in [
            "hc prediction RMSE at 300 ms, `foam`",
            "hc prediction RMSE at 2000 ms vs 0 ms, `foam`",
            "ordering hc < spring < direct, mean RMSE at 300 ms, `foam`",
            "auto passive in every trial (passivity min E(t))",
            "hc passive in every trial (passivity min E(t))",
            "`deadband:0.05` uplink packets vs `every`, hc, `foam`",
            "`deadband:0.05` uplink prediction RMSE vs `every`, hc, `foam`",
        ] {
            assert!(!find(&t, name).met, "{name} should be missed");
        }
        assert!(find(&t, "hc prediction RMSE at 2000 ms vs 0 ms, `tissue`").met);
        let c = find(&t, "auto passive in every trial (passivity min E(t))");
        assert_eq!(
            c.figure,
            "min -2.500 mJ (`foam`, 2000 ms, seed 2); 1 of 12 trials below"
        );
        let c = find(&t, "hc passive in every trial (passivity min E(t))");
        assert!(
            c.figure
                .starts_with("min nan mJ (`foam`, 0 ms, seed 1); 1 of 12"),
            "{}",
            c.figure
        );
        let c = find(
            &t,
            "ordering hc < spring < direct, mean RMSE at 300 ms, `foam`",
        );
        assert_eq!(c.figure, "hc 0.300 ≥ spring 0.202 < direct 1.00 N");
        let c = find(&t, "hc prediction RMSE at 2000 ms vs 0 ms, `foam`");
        assert_eq!(c.figure, "×3.17 (0.100 N at 2000 ms, 0.0315 N at 0 ms)");
    }

    #[test]
    fn absent_rows_are_not_measured_and_say_what_to_add() {
        let rows: Vec<TrialSummary> = grid()
            .into_iter()
            .filter(|r| r.env == "foam" && r.delay_ms != 300.0 && r.mode != "spring")
            .collect();
        let mut s = settings();
        s.compare_uplink = None;
        let t = targets(&s, &rows, &[]);
        assert_eq!(t.len(), 2 + 2 + 2 + 4 + 2);
        let c = find(&t, "hc prediction RMSE at 300 ms, `foam` — not measured");
        assert!(!c.met);
        assert_eq!(
            c.figure,
            "not measured in this sweep: no 300 ms `hc` trials on `foam` (add 300 to --delays-ms)"
        );
        let c = find(
            &t,
            "auto prediction RMSE at 300 ms, pure Hunt-Crossley env — not measured",
        );
        assert!(c.figure.ends_with("(add --env tissue)"), "{}", c.figure);
        let c = find(
            &t,
            "ordering hc < spring < direct, mean RMSE at 300 ms, `foam` — not measured",
        );
        assert!(c.figure.contains("no 300 ms"), "{}", c.figure);
        let c = find(
            &t,
            "`deadband` uplink packets vs `every`, hc — not measured",
        );
        assert!(
            c.figure.ends_with("(add --compare-uplink deadband:R)"),
            "{}",
            c.figure
        );
        assert!(find(&t, "hc prediction RMSE at 2000 ms vs 0 ms, `foam`").met);

        // No rows at all: still every target, none met.
        let t = targets(&settings(), &[], &[]);
        assert!(
            t.iter()
                .all(|c| !c.met && c.figure.starts_with(NOT_MEASURED)),
            "{t:#?}"
        );

        // Another operator: the RMSE targets are not judged, passivity is.
        let mut s = settings();
        s.operator = "sine".into();
        let t = targets(&s, &grid(), &[]);
        let c = find(&t, "hc prediction RMSE at 300 ms, `foam` — not measured");
        assert!(c.figure.contains("operator `sine`"), "{}", c.figure);
        assert!(find(&t, "hc passive in every trial (passivity min E(t))").met);
    }
}
