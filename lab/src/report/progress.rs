//! A progress bar for long sweeps, on stderr. Hidden when stderr is not a terminal or when
//! `TELEOP_NO_PROGRESS` is set; the one-line summary at the end (trials done, elapsed) is
//! printed either way.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::ffi::OsString;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The environment variable that hides the bar when set (to anything).
pub const NO_PROGRESS_ENV: &str = "TELEOP_NO_PROGRESS";

/// Progress over `total` trials. Shareable between worker threads (`inc` takes `&self`).
#[derive(Debug)]
pub struct Progress {
    bar: ProgressBar,
    label: String,
    total: u64,
    done: AtomicU64,
    start: Instant,
    finished: AtomicBool,
}

/// Whether to draw the bar, given the value of `TELEOP_NO_PROGRESS` and whether stderr is a
/// terminal.
pub fn bar_visible(no_progress: Option<OsString>, stderr_is_terminal: bool) -> bool {
    no_progress.is_none() && stderr_is_terminal
}

impl Progress {
    /// A bar over `total` trials labelled `label`, drawn on stderr unless hidden (see module).
    pub fn new(total: u64, label: &str) -> Progress {
        let visible = bar_visible(
            std::env::var_os(NO_PROGRESS_ENV),
            std::io::stderr().is_terminal(),
        );
        Progress::with_visibility(total, label, visible)
    }

    /// A progress counter that never draws a bar (the summary is still printed).
    pub fn hidden(total: u64, label: &str) -> Progress {
        Progress::with_visibility(total, label, false)
    }

    fn with_visibility(total: u64, label: &str, visible: bool) -> Progress {
        let target = if visible {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let bar = ProgressBar::with_draw_target(Some(total), target);
        let style = ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} trials, {elapsed} elapsed, eta {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        Progress {
            bar,
            label: label.to_string(),
            total,
            done: AtomicU64::new(0),
            start: Instant::now(),
            finished: AtomicBool::new(false),
        }
    }

    /// Whether the bar is drawn.
    pub fn is_visible(&self) -> bool {
        !self.bar.is_hidden()
    }

    /// One more trial done.
    pub fn inc(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
        self.bar.inc(1);
    }

    /// Shows `msg` (e.g. the trial just started) beside the bar.
    pub fn set_message(&self, msg: impl Into<String>) {
        self.bar.set_message(msg.into());
    }

    /// Trials done so far.
    pub fn done(&self) -> u64 {
        self.done.load(Ordering::Relaxed)
    }

    /// The one-line summary: "LABEL: DONE/TOTAL trials in ELAPSED".
    pub fn summary(&self) -> String {
        summary_line(&self.label, self.done(), self.total, self.start.elapsed())
    }

    /// Clears the bar and prints the summary on stderr (once; later calls only return it).
    pub fn finish(&self) -> String {
        let s = self.summary();
        if !self.finished.swap(true, Ordering::SeqCst) {
            self.bar.finish_and_clear();
            eprintln!("{s}");
        }
        s
    }
}

impl Drop for Progress {
    /// A sweep that stops early (an error) still clears the bar and says how far it got.
    fn drop(&mut self) {
        if !self.finished.swap(true, Ordering::SeqCst) {
            self.bar.finish_and_clear();
            eprintln!("{} (stopped early)", self.summary());
        }
    }
}

/// "LABEL: DONE/TOTAL trials in ELAPSED", elapsed as "12.34 s", "3 min 05 s" or "2 h 03 min".
pub fn summary_line(label: &str, done: u64, total: u64, elapsed: Duration) -> String {
    format!("{label}: {done}/{total} trials in {}", fmt_elapsed(elapsed))
}

fn fmt_elapsed(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 {
        format!("{s:.2} s")
    } else if s < 3600.0 {
        let whole = d.as_secs();
        format!("{} min {:02} s", whole / 60, whole % 60)
    } else {
        let whole = d.as_secs();
        format!("{} h {:02} min", whole / 3600, (whole % 3600) / 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visibility_follows_the_terminal_and_the_environment_variable() {
        assert!(bar_visible(None, true));
        assert!(!bar_visible(None, false));
        assert!(!bar_visible(Some("1".into()), true));
        assert!(
            !bar_visible(Some("".into()), true),
            "set, even to empty, hides it"
        );
    }

    #[test]
    fn counts_from_many_threads_and_summarises() {
        let p = Progress::hidden(10, "sweep");
        assert!(!p.is_visible());
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| {
                    for _ in 0..2 {
                        p.inc();
                    }
                });
            }
        });
        p.set_message("hc 150 ms seed 3");
        assert_eq!(p.done(), 8);
        let s = p.finish();
        assert!(s.starts_with("sweep: 8/10 trials in "), "{s}");
        assert!(s.ends_with(" s"), "{s}");
        assert_eq!(p.finish().split(" in ").next(), s.split(" in ").next());
    }

    #[test]
    fn summary_formats_elapsed_time() {
        let f = |secs: f64| summary_line("L", 3, 4, Duration::from_secs_f64(secs));
        assert_eq!(f(1.234), "L: 3/4 trials in 1.23 s");
        assert_eq!(f(185.0), "L: 3/4 trials in 3 min 05 s");
        assert_eq!(f(7380.0), "L: 3/4 trials in 2 h 03 min");
    }
}
