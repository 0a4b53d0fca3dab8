//! `teleop-lab export`: a station's MCAP recording as the files `teleop-lab run` writes, with
//! the same columns (the rows of [`crate::trial::Records`], filled from the recorded
//! samples), plus the recording's clock samples, safety events and manifest.

use crate::cli::ExportArgs;
use crate::io::{fmt_f64, output};
use crate::mcap_read::{read_station_log, StationLog};
use crate::trial::{params_rows, MasterRow, Records, SlaveRow};
use anyhow::Context;
use std::io::Write;
use std::path::PathBuf;

/// `clock.csv`'s header: the master's clock samples from the heartbeats.
pub const CLOCK_HEADER: &str = "time_s,clock_offset_us,rtt_us";
/// `safety.csv`'s header: the safety events.
pub const SAFETY_HEADER: &str = "time_s,kind,state,detail";

/// s on the station's clock.
fn seconds(t_us: u64) -> f64 {
    t_us as f64 / 1e6
}

/// The recording as the lab's records: master rows (time and the raw stylus position on the
/// master's clock, the recorded energy) or slave rows and the estimator rows, time on the
/// slave's clock. Samples without a finite position, velocity or force are left out, as
/// the record format requires.
pub fn records(log: &StationLog) -> Records {
    let master = log
        .master
        .iter()
        .filter(|s| {
            s.motion.x_mm.is_finite() && s.motion.xdot_mm_s.is_finite() && s.predicted_n.is_finite()
        })
        .map(|s| MasterRow::from_sample(seconds(s.motion.t_us), 0.0, s.energy_mj, s))
        .collect();
    let slave_ok = |s: &&teleop_record::SlaveSample| {
        s.motion.x_mm.is_finite() && s.motion.xdot_mm_s.is_finite() && s.force_n.is_finite()
    };
    let slave = log
        .slave
        .iter()
        .filter(slave_ok)
        .map(|s| SlaveRow::from_sample(seconds(s.motion.t_us), s))
        .collect();
    let params = params_rows(log.slave.iter().map(|s| (seconds(s.motion.t_us), s)));
    Records {
        master,
        slave,
        params,
    }
}

/// `clock.csv`: `time_s,clock_offset_us,rtt_us` (peer clock − this station's, µs; the round
/// trip, µs).
pub fn write_clock(w: &mut dyn Write, log: &StationLog) -> std::io::Result<()> {
    writeln!(w, "{CLOCK_HEADER}")?;
    for (t_us, offset, rtt) in &log.clock {
        writeln!(w, "{},{offset},{rtt}", fmt_f64(seconds(*t_us)))?;
    }
    w.flush()
}

/// A CSV cell: quoted when it holds a comma, a quote or a line break.
fn cell(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// `safety.csv`: `time_s,kind,state,detail`.
pub fn write_safety(w: &mut dyn Write, log: &StationLog) -> std::io::Result<()> {
    writeln!(w, "{SAFETY_HEADER}")?;
    for e in &log.safety {
        writeln!(
            w,
            "{},{},{},{}",
            fmt_f64(seconds(e.t_us)),
            cell(&e.kind),
            cell(&e.state),
            cell(&e.detail)
        )?;
    }
    w.flush()
}

/// The whole command: DIR/master.csv (a master's recording) or DIR/slave.csv and
/// DIR/params.csv (a slave's), with the columns `teleop-lab run` writes; DIR/clock.csv,
/// DIR/safety.csv and DIR/manifest.toml; a one-line JSON summary on stdout.
pub fn main(args: &ExportArgs) -> anyhow::Result<()> {
    let log = read_station_log(&args.mcap)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let records = records(&log);
    let mut files: Vec<PathBuf> = Vec::new();
    let mut write =
        |name: &str, f: &dyn Fn(&mut dyn Write) -> std::io::Result<()>| -> anyhow::Result<()> {
            let path = args.out.join(name);
            f(&mut *output(Some(&path))?)
                .with_context(|| format!("cannot write {}", path.display()))?;
            files.push(path);
            Ok(())
        };
    if log.role == "master" {
        write("master.csv", &|w| records.write_master(w))?;
    } else {
        write("slave.csv", &|w| records.write_slave(w))?;
        write("params.csv", &|w| records.write_params(w))?;
    }
    write("clock.csv", &|w| write_clock(w, &log))?;
    write("safety.csv", &|w| write_safety(w, &log))?;
    let manifest = args.out.join("manifest.toml");
    std::fs::write(&manifest, log.manifest_toml())
        .with_context(|| format!("cannot write {}", manifest.display()))?;
    let samples = log.master.len() + log.slave.len();
    if let Some(why) = &log.stopped_early {
        eprintln!(
            "export: {} is incomplete (the station did not finish it): read up to the last \
             complete chunk ({why})",
            args.mcap.display()
        );
    }
    let csv = args.out.join(format!("{}.csv", log.role));
    println!(
        "{}",
        serde_json::json!({
            "role": log.role,
            "samples": samples,
            "clock_samples": log.clock.len(),
            "safety_events": log.safety.len(),
            "complete": log.stopped_early.is_none(),
            "csv": csv.display().to_string(),
            "files": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "manifest": manifest.display().to_string(),
        })
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_with_commas_or_quotes_are_quoted() {
        assert_eq!(cell("holding"), "holding");
        assert_eq!(cell("a, b"), "\"a, b\"");
        assert_eq!(cell("say \"x\""), "\"say \"\"x\"\"\"");
    }
}
