//! What a trial records, sample by sample, and how it is written: `master.csv`, `slave.csv`
//! and `params.csv`, the one shape `teleop-lab run` writes for a virtual-time trial and
//! `teleop-lab export` for a station's recording (which fills the same rows from the
//! recorded samples, `crate::cmd::export`).

use crate::io::fmt_f64;
use std::io::Write;
use teleop_control::estimator::Estimate;
use teleop_sim::operator::Phase;
use teleop_wire::Mode;

/// `master.csv`'s header: the record format's four columns, then the rest.
pub const MASTER_HEADER: &str =
    "time_s,x_mm,xdot_mm_s,force_n,rendered_n,energy_mj,blend_hc,offset_mm,surface_mm,model,fade,mode,phase";
/// `slave.csv`'s header: the record format's four columns, then the rest.
pub const SLAVE_HEADER: &str = "time_s,x_mm,xdot_mm_s,force_n,target_mm,in_contact,surface_mm,k,b,n,lambda,e_est_n,confidence,model_version";
/// `params.csv`'s header: the estimator output format of docs/ESTIMATION.md plus `updated`.
pub const PARAMS_HEADER: &str = "time_s,k,b,n,lambda,e_est_n,updated";

/// One master loop tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
    /// The stale-link fade factor (1 = fresh link).
    pub fade: f64,
    /// The mode being rendered.
    pub mode: Mode,
    /// The simulated operator's protocol phase (None: a real device).
    pub phase: Option<Phase>,
}

/// One slave sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
    /// The true surface, mm (tool-axis coordinate).
    pub surface_mm: f64,
    /// The slave's estimate this tick (K, B, n, λ, e_est, confidence), as its status reports
    /// it.
    pub estimate: teleop_wire::EstimateStatus,
    /// Estimator updates so far: the model's version.
    pub model_version: u64,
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

impl MasterRow {
    /// The row of a station's recorded sample at `time_s`, with `energy_mj` at the port;
    /// positions relative to `surface_mm`, the true surface at that moment where it is known
    /// (the slave's record; 0 keeps them raw). The recorded offset carries over, so the row's
    /// tissue depth is `x_mm − offset_mm` as in the lab's rows.
    pub fn from_sample(
        time_s: f64,
        surface_mm: f64,
        energy_mj: f64,
        s: &teleop_record::MasterSample,
    ) -> Self {
        MasterRow {
            time_s,
            x_mm: s.motion.x_mm - surface_mm,
            xdot_mm_s: s.motion.xdot_mm_s,
            force_n: s.predicted_n,
            rendered_n: s.rendered_n,
            energy_mj,
            blend_hc: s.blend_hc,
            offset_mm: s.offset_mm,
            surface_mm: s
                .rendered_surface_mm
                .map_or(f64::NAN, |r| r - s.offset_mm - surface_mm),
            model: s.model_version.is_some(),
            fade: s.fade,
            mode: s.mode.parse().unwrap_or_default(),
            phase: s.phase.as_deref().and_then(Phase::from_name),
        }
    }
}

impl SlaveRow {
    /// The row of a station's recorded sample at `time_s`.
    pub fn from_sample(time_s: f64, s: &teleop_record::SlaveSample) -> Self {
        SlaveRow {
            time_s,
            x_mm: s.motion.x_mm,
            xdot_mm_s: s.motion.xdot_mm_s,
            force_n: s.force_n,
            target_mm: s.target_mm,
            in_contact: s.in_contact,
            surface_mm: s.surface_mm,
            estimate: teleop_wire::EstimateStatus {
                k: s.k,
                b: s.b,
                n: s.n,
                lambda: s.lambda,
                e_est_n: s.e_est_n,
                confidence: s.confidence,
            },
            model_version: s.model_version,
        }
    }
}

/// The estimator rows of recorded slave samples, each at its time: the in-contact samples
/// with a finite K, as the lab records the estimator's in-contact samples; `updated` where the
/// model's version grew since the sample before.
pub fn params_rows<'a>(
    samples: impl IntoIterator<Item = (f64, &'a teleop_record::SlaveSample)>,
) -> Vec<ParamsRow> {
    let mut version = None;
    let mut rows = Vec::new();
    for (time_s, s) in samples {
        let updated = version.is_some_and(|v| s.model_version > v);
        version = Some(s.model_version);
        if s.in_contact && s.k.is_finite() {
            rows.push(ParamsRow {
                time_s,
                k: s.k,
                b: s.b,
                n: s.n,
                lambda: s.lambda,
                e_est_n: s.e_est_n,
                updated,
            });
        }
    }
    rows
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
    /// `master.csv` ([`MASTER_HEADER`]): the docs/ESTIMATION.md record format, extra columns
    /// after the first four; `phase` is empty without a simulated operator.
    pub fn write_master(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{MASTER_HEADER}")?;
        for r in &self.master {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{}",
                fmt_f64(r.time_s),
                fmt_f64(r.x_mm),
                fmt_f64(r.xdot_mm_s),
                fmt_f64(r.force_n),
                fmt_f64(r.rendered_n),
                fmt_f64(r.energy_mj),
                fmt_f64(r.blend_hc),
                fmt_f64(r.offset_mm),
                fmt_f64(r.surface_mm),
                u8::from(r.model),
                fmt_f64(r.fade),
                r.mode,
                r.phase.map_or("", Phase::name)
            )?;
        }
        w.flush()
    }

    /// `slave.csv` ([`SLAVE_HEADER`]): the docs/ESTIMATION.md record format, extra columns
    /// after the first four.
    pub fn write_slave(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{SLAVE_HEADER}")?;
        for r in &self.slave {
            let e = &r.estimate;
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                fmt_f64(r.time_s),
                fmt_f64(r.x_mm),
                fmt_f64(r.xdot_mm_s),
                fmt_f64(r.force_n),
                fmt_f64(r.target_mm),
                u8::from(r.in_contact),
                fmt_f64(r.surface_mm),
                fmt_f64(e.k),
                fmt_f64(e.b),
                fmt_f64(e.n),
                fmt_f64(e.lambda),
                fmt_f64(e.e_est_n),
                fmt_f64(e.confidence),
                r.model_version
            )?;
        }
        w.flush()
    }

    /// `params.csv`: the estimator output format of docs/ESTIMATION.md plus `updated`.
    pub fn write_params(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{PARAMS_HEADER}")?;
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
