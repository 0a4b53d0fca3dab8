//! `teleop-lab merge`: the shards of one sweep into one report.

use crate::cli::MergeArgs;
use crate::report::{merge_with, read_shards};
use crate::summary::TrialSummary;
use crate::sweep::figures::is_detail_figure;
use crate::sweep::settings::{Manifest, FORMAT};
use crate::sweep::setup::write_prelude;
use crate::sweep::{
    check_out_dir, normalized, report_err, report_extras, timing_text, uplink_extras, TIMING_FILE,
    UPLINK_DIR,
};
use crate::InputError;
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The shards' manifests, checked to be slices of one sweep. Returns the first manifest and
/// the shard numbers (K) missing from the set, if the shards say how many there are.
fn check_manifests(dirs: &[PathBuf]) -> anyhow::Result<(Manifest, Vec<usize>)> {
    let manifests: Vec<Manifest> = dirs
        .iter()
        .map(|d| Manifest::read(d))
        .collect::<anyhow::Result<_>>()?;
    let first = &manifests[0];
    for (dir, m) in dirs.iter().zip(&manifests).skip(1) {
        if let Some((key, a, b)) = first.settings.difference(&m.settings) {
            return Err(InputError::whole(
                dir.display().to_string(),
                format!("{key} = {b}"),
                format!(
                    "{key} = {a} as in {}: the shards of one sweep share every setting but \
                     --shard, --jobs and --out",
                    dirs[0].display()
                ),
            )
            .into());
        }
    }
    let mut by_k: BTreeMap<usize, &Path> = BTreeMap::new();
    let mut count = None;
    for (dir, m) in dirs.iter().zip(&manifests) {
        let Some(shard) = m.shard else {
            if dirs.len() > 1 {
                return Err(InputError::whole(
                    dir.display().to_string(),
                    "a whole sweep (run without --shard) or a merge",
                    "slices of one sweep, each run with its own --shard K/N",
                )
                .into());
            }
            continue;
        };
        match count {
            None => count = Some((shard.count, dir.as_path())),
            Some((n, first_dir)) if n != shard.count => {
                return Err(InputError::whole(
                    dir.display().to_string(),
                    format!("shard {shard}"),
                    format!(
                        "a slice of {n} like {} (shard {}/{n}): slices of different splits overlap",
                        first_dir.display(),
                        manifests[dirs.iter().position(|d| d == first_dir).unwrap_or(0)]
                            .shard
                            .map_or(0, |s| s.index)
                    ),
                )
                .into())
            }
            Some(_) => {}
        }
        if let Some(other) = by_k.insert(shard.index, dir) {
            return Err(InputError::whole(
                dir.display().to_string(),
                format!("shard {shard} again"),
                format!("each slice once ({} is shard {shard} too)", other.display()),
            )
            .into());
        }
    }
    let missing = match count {
        Some((n, _)) => (1..=n).filter(|k| !by_k.contains_key(k)).collect(),
        None => Vec::new(),
    };
    Ok((first.clone(), missing))
}

/// The detail figures of every shard (name, bytes); the same figure from two shards must be
/// byte-identical.
fn detail_figures(dirs: &[PathBuf]) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let mut figures: BTreeMap<String, (Vec<u8>, PathBuf)> = BTreeMap::new();
    for dir in dirs {
        let list =
            std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?;
        let mut names: Vec<String> = Vec::new();
        for entry in list {
            let entry = entry.with_context(|| format!("cannot list {}", dir.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if is_detail_figure(&name) && entry.file_type().is_ok_and(|t| t.is_file()) {
                names.push(name);
            }
        }
        names.sort();
        for name in names {
            let path = dir.join(&name);
            let bytes =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            if let Some((old, from)) = figures.get(&name) {
                if *old != bytes {
                    return Err(InputError::whole(
                        path.display().to_string(),
                        "a figure that differs from the one of the same name in another shard",
                        format!("the same bytes as {}", from.join(&name).display()),
                    )
                    .into());
                }
                continue;
            }
            figures.insert(name, (bytes, dir.clone()));
        }
    }
    Ok(figures.into_iter().map(|(n, (b, _))| (n, b)).collect())
}

/// The whole command.
pub fn main(args: &MergeArgs) -> anyhow::Result<()> {
    let out = normalized(&args.out);
    if let Some(d) = args.dirs.iter().find(|d| normalized(d) == out) {
        return Err(InputError::whole(
            "--out",
            format!("`{}`, which is also a shard to merge", d.display()),
            "a folder other than the shards",
        )
        .into());
    }
    check_out_dir("--out", &args.out)?;
    let (first, missing) = check_manifests(&args.dirs)?;
    let settings = first.settings;
    let rows: Vec<TrialSummary> = read_shards(&args.dirs).map_err(report_err)?;
    let uplink_dirs: Vec<PathBuf> = args.dirs.iter().map(|d| d.join(UPLINK_DIR)).collect();
    let uplink_rows: Vec<TrialSummary> = if settings.compare_uplink.is_some() {
        read_shards(&uplink_dirs).map_err(report_err)?
    } else {
        Vec::new()
    };
    let figures = detail_figures(&args.dirs)?;
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().map(usize::to_string).collect();
        eprintln!(
            "merge: warning: shard{} {} missing; the report's coverage lists the absent trials",
            if missing.len() == 1 { "" } else { "s" },
            list.join(", ")
        );
    }
    let manifest = Manifest {
        format: FORMAT,
        settings,
        shard: None,
        trials: rows.len(),
        uplink_trials: uplink_rows.len(),
        git_commit: teleop_build_info::GIT_COMMIT.into(),
        version: teleop_build_info::VERSION.into(),
    };
    // Everything is read and checked: only now is --out touched.
    write_prelude(&args.out, &manifest, &[], &figures)?;
    let settings = &manifest.settings;
    if settings.compare_uplink.is_some() {
        merge_with(&uplink_dirs, &args.out.join(UPLINK_DIR), |_| {
            uplink_extras(settings)
        })
        .map_err(report_err)?;
    }
    merge_with(&args.dirs, &args.out, |merged| {
        report_extras(settings, merged, &uplink_rows)
    })
    .map_err(report_err)?;
    let all: Vec<TrialSummary> = rows.iter().chain(&uplink_rows).cloned().collect();
    let scope = format!(
        "{} trials from {} folder{}",
        all.len(),
        args.dirs.len(),
        if args.dirs.len() == 1 { "" } else { "s" }
    );
    let (text, line) = timing_text(&scope, &all, None);
    let path = args.out.join(TIMING_FILE);
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    eprintln!("{line}");
    eprintln!(
        "wrote {}/{{results.csv,report.md,*.svg,sweep.json,timing.txt}}",
        args.out.display()
    );
    Ok(())
}
