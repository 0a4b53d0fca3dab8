//! # teleop-build-info — what a binary was built from
//!
//! One job: the workspace version and the git commit, compiled in at build time, so that a
//! station started anywhere (outside the checkout, from an installed binary) still names the
//! commit it was built from. The recordings' manifests (`teleop-record`), the lab's sweep
//! manifests and the `/metrics` build info read them from here.
//!
//! The commit is `git rev-parse HEAD` of the checkout the crate was built in (its `build.rs`
//! reruns when HEAD moves), or `TELEOP_GIT_COMMIT` from the build's environment, or
//! `unknown` when there is no git or no checkout.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

/// The git commit the workspace was built from (40 hex digits), or `unknown`.
pub const GIT_COMMIT: &str = env!("TELEOP_GIT_COMMIT");

/// The workspace's version (every teleop crate shares it), e.g. `0.1.0`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_commit_is_the_checkouts_head_or_unknown_without_git() {
        let head = std::process::Command::new("git")
            .args(["rev-parse", "HEAD"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
        match std::env::var("TELEOP_GIT_COMMIT")
            .ok()
            .filter(|c| !c.is_empty())
        {
            Some(given) => assert_eq!(GIT_COMMIT, given),
            None => assert_eq!(GIT_COMMIT, head.as_deref().unwrap_or("unknown")),
        }
        assert!(!VERSION.is_empty());
    }
}
