//! Compiles the git commit of the checkout into the crate as `TELEOP_GIT_COMMIT`
//! (`teleop_api::GIT_COMMIT`, in `teleop_build_info` and every status): `git rev-parse HEAD`
//! where the sources are a git checkout (a clean clone included), `unknown` where there is no
//! git or no repository (a source tarball). `TELEOP_GIT_COMMIT` set in the environment of the
//! build wins (packagers building outside a checkout). Rebuilt when HEAD or the refs move.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !text.trim().is_empty()).then(|| text.trim().to_owned())
}

fn main() {
    println!("cargo:rerun-if-env-changed=TELEOP_GIT_COMMIT");
    for path in ["HEAD", "packed-refs", "refs/heads"] {
        if let Some(p) = git(&["rev-parse", "--git-path", path]) {
            let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    let commit = std::env::var("TELEOP_GIT_COMMIT")
        .ok()
        .filter(|c| !c.trim().is_empty())
        .or_else(|| git(&["rev-parse", "HEAD"]))
        .unwrap_or_else(|| "unknown".to_owned());
    println!("cargo:rustc-env=TELEOP_GIT_COMMIT={commit}");
}
