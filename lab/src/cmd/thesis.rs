//! `teleop-lab thesis`: the thesis's comparisons in simulation, each table beside the thesis's
//! numbers (see [`crate::thesis`]).

use crate::io::check_arg;
use crate::report::Progress;
use crate::thesis::cli::ThesisArgs;
use crate::thesis::{self, Settings};
use crate::InputError;

/// Validated settings from the arguments.
pub fn settings(args: &ThesisArgs) -> Result<Settings, InputError> {
    if !(1..=100).contains(&args.seeds) {
        return Err(InputError::whole(
            "--seeds",
            args.seeds.to_string(),
            "a count in [1, 100]",
        ));
    }
    check_arg(
        "--duration-s",
        args.duration_s,
        args.duration_s >= 5.0 && args.duration_s <= 3600.0,
        "a duration in [5, 3600] s",
    )?;
    Ok(Settings {
        seeds: args.seeds,
        duration_s: args.duration_s,
    })
}

/// The whole command.
pub fn main(args: &ThesisArgs) -> anyhow::Result<()> {
    let s = settings(args)?;
    let progress = Progress::new(thesis::trial_count(&s), "thesis");
    let report = thesis::run(&s, &progress).map_err(anyhow::Error::msg)?;
    progress.finish();
    let figs = thesis::write_outputs(&args.out, &report)?;
    eprintln!(
        "wrote {}/{} with {} tables (CSV) and {} figures (SVG)",
        args.out.display(),
        thesis::REPORT_FILE,
        thesis::all_tables(&report).len(),
        figs.filter.len() + figs.modes.len() + figs.forgetting.len()
    );
    Ok(())
}
