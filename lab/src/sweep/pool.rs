//! Running trials on `--jobs` threads: the workers take the next index from one shared atomic
//! counter, results come back in list order whatever the schedule, and the first failure stops
//! the workers from taking more work.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A failed item: its position in the list and the error (a panic becomes an error too).
#[derive(Debug)]
pub struct Failure {
    /// 0-based position of the item in the list given to [`run_parallel`].
    pub position: usize,
    /// What went wrong.
    pub error: anyhow::Error,
}

/// What one worker did: (position, result) of its items, and its failures.
type WorkerResult<R> = (Vec<(usize, R)>, Vec<Failure>);

/// Runs `work` on every item of `items` on `jobs` threads (at least one, at most one per item)
/// and returns the results in the order of `items`. When an item fails, no further items are
/// started and the failure of the earliest failed item is returned.
pub fn run_parallel<T, R, F>(items: &[T], jobs: usize, work: F) -> Result<Vec<R>, Failure>
where
    T: Sync,
    R: Send,
    F: Fn(&T) -> anyhow::Result<R> + Sync,
{
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let threads = jobs.clamp(1, items.len().max(1));
    let run_one = |i: usize| -> anyhow::Result<R> {
        match catch_unwind(AssertUnwindSafe(|| work(&items[i]))) {
            Ok(r) => r,
            Err(panic) => {
                let msg = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".to_string());
                Err(anyhow::anyhow!("panicked: {msg}"))
            }
        }
    };
    let worker = || {
        let mut done: Vec<(usize, R)> = Vec::new();
        let mut failed: Vec<Failure> = Vec::new();
        while !stop.load(Ordering::SeqCst) {
            let i = next.fetch_add(1, Ordering::SeqCst);
            if i >= items.len() {
                break;
            }
            match run_one(i) {
                Ok(r) => done.push((i, r)),
                Err(error) => {
                    stop.store(true, Ordering::SeqCst);
                    failed.push(Failure { position: i, error });
                }
            }
        }
        (done, failed)
    };
    let per_thread: Vec<WorkerResult<R>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads).map(|_| s.spawn(worker)).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("worker panics are caught"))
            .collect()
    });
    let mut done = Vec::with_capacity(items.len());
    let mut failures = Vec::new();
    for (d, f) in per_thread {
        done.extend(d);
        failures.extend(f);
    }
    if let Some(first) = failures.into_iter().min_by_key(|f| f.position) {
        return Err(first);
    }
    done.sort_by_key(|(i, _)| *i);
    debug_assert_eq!(done.len(), items.len());
    Ok(done.into_iter().map(|(_, r)| r).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_list_order_for_any_number_of_jobs() {
        let items: Vec<u64> = (0..57).collect();
        for jobs in [0, 1, 2, 3, 8, 100] {
            let out = run_parallel(&items, jobs, |x| {
                // Uneven work so that threads finish out of order.
                std::thread::sleep(std::time::Duration::from_micros((x * 37 % 11) * 50));
                Ok(x * x)
            })
            .unwrap();
            assert_eq!(
                out,
                items.iter().map(|x| x * x).collect::<Vec<_>>(),
                "{jobs}"
            );
        }
        let none: Vec<u64> = Vec::new();
        assert!(run_parallel(&none, 4, |x| Ok(*x)).unwrap().is_empty());
    }

    #[test]
    fn a_failure_stops_the_run_and_names_the_item() {
        let items: Vec<u64> = (0..1000).collect();
        let started = AtomicUsize::new(0);
        let e = run_parallel(&items, 2, |x| {
            started.fetch_add(1, Ordering::SeqCst);
            if *x == 5 {
                anyhow::bail!("bad item {x}");
            }
            std::thread::sleep(std::time::Duration::from_micros(200));
            Ok(*x)
        })
        .unwrap_err();
        assert_eq!(e.position, 5);
        assert_eq!(e.error.to_string(), "bad item 5");
        assert!(started.load(Ordering::SeqCst) < 100, "stopped early");

        let e = run_parallel(&items[..3], 3, |x| {
            if *x == 1 {
                panic!("boom {x}");
            }
            Ok(*x)
        })
        .unwrap_err();
        assert_eq!(e.position, 1);
        assert_eq!(e.error.to_string(), "panicked: boom 1");
    }
}
