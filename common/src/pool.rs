//! The one way this crate runs work on threads: `items` independent pieces of CPU work
//! on up to `threads` scoped threads, each result put back in its item's slot, so the
//! results (and everything computed from them) are the same whatever the thread count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;

/// Runs `work(i)` for every `i` in `0..items` on up to `threads` threads (at least one)
/// and returns the results in item order. `done(i, &result)` is called on the calling
/// thread as each item finishes, in the order they finish (for progress reports).
pub fn run_indexed<T: Send>(
    items: usize,
    threads: usize,
    work: impl Fn(usize) -> T + Sync,
    done: impl FnMut(usize, &T),
) -> Vec<T> {
    run_indexed_until(items, threads, &AtomicBool::new(false), work, done)
        .expect("nothing sets the stop")
}

/// [`run_indexed`], but once `stop` is set no thread starts another item: the items
/// running finish, and the result is None unless every item had been run.
pub fn run_indexed_until<T: Send>(
    items: usize,
    threads: usize,
    stop: &AtomicBool,
    work: impl Fn(usize) -> T + Sync,
    mut done: impl FnMut(usize, &T),
) -> Option<Vec<T>> {
    let mut slots: Vec<Option<T>> = (0..items).map(|_| None).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        let (sender, receiver) = mpsc::channel();
        for _ in 0..threads.clamp(1, items.max(1)) {
            let (sender, next, work) = (sender.clone(), &next, &work);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let item = next.fetch_add(1, Ordering::Relaxed);
                    if item >= items || sender.send((item, work(item))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(sender);
        for (item, result) in receiver {
            done(item, &result);
            slots[item] = Some(result);
        }
    });
    slots.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_on_any_thread_count() {
        for threads in [0, 1, 3, 64] {
            let mut seen = Vec::new();
            let squares = run_indexed(10, threads, |i| i * i, |i, _| seen.push(i));
            assert_eq!(squares, (0..10).map(|i| i * i).collect::<Vec<_>>());
            seen.sort_unstable();
            assert_eq!(seen, (0..10).collect::<Vec<_>>(), "each item reported once");
        }
        assert!(run_indexed(0, 2, |i| i, |_, _| {}).is_empty());
    }

    #[test]
    fn a_stop_lets_the_running_items_finish_and_starts_no_more() {
        let stop = AtomicBool::new(false);
        let mut finished = 0;
        let stopped = run_indexed_until(
            100,
            2,
            &stop,
            |i| {
                if i == 3 {
                    stop.store(true, Ordering::Relaxed);
                }
                i
            },
            |_, _| finished += 1,
        );
        assert!(stopped.is_none());
        assert!((4..=5).contains(&finished), "{finished} items ran");
        let unstopped = run_indexed_until(5, 2, &AtomicBool::new(false), |i| i, |_, _| {});
        assert_eq!(unstopped, Some(vec![0, 1, 2, 3, 4]));
    }
}
