//! The OpenAPI documents are the contract (issue 12): schemathesis, a third-party fuzzer
//! nobody here wrote, reads each program's own `GET /api/openapi.json` and sends it the
//! requests that document allows and those it forbids, with every check on (`--checks all`:
//! no server error, only documented statuses, content types, headers and bodies, valid data
//! accepted, invalid data refused, auth not ignored, 405 with `Allow` for undocumented
//! methods, ...). It runs against the real slave-station, master-station and netem relay, each
//! with and without the token; zero failures are allowed.
//!
//! Nothing is excluded. The one declaration, in `tests/schemathesis/schemathesis.toml`: for
//! `GET /api/live` a 101 Switching Protocols is the WebSocket's success, which schemathesis
//! otherwise counts as neither success nor client error. And one repair of the client, in
//! `tests/schemathesis/close_after_upgrade.py`: after a 101 it closes the connection (which
//! belongs to the WebSocket now) instead of sending its next HTTP request into it.
//!
//! The commands are stateful by design and the run leaves them as they fall: with the token,
//! schemathesis latches and clears the e-stop, switches modes and sets the relay's impairment
//! to anything its document allows (up to 60 s of delay, total loss). Every answer to those
//! is still the documented one, so no check depends on the order; afterwards the test asks
//! each program for its status to show it is still up and answering.
//!
//! Bounded: 10 examples per operation (`-n 10`), no shrinking, the six runs side by side, and
//! the whole test killed after [`BUDGET`]. The seed is fixed (`TELEOP_SCHEMATHESIS_SEED`
//! overrides it) so that CI is repeatable; run it with other seeds to look further.
//!
//! The CLI comes from the venv `.ci/run` makes from `.ci/requirements.txt` (pinned), found
//! beside `$TELEOP_PYTHON`, else `schemathesis` on the PATH. Without it the test fails when
//! `CI` is set and is skipped (saying why) otherwise.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{http_addr, master_exe, start_master, start_netem, start_slave, Process};

const WAIT: Duration = Duration::from_secs(60);
/// The most the six runs may take together.
const BUDGET: Duration = Duration::from_secs(240);
const TOKEN: &str = "schemathesis-token-0123456789abcdef";
/// The seed unless `TELEOP_SCHEMATHESIS_SEED` says otherwise.
const SEED: &str = "20261220";

/// The schemathesis CLI, or `None` (after saying why) when it is not installed outside CI.
fn schemathesis() -> Option<PathBuf> {
    let from_venv = std::env::var_os("TELEOP_PYTHON")
        .map(PathBuf::from)
        .and_then(|p| p.parent().map(|d| d.join("schemathesis")))
        .filter(|p| p.is_file());
    let found = from_venv.or_else(|| teleop_tests::on_path("schemathesis"));
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "schemathesis missing: .ci/run must install .ci/requirements.txt into its venv \
             and export TELEOP_PYTHON"
        );
        eprintln!(
            "skipped: schemathesis is not installed (pip install -r .ci/requirements.txt, then \
             TELEOP_PYTHON=VENV/bin/python)"
        );
    }
    found
}

fn config_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("schemathesis/schemathesis.toml")
}

/// One schemathesis run against `base`, with the token or without.
fn run(st: &Path, dir: &Path, name: &str, base: &str, token: bool, seed: &str) -> Process {
    let work = dir.join(name);
    std::fs::create_dir_all(&work).unwrap();
    let config = config_file();
    let url = format!("{base}/api/openapi.json");
    let auth = format!("Authorization: Bearer {TOKEN}");
    // At the lowest priority: the programs' API threads run at nice 10 (below their loops),
    // and six fuzzers at the default priority would starve them of the CPU.
    let st = st.to_str().unwrap();
    let mut args = vec![
        "-n",
        "19",
        st,
        "--config-file",
        config.to_str().unwrap(),
        "run",
        &url,
        "--checks",
        "all",
        "--max-examples",
        "10",
        "--no-shrink",
        "--seed",
        seed,
        "--request-timeout",
        "10",
        "--workers",
        "1",
    ];
    if token {
        args.extend_from_slice(&["--header", &auth]);
    }
    let hooks = config.with_file_name("close_after_upgrade.py");
    let env = [
        ("SCHEMATHESIS_HOOKS", hooks.to_str().unwrap()),
        ("NO_COLOR", "1"),
    ];
    Process::start_with_env(Path::new("/usr/bin/nice"), &args, &work, &env)
}

/// `GET BASE/api/status` answers 200.
fn answers(base: &str) -> bool {
    ureq::get(&format!("{base}/api/status"))
        .timeout(Duration::from_secs(10))
        .call()
        .is_ok_and(|r| r.status() == 200)
}

#[test]
fn schemathesis_finds_nothing_against_the_three_programs_with_and_without_the_token() {
    let Some(st) = schemathesis() else {
        return;
    };
    let started = Instant::now();
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    std::fs::write(dir.path().join("token"), format!("{TOKEN}\n")).unwrap();
    let _ = master_exe();
    let with_http = ["--http", "127.0.0.1:0", "--api-token-file", "token"];
    let long = ["--duration-s", "600"];
    let slave_args: Vec<&str> = with_http.iter().chain(&long).copied().collect();
    let (slave, quic) = start_slave(dir.path(), "127.0.0.1:0", &slave_args, WAIT);
    let (netem, relay) = start_netem(dir.path(), quic, &with_http, WAIT);
    let relay = relay.to_string();
    let master = start_master(dir.path(), &relay, &slave_args);
    let programs = [("slave", &slave), ("netem", &netem), ("master", &master)];
    let bases: Vec<(&str, String)> = programs
        .iter()
        .map(|(name, p)| (*name, format!("http://{}", http_addr(p, WAIT))))
        .collect();

    let seed = std::env::var("TELEOP_SCHEMATHESIS_SEED").unwrap_or_else(|_| SEED.into());
    let mut runs: Vec<(String, Process)> = Vec::new();
    for (name, base) in &bases {
        for token in [true, false] {
            let label = format!("{name}-{}", if token { "token" } else { "no-token" });
            runs.push((
                label.clone(),
                run(&st, dir.path(), &label, base, token, &seed),
            ));
        }
    }
    let mut failed = Vec::new();
    for (label, mut p) in runs {
        let left = BUDGET.saturating_sub(started.elapsed());
        let status = p.wait(left.max(Duration::from_secs(1)));
        let out = p.stdout().join("\n");
        let tested = out.lines().any(|l| l.contains("generated"));
        if !status.success() || !tested {
            failed.push(format!(
                "== {label}: {status}\n{out}\n{}",
                p.stderr().join("\n")
            ));
        } else {
            let summary = out
                .lines()
                .filter(|l| l.contains("generated"))
                .collect::<Vec<_>>()
                .join(" ");
            println!("{label}: {}", summary.trim());
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n\n"));
    // The commands left the programs in whatever state they fell; all still answer.
    for (name, base) in &bases {
        assert!(answers(base), "{name} no longer answers at {base}");
    }
    println!("six runs in {:.1} s", started.elapsed().as_secs_f64());
}
