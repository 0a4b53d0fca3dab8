//! The architecture's rules, checked: the pure crates stay pure, and no crate's modules import
//! each other in a cycle (docs/ARCHITECTURE.md, "Crates").

use std::path::{Path, PathBuf};
use std::process::Command;

/// The crates that must read no clock, open no socket and depend on no async runtime.
const PURE: [(&str, &str); 6] = [
    ("teleop-control", "control"),
    ("teleop-sim", "sim"),
    ("teleop-wire", "wire"),
    ("teleop-master-core", "master-core"),
    ("teleop-slave-core", "slave-core"),
    ("teleop-netem", "netem"),
];

/// Packages a pure crate must not depend on, directly or through another crate.
const FORBIDDEN: [&str; 9] = [
    "tokio",
    "quinn",
    "quinn-proto",
    "rustls",
    "axum",
    "hyper",
    "mio",
    "socket2",
    "getrandom",
];

/// What a pure crate's own source must not call: the OS clock, sockets, threads, OS randomness.
const FORBIDDEN_CALLS: [&str; 9] = [
    "Instant::now",
    "SystemTime",
    "std::net::",
    "UdpSocket",
    "TcpStream",
    "thread::spawn",
    "thread_rng",
    "OsRng",
    "from_entropy",
];

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace")
        .to_path_buf()
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(workspace());
    c
}

#[test]
fn pure_crates_depend_on_no_runtime_socket_or_tls_crate() {
    for (package, _) in PURE {
        let out = cargo()
            .args(["tree", "-e", "normal", "--prefix", "none", "-p", package])
            .output()
            .expect("cargo tree runs");
        assert!(
            out.status.success(),
            "cargo tree -p {package} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let tree = String::from_utf8_lossy(&out.stdout);
        assert!(
            tree.lines().any(|l| l.starts_with(package)),
            "cargo tree -p {package} did not list the crate itself:\n{tree}"
        );
        for line in tree.lines() {
            let name = line.split_whitespace().next().unwrap_or("");
            assert!(
                !FORBIDDEN.contains(&name),
                "{package} depends on {name} (`cargo tree -e normal -p {package}`): a pure crate \
                 must not depend on {FORBIDDEN:?}"
            );
        }
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source folder") {
        let path = entry.expect("a folder entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn pure_crates_read_no_clock_and_open_no_socket() {
    let mut checked = 0;
    for (_, folder) in PURE {
        let mut files = Vec::new();
        rust_files(&workspace().join(folder).join("src"), &mut files);
        assert!(!files.is_empty(), "{folder}/src has no Rust files");
        for file in files {
            let text = std::fs::read_to_string(&file).expect("a readable source file");
            for (n, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for call in FORBIDDEN_CALLS {
                    assert!(
                        !code.contains(call),
                        "{}:{}: `{call}` in a pure crate (time, sockets, threads and randomness \
                         are the caller's): {line}",
                        file.display(),
                        n + 1
                    );
                }
            }
            checked += 1;
        }
    }
    assert!(checked > 50, "only {checked} files checked");
}

#[test]
fn no_crate_has_an_import_cycle_between_its_modules() {
    let out = Command::new("python3")
        .arg(workspace().join("tools/module_cycles.py"))
        .arg(workspace())
        .output()
        .expect("python3 runs tools/module_cycles.py");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "module cycles (tools/module_cycles.py):\n{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("no module cycles"),
        "unexpected output: {text}"
    );
}
