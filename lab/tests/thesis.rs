//! `teleop-lab thesis`: the thesis's filter finding on a short sine trial, the thesis's numbers
//! verbatim in the tables, deterministic output, and one end-to-end run of the binary.

mod common;

use std::path::Path;
use std::process::Command;
use teleop_control::model::Model;
use teleop_lab::thesis::filter_study::{self, FilterStudy};
use teleop_lab::thesis::forgetting_study;
use teleop_lab::thesis::forgetting_study::{palpation_window, ForgettingStudy};
use teleop_lab::thesis::modes_study::{self, ModesStudy};
use teleop_lab::thesis::tables::{thesis, Table};
use teleop_lab::trial::SlaveRow;

fn short_filter_study() -> FilterStudy {
    filter_study::run(20.0).expect("the sine trial runs")
}

/// The cells of the row of `t` whose first cell is `first`.
fn row<'a>(t: &'a Table, first: &str) -> &'a [String] {
    t.rows
        .iter()
        .find(|r| r[0] == first)
        .unwrap_or_else(|| panic!("{}: no row {first}", t.stem))
}

#[test]
fn filtering_only_velocity_and_force_makes_the_damping_negative_and_coherent_filtering_does_not() {
    let s = short_filter_study();
    assert_eq!(s.cases.len(), 10, "two models × five filter conditions");
    // Column order of Tables 4.3–4.4: unfiltered, 5 Hz PVF, 2 Hz PVF, 5 Hz VF, 2 Hz VF.
    let b = |m, i| s.final_b(m, i);
    assert!(
        b(Model::Kv, 4) < b(Model::Kv, 0),
        "KV: B(2 Hz VF) {} must be below B(unfiltered) {}",
        b(Model::Kv, 4),
        b(Model::Kv, 0)
    );
    assert!(
        b(Model::Kv, 4) < 0.0,
        "KV 2 Hz VF damping is negative (§4.3.2)"
    );
    for m in [Model::Hc, Model::Kv] {
        assert!(
            b(m, 1) >= b(m, 3),
            "{m}: 5 Hz PVF {} ≥ VF {}",
            b(m, 1),
            b(m, 3)
        );
        assert!(
            b(m, 2) >= b(m, 4),
            "{m}: 2 Hz PVF {} ≥ VF {}",
            b(m, 2),
            b(m, 4)
        );
        assert!(
            b(m, 0) > 0.0 && b(m, 2) > 0.0,
            "{m}: unfiltered and PVF damping stay positive"
        );
        for c in s.cases.iter().filter(|c| c.model == m) {
            assert!(c.estimation_rmse_n.is_finite() && c.estimation_rmse_n > 0.0);
            assert!(
                c.optimal.is_some(),
                "{m} {}: optimal solution fitted",
                thesis::FILTERS[c.filter]
            );
        }
    }
    let findings = filter_study::findings(&s);
    let negative = findings
        .iter()
        .find(|f| f.claim.starts_with("kv: filtering only"))
        .expect("the KV negative-damping finding is reported");
    assert_eq!(negative.reproduced, Some(true), "{negative:?}");
}

#[test]
fn the_tables_carry_the_thesis_numbers_verbatim() {
    let s = short_filter_study();
    let t = filter_study::tables(&s);
    // Worked check: Table 4.3's unfiltered row reads … | 0.214 | … | 0.344 | …
    let t43 = &t[0];
    assert_eq!(t43.header[2], "HC thesis");
    for (i, name) in thesis::FILTERS.iter().enumerate() {
        assert_eq!(row(t43, name)[2], thesis::T4_3_HC[i]);
        assert_eq!(row(t43, name)[4], thesis::T4_3_KV[i]);
        assert_eq!(row(&t[1], name)[2], thesis::T4_4_HC[i]);
        assert_eq!(row(&t[1], name)[4], thesis::T4_4_KV[i]);
    }
    assert_eq!(
        [
            row(t43, "Unfiltered")[2].as_str(),
            row(t43, "2 Hz VF")[4].as_str()
        ],
        ["0.214", "0.272"]
    );
    assert_eq!(row(&t[1], "5 Hz PVF")[2], "0.080", "trailing zeros kept");
    assert!(t43.to_markdown().contains("| Unfiltered | "));
    assert!(t43
        .to_csv()
        .starts_with("Filter,HC ours,HC thesis,KV ours,KV thesis,"));
    assert_eq!(
        row(&t[2], "2 Hz VF")[4],
        "≈ −5.9e-3",
        "§4.3.2's B_KV at 2 Hz VF"
    );

    // Chapters 5 and 6: the thesis columns do not depend on our trials.
    let modes = modes_study::tables(&ModesStudy {
        seeds: 1,
        trials: vec![],
    });
    let hc = modes.iter().find(|t| t.stem == "table_5_5_hc").unwrap();
    assert_eq!(
        &row(hc, "Prediction RMSE (N)")[1..4],
        ["0.076", "0.115", "0.103"]
    );
    assert_eq!(&row(hc, "Optimal R²")[1..4], ["0.986", "0.939", "0.944"]);
    let direct = modes.iter().find(|t| t.stem == "table_5_2_direct").unwrap();
    assert_eq!(
        &row(direct, "Max. environmental force (N)")[1..4],
        ["2.58", "3.12", "2.91"]
    );
    let kv = modes.iter().find(|t| t.stem == "table_5_4_kv").unwrap();
    assert_eq!(
        &row(kv, "Estimation RMSE (N)")[1..4],
        ["0.262", "0.448", "0.399"]
    );
    let sum = modes
        .iter()
        .find(|t| t.stem == "table_5_13_prediction_summary")
        .unwrap();
    assert_eq!(row(sum, "direct")[1], "0.60");
    assert_eq!(row(sum, "kv")[1], "not printed");
    assert_eq!(
        row(sum, "kv")[2],
        "0.5300",
        "mean of Table 5.4's 0.356, 0.628, 0.606"
    );

    let f = forgetting_study::tables(&ForgettingStudy {
        seeds: 1,
        trials: vec![],
    });
    let est = &f[0];
    assert_eq!(
        [
            row(est, "adaptive e_max 0.1")[2].as_str(),
            row(est, "static λ 0.995")[4].as_str()
        ],
        ["0.043", "0.500"]
    );
    let pred = &f[1];
    for (i, name) in thesis::FORGETTING.iter().enumerate() {
        assert_eq!(row(pred, name)[2], thesis::T6_3[3].2[i]);
        assert_eq!(row(pred, name)[4], thesis::T6_3[4].2[i]);
        assert_eq!(row(pred, name)[6], thesis::T6_3[5].2[i]);
    }
    assert_eq!(row(pred, "static λ 0.990")[2], "0.100");
}

#[test]
fn palpation_is_found_between_the_insertion_and_the_retraction() {
    // Insert to 6 mm over 6 s, palpate 2 mm strokes at 1 Hz for 10 s, retract over 2 s.
    let mut rows = Vec::new();
    for i in 0..3600 {
        let t = i as f64 * 0.005;
        let x = if t < 6.0 {
            t
        } else if t < 16.0 {
            6.0 - (1.0 - (2.0 * std::f64::consts::PI * (t - 6.0)).cos())
        } else {
            6.0 - 3.0 * (t - 16.0)
        };
        rows.push(SlaveRow {
            time_s: t,
            x_mm: x,
            xdot_mm_s: 0.0,
            force_n: x.max(0.0) * 0.4,
            target_mm: x,
            in_contact: x > 0.0,
            ..Default::default()
        });
    }
    let (from, to) = palpation_window(&rows, (0.005, 17.99)).expect("a palpation phase");
    assert!(
        (from - 6.0).abs() < 0.01,
        "palpation starts at the end of the insertion: {from}"
    );
    assert!(
        (to - 16.0).abs() < 0.01,
        "and ends where the retraction begins: {to}"
    );
    assert!(
        palpation_window(&rows[..1000], (0.0, 5.0)).is_none(),
        "insertion only"
    );
}

fn lab() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_teleop-lab"));
    c.env("TELEOP_NO_PROGRESS", "1");
    c
}

fn run_thesis(dir: &Path) {
    let out = common::ok(&[
        "thesis",
        "--seeds",
        "1",
        "--duration-s",
        "18",
        "--out",
        common::p(dir),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("thesis: 15/15 trials in"), "{err}");
}

#[test]
fn the_binary_writes_thesis_md_tables_and_figures_deterministically() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    std::thread::scope(|s| {
        s.spawn(|| run_thesis(&a));
        s.spawn(|| run_thesis(&b));
    });
    let md = std::fs::read_to_string(a.join("thesis.md")).unwrap();
    assert_eq!(
        md.as_bytes(),
        std::fs::read(b.join("thesis.md")).unwrap(),
        "thesis.md is deterministic for the same arguments"
    );
    for h in [
        "## 1. Filter study",
        "## 2. Feedback modes",
        "## 3. Adaptive against static forgetting",
        "**Table 4.3",
        "**Table 5.5",
        "**Table 6.3 (top)",
        "**In short:**",
    ] {
        assert!(md.contains(h), "thesis.md lacks {h}");
    }
    let mut names: Vec<String> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let svgs: Vec<&String> = names.iter().filter(|n| n.ends_with(".svg")).collect();
    for want in [
        "prediction_rmse_by_mode.svg",
        "filter_kv_vf.svg",
        "filter_hc_pvf.svg",
        "force_indentation_hc_0ms.svg",
        "force_indentation_direct_300ms.svg",
        "forgetting_params_emax_0.1.svg",
        "forgetting_params_static_0.985.svg",
    ] {
        assert!(
            svgs.iter().any(|n| *n == want),
            "missing {want} in {names:?}"
        );
    }
    for n in &names {
        let bytes = std::fs::read(a.join(n)).unwrap();
        assert_eq!(
            bytes,
            std::fs::read(b.join(n)).unwrap(),
            "{n} differs between runs"
        );
        if n.ends_with(".svg") {
            let s = String::from_utf8(bytes).unwrap();
            assert!(
                s.starts_with("<svg ") && s.trim_end().ends_with("</svg>"),
                "{n}"
            );
            assert!(md.contains(&format!("]({n})")), "thesis.md links {n}");
        }
        if n.ends_with(".csv") {
            assert!(md.contains(&format!("({n})")), "thesis.md links {n}");
        }
    }
    assert!(names.iter().filter(|n| n.ends_with(".csv")).count() >= 12);
}

#[test]
fn help_teaches_and_bad_arguments_exit_2() {
    let out = lab().args(["thesis", "--help"]).output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for want in [
        "Tables 4.3-4.4",
        "Table 6.3",
        "--seeds",
        "--duration-s",
        "--out",
        "Examples:",
    ] {
        assert!(help.contains(want), "help lacks {want}:\n{help}");
    }
    let out = lab()
        .args(["thesis", "--out", "x", "--seeds", "0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.starts_with("teleop-lab: error: --seeds: found 0, expected a count in [1, 100]"),
        "{err}"
    );
    let out = lab()
        .args(["thesis", "--out", "x", "--duration-s", "nan"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
