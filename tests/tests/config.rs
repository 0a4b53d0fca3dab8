//! A wrong configuration fails at start-up, naming what is wrong (issue 6, point 6): each
//! station binary is started with its own documented default file (`--print-default-config`)
//! with one thing broken — a misspelt key in a nested section, a value of the wrong type, a
//! value out of range, an unknown mode — and must exit with a failure status before it
//! listens or connects, with a message that names the key (and the value, and the file where
//! the parser knows it). `live.rs` covers a misspelt top-level `[station]` key.

use std::path::Path;
use std::time::Duration;
use teleop_tests::{master_exe, slave_exe, Process};

const WAIT: Duration = Duration::from_secs(30);

/// One way to break the default file: replace `from` by `to` (once), and what the error
/// message must contain.
struct Breakage {
    from: &'static str,
    to: &'static str,
    must_name: &'static [&'static str],
}

fn check(exe: &Path, breakages: &[Breakage]) {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(exe)
        .arg("--print-default-config")
        .output()
        .unwrap();
    assert!(out.status.success());
    let default = String::from_utf8(out.stdout).unwrap();
    for b in breakages {
        assert!(
            default.contains(b.from),
            "`{}` is not in the default file of {}",
            b.from,
            exe.display()
        );
        let text = default.replacen(b.from, b.to, 1);
        std::fs::write(dir.path().join("broken.toml"), text).unwrap();
        let mut p = Process::start(
            exe,
            &["--config", "broken.toml", "--http", "off"],
            dir.path(),
        );
        let status = p.wait(WAIT);
        let log = p.stderr().join("\n");
        assert!(
            !status.success(),
            "{} started with `{}`:\n{log}",
            exe.display(),
            b.to
        );
        for name in b.must_name {
            assert!(log.contains(name), "`{}`: no `{name}` in:\n{log}", b.to);
        }
        // It failed at start-up: it never got as far as the network.
        let stdout = p.stdout().join("\n");
        assert!(!stdout.contains("listening on"), "{stdout}");
        assert!(!log.contains("connecting to the slave"), "{log}");
    }
}

#[test]
fn the_slave_refuses_a_wrong_key_or_value_naming_it() {
    check(
        &slave_exe(),
        &[
            Breakage {
                from: "hold_after_ms = 100.0",
                to: "hold_after_mss = 100.0",
                must_name: &["hold_after_mss", "broken.toml"],
            },
            Breakage {
                from: "rate_hz = 200.0",
                to: "rate_hz = \"fast\"",
                must_name: &["rate_hz", "broken.toml"],
            },
            Breakage {
                from: "speed_max_mm_s = 92.0",
                to: "speed_max_mm_s = -92.0",
                must_name: &["speed_max_mm_s", "-92"],
            },
            Breakage {
                from: "mode = \"hc\"",
                to: "mode = \"telepathy\"",
                must_name: &["telepathy"],
            },
        ],
    );
}

#[test]
fn the_master_refuses_a_wrong_key_or_value_naming_it() {
    check(
        &master_exe(),
        &[
            Breakage {
                from: "stiffness_n_mm = 0.3",
                to: "stiffnes_n_mm = 0.3",
                must_name: &["stiffnes_n_mm", "broken.toml"],
            },
            Breakage {
                from: "fade_ms = 50.0",
                to: "fade_ms = [50.0]",
                must_name: &["fade_ms", "broken.toml"],
            },
            Breakage {
                from: "force_max_n = 3.3",
                to: "force_max_n = -1.0",
                must_name: &["force_max_n", "-1"],
            },
            Breakage {
                from: "mode = \"hc\"",
                to: "mode = \"telepathy\"",
                must_name: &["telepathy"],
            },
        ],
    );
}
