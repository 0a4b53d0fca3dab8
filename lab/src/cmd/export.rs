//! `teleop-lab export`: a station's MCAP recording as the record CSV and its manifest.

use crate::cli::ExportArgs;
use crate::io::{fmt_f64, output};
use crate::mcap_read::{read_station_log, StationLog};
use anyhow::Context;
use std::io::Write;

/// `master.csv`: the record format (time on the master's clock, raw stylus position, the
/// predicted force), then `rendered_n,blend_hc,fade,mode`.
pub fn write_master(w: &mut dyn Write, log: &StationLog) -> std::io::Result<()> {
    writeln!(
        w,
        "time_s,x_mm,xdot_mm_s,force_n,rendered_n,blend_hc,fade,mode"
    )?;
    for s in &log.master {
        if !(s.motion.x_mm.is_finite()
            && s.motion.xdot_mm_s.is_finite()
            && s.predicted_n.is_finite())
        {
            continue;
        }
        writeln!(
            w,
            "{},{},{},{},{},{},{},{}",
            fmt_f64(s.motion.t_us as f64 / 1e6),
            fmt_f64(s.motion.x_mm),
            fmt_f64(s.motion.xdot_mm_s),
            fmt_f64(s.predicted_n),
            fmt_f64(s.rendered_n),
            fmt_f64(s.blend_hc),
            fmt_f64(s.fade),
            s.mode
        )?;
    }
    w.flush()
}

/// `slave.csv`: the record format (time on the slave's clock, penetration below the true
/// surface, the measured force), then
/// `target_mm,in_contact,k,b,n,lambda,e_est_n,confidence,surface_mm`.
pub fn write_slave(w: &mut dyn Write, log: &StationLog) -> std::io::Result<()> {
    writeln!(
        w,
        "time_s,x_mm,xdot_mm_s,force_n,target_mm,in_contact,k,b,n,lambda,e_est_n,confidence,surface_mm"
    )?;
    for s in &log.slave {
        if !(s.motion.x_mm.is_finite() && s.motion.xdot_mm_s.is_finite() && s.force_n.is_finite()) {
            continue;
        }
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            fmt_f64(s.motion.t_us as f64 / 1e6),
            fmt_f64(s.motion.x_mm),
            fmt_f64(s.motion.xdot_mm_s),
            fmt_f64(s.force_n),
            fmt_f64(s.target_mm),
            u8::from(s.in_contact),
            fmt_f64(s.k),
            fmt_f64(s.b),
            fmt_f64(s.n),
            fmt_f64(s.lambda),
            fmt_f64(s.e_est_n),
            fmt_f64(s.confidence),
            fmt_f64(s.surface_mm)
        )?;
    }
    w.flush()
}

/// The whole command: DIR/master.csv or DIR/slave.csv (by the manifest's role) and
/// DIR/manifest.toml; a one-line JSON summary on stdout.
pub fn main(args: &ExportArgs) -> anyhow::Result<()> {
    let log = read_station_log(&args.mcap)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let csv = args.out.join(format!("{}.csv", log.role));
    let mut w = output(Some(&csv))?;
    match log.role.as_str() {
        "master" => write_master(&mut *w, &log)?,
        _ => write_slave(&mut *w, &log)?,
    }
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
    println!(
        "{}",
        serde_json::json!({
            "role": log.role,
            "samples": samples,
            "clock_samples": log.clock.len(),
            "complete": log.stopped_early.is_none(),
            "csv": csv.display().to_string(),
            "manifest": manifest.display().to_string(),
        })
    );
    Ok(())
}
