//! `teleop-lab keygen`: a private CA and the two station certificates for mutual TLS.

use crate::cli::KeygenArgs;
use crate::InputError;
use teleop_link::{keygen_with, KeygenOptions, Validity};

/// The whole command.
pub fn main(args: &KeygenArgs) -> anyhow::Result<()> {
    if args.days == 0 || args.days > 3650 {
        return Err(InputError::whole(
            "--days",
            args.days.to_string(),
            "a validity of 1 to 3650 days",
        )
        .into());
    }
    let validity = Validity::days(args.days);
    let options = KeygenOptions {
        extra_sans: args.san.clone(),
        ca_validity: validity,
        master_validity: validity,
        slave_validity: validity,
        overwrite: args.force,
    };
    let paths = keygen_with(&args.out, &options).map_err(|e| {
        let hint = if e.to_string().contains("already exists") {
            " (pass --force to replace the set)"
        } else {
            ""
        };
        anyhow::anyhow!("keygen into {}: {e}{hint}", args.out.display())
    })?;
    eprintln!(
        "keygen: a private CA and two certificates, valid {} days, in {}:",
        args.days,
        args.out.display()
    );
    for (what, p) in [
        ("CA certificate (give to both stations)", &paths.ca_cert),
        ("master certificate", &paths.master_cert),
        ("master key (keep on the master)", &paths.master_key),
        ("slave certificate", &paths.slave_cert),
        ("slave key (keep on the slave)", &paths.slave_key),
    ] {
        eprintln!("  {:<40} {}", what, p.display());
    }
    eprintln!("The CA's private key was not kept: to add a station, run keygen again and hand out the new set.");
    Ok(())
}
