//! What a trial records, sample by sample, and how it is written.

use crate::io::fmt_f64;
use std::io::Write;
use teleop_control::estimator::Estimate;

/// One master loop tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterRow {
    /// Time, s.
    pub time_s: f64,
    /// Stylus penetration (position relative to the true surface), mm.
    pub x_mm: f64,
    /// Stylus velocity, mm/s.
    pub xdot_mm_s: f64,
    /// Predicted master force before saturation, N.
    pub force_n: f64,
    /// Force rendered on the hand, N.
    pub rendered_n: f64,
    /// Energy absorbed at the port so far, mJ.
    pub energy_mj: f64,
    /// The auto blend weight of HC.
    pub blend_hc: f64,
    /// The master's position offset (master − tissue frame, `master-core/src/reindex.rs`),
    /// mm: the stylus at `x_mm` is at the tissue depth `x_mm − offset_mm`.
    pub offset_mm: f64,
    /// The rendered surface in the tissue frame (less the offset), relative to the true
    /// surface, mm; NaN while none is rendered.
    pub surface_mm: f64,
    /// The master renders a model (the model version its commands carry).
    pub model: bool,
}

/// One slave sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlaveRow {
    /// Time, s.
    pub time_s: f64,
    /// Tool penetration (position relative to the true surface), mm.
    pub x_mm: f64,
    /// Tool velocity, mm/s.
    pub xdot_mm_s: f64,
    /// Measured force, N.
    pub force_n: f64,
    /// The robot's position target, relative to the true surface, mm.
    pub target_mm: f64,
    /// In contact per the slave's detector.
    pub in_contact: bool,
}

/// One estimator sample at the slave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamsRow {
    /// Time, s.
    pub time_s: f64,
    /// K.
    pub k: f64,
    /// B.
    pub b: f64,
    /// n (NaN for KV).
    pub n: f64,
    /// λ.
    pub lambda: f64,
    /// e_est, N.
    pub e_est_n: f64,
    /// Whether this sample updated the estimate.
    pub updated: bool,
}

impl ParamsRow {
    /// The row of the estimator's output `e` at `time_s`.
    pub fn from_estimate(time_s: f64, e: &Estimate) -> Self {
        ParamsRow {
            time_s,
            k: e.params.k,
            b: e.params.b,
            n: e.params.n,
            lambda: e.lambda,
            e_est_n: e.e_est_n,
            updated: e.updated,
        }
    }
}

/// Everything recorded in a trial.
#[derive(Debug, Clone, Default)]
pub struct Records {
    /// 1 kHz master rows.
    pub master: Vec<MasterRow>,
    /// 200 Hz slave rows.
    pub slave: Vec<SlaveRow>,
    /// Estimator rows (in contact only).
    pub params: Vec<ParamsRow>,
}

impl Records {
    /// `master.csv`: the docs/ESTIMATION.md record format, extra columns after the first four.
    pub fn write_master(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(
            w,
            "time_s,x_mm,xdot_mm_s,force_n,rendered_n,energy_mj,blend_hc,offset_mm,surface_mm,model"
        )?;
        for r in &self.master {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                fmt_f64(r.time_s),
                fmt_f64(r.x_mm),
                fmt_f64(r.xdot_mm_s),
                fmt_f64(r.force_n),
                fmt_f64(r.rendered_n),
                fmt_f64(r.energy_mj),
                fmt_f64(r.blend_hc),
                fmt_f64(r.offset_mm),
                fmt_f64(r.surface_mm),
                u8::from(r.model)
            )?;
        }
        w.flush()
    }

    /// `slave.csv`: the docs/ESTIMATION.md record format, extra columns after the first four.
    pub fn write_slave(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "time_s,x_mm,xdot_mm_s,force_n,target_mm,in_contact")?;
        for r in &self.slave {
            writeln!(
                w,
                "{},{},{},{},{},{}",
                fmt_f64(r.time_s),
                fmt_f64(r.x_mm),
                fmt_f64(r.xdot_mm_s),
                fmt_f64(r.force_n),
                fmt_f64(r.target_mm),
                u8::from(r.in_contact)
            )?;
        }
        w.flush()
    }

    /// `params.csv`: the estimator output format of docs/ESTIMATION.md plus `updated`.
    pub fn write_params(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "time_s,k,b,n,lambda,e_est_n,updated")?;
        for r in &self.params {
            writeln!(
                w,
                "{},{},{},{},{},{},{}",
                fmt_f64(r.time_s),
                fmt_f64(r.k),
                fmt_f64(r.b),
                fmt_f64(r.n),
                fmt_f64(r.lambda),
                fmt_f64(r.e_est_n),
                u8::from(r.updated)
            )?;
        }
        w.flush()
    }
}
