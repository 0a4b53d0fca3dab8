//! The station's private key must be its own: a station refuses a key file that other users
//! can read or write (any group or other permission bit, as ssh does), unless told otherwise
//! (`--allow-readable-keys`, `[network] allow_readable_keys = true`), and then says so in the
//! log. `teleop-lab keygen` writes keys with mode 0600.

use anyhow::bail;
use std::path::Path;

/// The permission bits that let someone other than the owner at the file.
#[cfg(unix)]
const OTHERS: u32 = 0o077;

/// Checks the permissions of the private key at `path`. A missing or unreadable file passes:
/// loading it then says what is wrong with it.
pub fn check_private_key(path: &Path, allow_readable: bool) -> anyhow::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let Ok(meta) = std::fs::metadata(path) else {
            return Ok(());
        };
        let mode = meta.permissions().mode() & 0o777;
        if mode & OTHERS != 0 {
            let p = path.display();
            if !allow_readable {
                bail!(
                    "the private key {p} has mode {mode:04o}: other users can read or change \
                     it; run `chmod 600 {p}`, or start with --allow-readable-keys \
                     ([network] allow_readable_keys = true) to use it anyway"
                );
            }
            tracing::warn!(
                key = %p,
                mode = format!("{mode:04o}"),
                "the private key is readable by other users; using it because \
                 allow_readable_keys is set"
            );
        }
    }
    #[cfg(not(unix))]
    let _ = (path, allow_readable);
    Ok(())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn key_with_mode(dir: &Path, mode: u32) -> std::path::PathBuf {
        let path = dir.join(format!("k{mode:o}.key"));
        std::fs::write(&path, "-----BEGIN PRIVATE KEY-----\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        path
    }

    #[test]
    fn a_key_others_can_read_is_refused_unless_allowed() {
        let dir = tempfile::tempdir().unwrap();
        for mode in [0o600, 0o400] {
            check_private_key(&key_with_mode(dir.path(), mode), false).unwrap();
        }
        for mode in [0o644, 0o640, 0o604, 0o620, 0o666] {
            let path = key_with_mode(dir.path(), mode);
            let e = check_private_key(&path, false).unwrap_err().to_string();
            assert!(
                e.contains(&path.display().to_string())
                    && e.contains(&format!("{mode:04o}"))
                    && e.contains("chmod 600")
                    && e.contains("--allow-readable-keys"),
                "{e}"
            );
            check_private_key(&path, true).unwrap();
        }
        // Missing: left to the loader, which names the file.
        check_private_key(&dir.path().join("none.key"), false).unwrap();
    }
}
