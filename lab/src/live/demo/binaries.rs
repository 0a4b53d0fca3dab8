//! The three programs the demo starts, found beside `teleop-lab` itself.
//!
//! `cargo build --release --workspace` puts every binary of the workspace in
//! `target/release/`, so the siblings of the running executable are the stations and the
//! relay of the same build. `cargo run -p teleop-lab` builds only teleop-lab, though: when a
//! sibling is missing and the executable lives in a cargo target folder under a workspace,
//! [`Binaries::find_or_build`] runs the one cargo command that builds them (and says so).
//! An installed teleop-lab (not in a target folder), or `demo --no-build`
//! ([`Binaries::find_installed`]), never runs cargo: it takes each program from beside itself,
//! else from PATH.

use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::Command;

/// One program: its package and binary name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Program {
    /// The cargo package that holds it.
    pub package: &'static str,
    /// The binary's name.
    pub bin: &'static str,
}

/// The slave station.
pub const SLAVE: Program = Program {
    package: "slave-station",
    bin: "slave-station",
};
/// The master station.
pub const MASTER: Program = Program {
    package: "master-station",
    bin: "master-station",
};
/// The impairment relay.
pub const NETEM: Program = Program {
    package: "teleop-netem-relay",
    bin: "netem",
};

/// The paths of the three programs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binaries {
    /// slave-station.
    pub slave: PathBuf,
    /// master-station.
    pub master: PathBuf,
    /// netem.
    pub netem: PathBuf,
}

impl Binaries {
    /// The programs beside the running executable; when the executable sits in a workspace's
    /// target folder, cargo first brings them up to date (building any that are missing).
    pub fn find_or_build() -> anyhow::Result<Binaries> {
        let exe = std::env::current_exe().context("cannot find the path of teleop-lab")?;
        let dir = exe
            .parent()
            .context("teleop-lab's path has no folder")?
            .to_path_buf();
        let missing = missing_in(&dir);
        // Inside a workspace's target folder, always let cargo bring the siblings up to date
        // (a no-op when they are): a stale station binary beside a fresh teleop-lab would run
        // yesterday's code. Elsewhere (an installed teleop-lab), use what is there.
        // `cargo run` tells the program where its package is (CARGO_MANIFEST_DIR): the way to
        // the workspace when the target folder lies outside it (CARGO_TARGET_DIR).
        let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
        let Some(build) = BuildPlan::for_profile_dir(&dir, manifest_dir.as_deref()) else {
            return Binaries::installed(&dir, std::env::var_os("PATH").as_deref());
        };
        if missing.is_empty() {
            eprintln!(
                "demo: bringing the stations and the relay up to date: {}",
                build.display()
            );
        } else {
            eprintln!(
                "demo: {} not built yet; building: {}",
                names(&missing),
                build.display()
            );
        }
        let status = build
            .command()
            .status()
            .with_context(|| format!("cannot run {}", build.cargo.display()))?;
        if !status.success() {
            bail!(
                "`{}` failed ({status}); {}",
                build.display(),
                missing_message(&dir, &missing)
            );
        }
        let still = missing_in(&dir);
        if !still.is_empty() {
            bail!("{}", missing_message(&dir, &still));
        }
        Ok(Binaries::in_dir(&dir))
    }

    /// The programs as installed, never built: each from beside the running executable, else
    /// from the first folder on PATH that holds it (`demo --no-build`).
    pub fn find_installed() -> anyhow::Result<Binaries> {
        let exe = std::env::current_exe().context("cannot find the path of teleop-lab")?;
        let dir = exe.parent().context("teleop-lab's path has no folder")?;
        Binaries::installed(dir, std::env::var_os("PATH").as_deref())
    }

    /// Each program from `dir`, else from the first folder of `path` (a PATH value) that holds
    /// it; an error naming the ones found nowhere.
    pub fn installed(dir: &Path, path: Option<&std::ffi::OsStr>) -> anyhow::Result<Binaries> {
        let folders: Vec<PathBuf> = std::iter::once(dir.to_path_buf())
            .chain(
                path.map(|p| std::env::split_paths(p).collect::<Vec<_>>())
                    .unwrap_or_default(),
            )
            .collect();
        let find = |p: Program| {
            folders
                .iter()
                .map(|f| exe_path(f, p))
                .find(|candidate| candidate.is_file())
        };
        match (find(SLAVE), find(MASTER), find(NETEM)) {
            (Some(slave), Some(master), Some(netem)) => Ok(Binaries {
                slave,
                master,
                netem,
            }),
            _ => {
                let missing: Vec<Program> = [SLAVE, MASTER, NETEM]
                    .into_iter()
                    .filter(|&p| find(p).is_none())
                    .collect();
                bail!(
                    "{} (nor on PATH; `cargo install --path slave-station`, … installs them)",
                    missing_message(dir, &missing)
                )
            }
        }
    }

    fn in_dir(dir: &Path) -> Binaries {
        Binaries {
            slave: exe_path(dir, SLAVE),
            master: exe_path(dir, MASTER),
            netem: exe_path(dir, NETEM),
        }
    }
}

fn exe_path(dir: &Path, p: Program) -> PathBuf {
    dir.join(format!("{}{}", p.bin, std::env::consts::EXE_SUFFIX))
}

/// The programs not present in `dir`.
pub fn missing_in(dir: &Path) -> Vec<Program> {
    [SLAVE, MASTER, NETEM]
        .into_iter()
        .filter(|&p| !exe_path(dir, p).is_file())
        .collect()
}

fn names(ps: &[Program]) -> String {
    ps.iter().map(|p| p.bin).collect::<Vec<_>>().join(", ")
}

/// "slave-station is missing from DIR: build it with `cargo build --release -p …`".
pub fn missing_message(dir: &Path, missing: &[Program]) -> String {
    let what = if missing.len() == 1 { "is" } else { "are" };
    let packages: String = missing
        .iter()
        .map(|p| format!(" -p {}", p.package))
        .collect();
    format!(
        "{} {what} missing from {} (the demo runs the programs beside teleop-lab): build with \
         `cargo build --release{packages}` (or `cargo build --release --workspace`) in the \
         teleop workspace",
        names(missing),
        dir.display()
    )
}

/// The cargo command that builds the three programs into the running executable's folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BuildPlan {
    /// cargo itself ($CARGO under `cargo run`, else `cargo` on PATH).
    pub cargo: PathBuf,
    /// The workspace root (holds the Cargo.toml with `[workspace]`).
    pub workspace: PathBuf,
    /// The target folder (`target/`).
    pub target_dir: PathBuf,
    /// The cargo profile the folder belongs to.
    pub profile: String,
}

impl BuildPlan {
    /// The plan when `dir` is `<target>/<profile>` of a cargo target folder and the teleop
    /// workspace (a Cargo.toml with a `[workspace]` table that lists the three packages) is
    /// found the way cargo knows it: above `manifest_dir` (the running package's folder,
    /// which `cargo run` passes as CARGO_MANIFEST_DIR) — wherever the target folder is, as
    /// with CARGO_TARGET_DIR — or else above `<target>` itself.
    pub fn for_profile_dir(dir: &Path, manifest_dir: Option<&Path>) -> Option<BuildPlan> {
        let profile = dir.file_name()?.to_str()?.to_owned();
        let target_dir = dir.parent()?.to_path_buf();
        if !target_dir.join("CACHEDIR.TAG").is_file() && target_dir.file_name()? != "target" {
            return None;
        }
        let workspace_above = |start: &Path| {
            start
                .ancestors()
                .find(|d| is_teleop_workspace(&d.join("Cargo.toml")))
                .map(Path::to_path_buf)
        };
        let workspace = manifest_dir
            .and_then(workspace_above)
            .or_else(|| target_dir.parent().and_then(workspace_above))?;
        let cargo = std::env::var_os("CARGO").map_or_else(|| PathBuf::from("cargo"), PathBuf::from);
        Some(BuildPlan {
            cargo,
            workspace,
            target_dir,
            profile,
        })
    }

    /// The arguments after `cargo`.
    pub fn args(&self) -> Vec<String> {
        let mut args = vec!["build".to_owned()];
        match self.profile.as_str() {
            "debug" => {}
            "release" => args.push("--release".into()),
            other => args.extend(["--profile".into(), other.into()]),
        }
        for p in [SLAVE, MASTER, NETEM] {
            args.extend(["-p".into(), p.package.into()]);
        }
        args
    }

    /// The command, run in the workspace with the target folder of the running executable.
    pub fn command(&self) -> Command {
        let mut cmd = Command::new(&self.cargo);
        cmd.args(self.args())
            .arg("--target-dir")
            .arg(&self.target_dir)
            .current_dir(&self.workspace);
        cmd
    }

    /// How it reads on the terminal.
    pub fn display(&self) -> String {
        format!(
            "cargo {} (in {})",
            self.args().join(" "),
            self.workspace.display()
        )
    }
}

fn is_teleop_workspace(manifest: &Path) -> bool {
    std::fs::read_to_string(manifest).is_ok_and(|text| {
        text.lines().any(|l| l.trim() == "[workspace]")
            && ["slave-station", "master-station", "netem"]
                .iter()
                .all(|member| text.contains(&format!("\"{member}\"")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_missing_program_and_the_command() {
        let msg = missing_message(Path::new("/x/target/release"), &[SLAVE, NETEM]);
        assert!(msg.contains("slave-station, netem are missing from /x/target/release"));
        assert!(msg.contains("`cargo build --release -p slave-station -p teleop-netem-relay`"));
    }

    #[test]
    fn a_workspace_target_folder_gives_a_build_plan() {
        let root = tempfile::tempdir().unwrap();
        std::fs::write(
            root.path().join("Cargo.toml"),
            "[workspace]\nmembers = [\"netem\", \"master-station\", \"slave-station\", \"lab\"]\n",
        )
        .unwrap();
        let release = root.path().join("target/release");
        std::fs::create_dir_all(&release).unwrap();
        let plan = BuildPlan::for_profile_dir(&release, None).unwrap();
        assert_eq!(plan.workspace, root.path());
        assert_eq!(
            plan.args().join(" "),
            "build --release -p slave-station -p master-station -p teleop-netem-relay"
        );
        let debug = root.path().join("target/debug");
        assert_eq!(
            BuildPlan::for_profile_dir(&debug, None).unwrap().args()[1..3],
            ["-p", "slave-station"]
        );
        // An installed teleop-lab (e.g. ~/.cargo/bin) is no build folder.
        let bin = root.path().join("bin");
        std::fs::create_dir_all(&bin).unwrap();
        assert_eq!(BuildPlan::for_profile_dir(&bin, None), None);
    }

    #[test]
    fn a_target_folder_outside_the_workspace_is_found_through_the_manifest_dir() {
        // CARGO_TARGET_DIR elsewhere: nothing above the target folder is the workspace, but
        // `cargo run` passes the package's folder, and the workspace is above that.
        let root = tempfile::tempdir().unwrap();
        std::fs::write(
            root.path().join("Cargo.toml"),
            "[workspace]\nmembers = [\"netem\", \"master-station\", \"slave-station\", \"lab\"]\n",
        )
        .unwrap();
        let lab = root.path().join("lab");
        std::fs::create_dir_all(&lab).unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        let target = elsewhere.path().join("shared-target");
        let release = target.join("release");
        std::fs::create_dir_all(&release).unwrap();
        std::fs::write(
            target.join("CACHEDIR.TAG"),
            "Signature: 8a477f597d28d172789f06886806bc55",
        )
        .unwrap();
        assert_eq!(BuildPlan::for_profile_dir(&release, None), None);
        let plan = BuildPlan::for_profile_dir(&release, Some(&lab)).unwrap();
        assert_eq!(plan.workspace, root.path());
        assert_eq!(plan.target_dir, target);
        let cmd = plan.command();
        let args: Vec<_> = cmd
            .get_args()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        assert!(args.ends_with(&["--target-dir".into(), target.display().to_string()]));
        assert_eq!(cmd.get_current_dir(), Some(root.path()));
    }

    #[test]
    fn installed_programs_come_from_beside_the_executable_then_from_path() {
        let beside = tempfile::tempdir().unwrap();
        let on_path = tempfile::tempdir().unwrap();
        let empty = tempfile::tempdir().unwrap();
        std::fs::write(exe_path(beside.path(), MASTER), "").unwrap();
        std::fs::write(exe_path(on_path.path(), MASTER), "").unwrap();
        std::fs::write(exe_path(on_path.path(), SLAVE), "").unwrap();
        let path = std::env::join_paths([empty.path(), on_path.path()]).unwrap();
        let err = Binaries::installed(beside.path(), Some(&path)).unwrap_err();
        assert!(err.to_string().contains("netem is missing"), "{err}");
        std::fs::write(exe_path(on_path.path(), NETEM), "").unwrap();
        let bins = Binaries::installed(beside.path(), Some(&path)).unwrap();
        assert_eq!(bins.master, exe_path(beside.path(), MASTER), "beside wins");
        assert_eq!(bins.slave, exe_path(on_path.path(), SLAVE));
        assert_eq!(bins.netem, exe_path(on_path.path(), NETEM));
    }

    #[test]
    fn present_programs_are_not_missing() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(exe_path(dir.path(), MASTER), "").unwrap();
        assert_eq!(missing_in(dir.path()), vec![SLAVE, NETEM]);
    }
}
