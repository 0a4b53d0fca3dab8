//! Files and keys (issue 11, point 3), with the real programs: what the project generates is
//! private, and the stations and the relay refuse what would leak:
//!
//! - keygen writes the private keys 0600, also over old world-readable ones;
//! - a station given a key other users can read (0644) refuses to start, saying which file,
//!   its mode and the two ways out; with `--allow-readable-keys` it starts and says so;
//! - a token shorter than 128 bits is refused by a station and by the relay;
//! - an HTTP API bound to a non-loopback address warns that it is reachable without TLS; on
//!   loopback it does not.
//!
//! (endpoints.json and the demo's keys: `demo.rs` checks their modes.)

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::time::Duration;
use teleop_link::{keygen, keygen_with, KeygenOptions};
use teleop_tests::{netem_exe, slave_exe, start_master, Process};

const WAIT: Duration = Duration::from_secs(40);
/// What the exposure warning says.
const EXPOSED: &str = "WITHOUT TLS";

fn mode_of(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

fn chmod(path: &Path, mode: u32) {
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// Waits for `p` to exit and returns its stderr joined, asserting it failed.
fn failed_stderr(mut p: Process) -> String {
    let status = p.wait(WAIT);
    let err = p.stderr().join("\n");
    assert!(!status.success(), "it started:\n{err}");
    err
}

#[test]
fn keygen_writes_private_keys_even_over_readable_ones() {
    let dir = tempfile::tempdir().unwrap();
    let certs = dir.path().join("certs");
    let paths = keygen(&certs).unwrap();
    for key in [&paths.master_key, &paths.slave_key] {
        assert_eq!(mode_of(key), 0o600, "{}", key.display());
    }
    for key in [&paths.master_key, &paths.slave_key] {
        chmod(key, 0o644);
    }
    let again = KeygenOptions {
        overwrite: true,
        ..KeygenOptions::default()
    };
    let paths = keygen_with(&certs, &again).unwrap();
    for key in [&paths.master_key, &paths.slave_key] {
        assert_eq!(mode_of(key), 0o600, "rewritten {}", key.display());
    }
}

#[test]
fn a_station_refuses_a_key_others_can_read_unless_told() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let paths = keygen(&d.join("certs")).unwrap();
    chmod(&paths.slave_key, 0o644);
    chmod(&paths.master_key, 0o640);

    let slave = Process::start(
        &slave_exe(),
        &["--listen", "127.0.0.1:0", "--http", "off"],
        d,
    );
    let err = failed_stderr(slave);
    assert!(
        err.contains("slave.key")
            && err.contains("mode 0644")
            && err.contains("chmod 600")
            && err.contains("--allow-readable-keys"),
        "{err}"
    );
    let master = start_master(d, "127.0.0.1:9", &["--duration-s", "5"]);
    let err = failed_stderr(master);
    assert!(
        err.contains("master.key") && err.contains("mode 0640"),
        "{err}"
    );

    // Told: it starts, and says what it is doing.
    let slave = Process::start(
        &slave_exe(),
        &[
            "--listen",
            "127.0.0.1:0",
            "--http",
            "off",
            "--allow-readable-keys",
        ],
        d,
    );
    let listening = slave.stdout_line(WAIT, |l| l.starts_with("listening on "));
    assert!(listening.is_some(), "{}", slave.stderr().join("\n"));
    assert!(
        slave
            .stderr()
            .iter()
            .any(|l| l.contains("WARN") && l.contains("readable by other users")),
        "{}",
        slave.stderr().join("\n")
    );
    // The same from the file.
    std::fs::write(
        d.join("slave.toml"),
        "[network]\nallow_readable_keys = true\n",
    )
    .unwrap();
    let slave = Process::start(
        &slave_exe(),
        &[
            "--config",
            "slave.toml",
            "--listen",
            "127.0.0.1:0",
            "--http",
            "off",
        ],
        d,
    );
    let listening = slave.stdout_line(WAIT, |l| l.starts_with("listening on "));
    assert!(listening.is_some(), "{}", slave.stderr().join("\n"));
}

#[test]
fn a_short_token_is_refused_by_a_station_and_by_the_relay() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    // Issue 11: a one-character token was accepted.
    for short in ["x", "0123456789abcdef0123456789abcde"] {
        std::fs::write(d.join("token"), format!("{short}\n")).unwrap();
        let slave = Process::start(
            &slave_exe(),
            &[
                "--listen",
                "127.0.0.1:0",
                "--http",
                "127.0.0.1:0",
                "--api-token-file",
                "token",
            ],
            d,
        );
        let err = failed_stderr(slave);
        assert!(
            err.contains("too short") && err.contains("128 bits") && err.contains("token"),
            "{short}: {err}"
        );
        let netem = Process::start(
            &netem_exe(),
            &[
                "--listen",
                "127.0.0.1:0",
                "--forward",
                "127.0.0.1:9",
                "--http",
                "127.0.0.1:0",
                "--api-token-file",
                "token",
            ],
            d,
        );
        let err = failed_stderr(netem);
        assert!(
            err.contains("too short") && err.contains("128 bits"),
            "{err}"
        );
    }
}

/// Starts `exe` with `args` and returns its stderr once it logged its HTTP address.
fn http_start_up_lines(exe: &Path, args: &[&str], dir: &Path) -> Vec<String> {
    let p = Process::start(exe, args, dir);
    let bound = p.stderr_line(WAIT, |l| l.contains("http api listening on "));
    assert!(bound.is_some(), "{}", p.stderr().join("\n"));
    // The warning follows the bind line at once; give the pipe a moment.
    std::thread::sleep(Duration::from_millis(300));
    p.stderr()
}

#[test]
fn an_http_api_reachable_from_other_hosts_warns_that_it_has_no_tls() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    keygen(&d.join("certs")).unwrap();
    std::fs::write(d.join("token"), "0123456789abcdef0123456789abcdef\n").unwrap();
    let netem = netem_exe();
    for (bind, warns) in [("0.0.0.0:0", true), ("127.0.0.1:0", false)] {
        let slave = http_start_up_lines(
            &slave_exe(),
            &[
                "--listen",
                "127.0.0.1:0",
                "--http",
                bind,
                "--api-token-file",
                "token",
            ],
            d,
        );
        let relay = http_start_up_lines(
            &netem,
            &[
                "--listen",
                "127.0.0.1:0",
                "--forward",
                "127.0.0.1:9",
                "--http",
                bind,
                "--api-token-file",
                "token",
            ],
            d,
        );
        for (who, lines) in [("slave", &slave), ("netem", &relay)] {
            let warning = lines
                .iter()
                .find(|l| l.contains(EXPOSED) && l.contains("WARN"));
            assert_eq!(
                warning.is_some(),
                warns,
                "{who} on {bind}:\n{}",
                lines.join("\n")
            );
        }
    }
}
