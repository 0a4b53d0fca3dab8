//! A child's output is logged, kept and watched; waits end at their deadline; a child that
//! ignores SIGINT is killed; a child that ends early ends the wait.

use std::sync::atomic::AtomicBool;
use std::time::Duration;
use teleop_supervisor::{Keep, Process, Spec, Stream, WaitEnd, WatchKind};

const LONG: Duration = Duration::from_secs(10);

fn sh(script: &str) -> Spec {
    Spec::new("sh", "/bin/sh").args(["-c", script])
}

#[test]
fn output_goes_to_the_log_and_watched_lines_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let spec = sh("echo 'z http on listening on 127.0.0.1:7' >&2; echo 'x status a=1' >&2; echo 'x status a=2' >&2; sleep 0.2; echo 'listening on 127.0.0.1:9'; exec sleep 30")
        .log_file(dir.path().join("sh.log"))
        .keep(Keep::All, Keep::Last(1))
        .watch("ready", WatchKind::First, None, |l| {
            l.contains("listening on") && !l.contains("http on ")
        })
        .watch("http", WatchKind::First, None, |l| l.contains("http on "))
        .watch("status", WatchKind::Last, Some(Stream::Stderr), |l| {
            l.contains(" status ")
        })
        .isolated();
    let mut c = Process::spawn(spec).unwrap();
    let cancel = AtomicBool::new(false);
    let line = c.wait_watched("ready", LONG, &cancel).unwrap();
    assert_eq!(line, "listening on 127.0.0.1:9");
    let http = c.wait_watched("http", LONG, &cancel).unwrap();
    assert_eq!(http, "z http on listening on 127.0.0.1:7");
    let pid = c.pid();
    c.interrupt().unwrap();
    let ended = c.finish(LONG).unwrap();
    assert!(!ended.status.success() && !ended.killed, "{ended:?}");
    assert_eq!(c.watched("status").as_deref(), Some("x status a=2"));
    // Only the last stderr line is kept; stdout keeps all.
    assert_eq!(c.lines(Stream::Stderr), vec!["x status a=2".to_owned()]);
    assert_eq!(
        c.lines(Stream::Stdout),
        vec!["listening on 127.0.0.1:9".to_owned()]
    );
    let log = std::fs::read_to_string(dir.path().join("sh.log")).unwrap();
    assert!(
        log.contains("listening on") && log.contains("x status a=1"),
        "{log}"
    );
    #[cfg(target_os = "linux")]
    assert!(!teleop_supervisor::pid_alive(pid));
    let _ = pid;
}

#[test]
fn a_child_that_ignores_sigint_is_killed_after_the_deadline() {
    let mut c = Process::spawn(
        sh("trap '' INT; echo ready; while :; do sleep 0.05; done")
            .watch("ready", WatchKind::First, None, |l| l.contains("ready"))
            .watch("http", WatchKind::First, None, |l| l.contains("http on "))
            .isolated(),
    )
    .unwrap();
    let cancel = AtomicBool::new(false);
    c.wait_watched("ready", LONG, &cancel).unwrap();
    // Never printed: the wait ends at its deadline with nothing.
    let none = c.wait_watched("http", Duration::from_millis(200), &cancel);
    assert!(matches!(none, Err(WaitEnd::TimedOut)), "{none:?}");
    assert!(matches!(
        c.wait_watched("not watched", Duration::ZERO, &cancel),
        Err(WaitEnd::NotWatched(_))
    ));
    c.interrupt().unwrap();
    let ended = c.finish(Duration::from_millis(300)).unwrap();
    assert!(ended.killed, "{ended:?}");
}

#[test]
fn a_child_that_exits_before_the_line_ends_the_wait() {
    let mut c = Process::spawn(sh("echo 'bad things' >&2; exit 3").watch(
        "ready",
        WatchKind::First,
        None,
        |l| l.contains("ready"),
    ))
    .unwrap();
    let end = c.wait_watched("ready", LONG, &AtomicBool::new(false));
    match end {
        Err(WaitEnd::Ended(e)) => assert_eq!(e.status.code(), Some(3)),
        other => panic!("{other:?}"),
    }
    assert_eq!(c.lines(Stream::Stderr), vec!["bad things".to_owned()]);
}

#[test]
fn a_cancelled_wait_ends_at_once() {
    let mut c = Process::spawn(
        sh("exec sleep 30").watch("ready", WatchKind::First, None, |l| l.contains("ready")),
    )
    .unwrap();
    let end = c.wait_watched("ready", LONG, &AtomicBool::new(true));
    assert!(matches!(end, Err(WaitEnd::Cancelled)), "{end:?}");
    let ended = c.kill().unwrap();
    assert!(ended.killed);
}

#[test]
fn wait_for_finds_earlier_lines_and_ends_with_the_stream() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = Process::spawn(
        sh("read x; echo \"got $x\"; echo two; pwd >&2; echo \"$TELEOP_X\"")
            .cwd(dir.path())
            .env("TELEOP_X", "from env")
            .stdin_pipe(true),
    )
    .unwrap();
    c.send_line("one").unwrap();
    let got = c.wait_for(Stream::Stdout, LONG, |l| l.starts_with("got "));
    assert_eq!(got.as_deref(), Some("got one"));
    let ended = c.wait(LONG).unwrap().expect("it exits");
    assert!(ended.status.success());
    // The stream has ended: no wait for a line that never comes.
    assert_eq!(c.wait_for(Stream::Stdout, LONG, |l| l == "three"), None);
    assert_eq!(
        c.lines(Stream::Stdout),
        vec!["got one".to_owned(), "two".into(), "from env".into()]
    );
    let cwd = c.wait_for(Stream::Stderr, LONG, |_| true).unwrap();
    assert_eq!(
        std::fs::canonicalize(cwd).unwrap(),
        std::fs::canonicalize(dir.path()).unwrap()
    );
}
