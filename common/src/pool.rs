//! The one way this crate runs work on threads: `items` independent pieces of CPU work
//! on up to `threads` scoped threads, each result put back in its item's slot, so the
//! results (and everything computed from them) are the same whatever the thread count.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// Runs `work(i)` for every `i` in `0..items` on up to `threads` threads (at least one)
/// and returns the results in item order. `done(i, &result)` is called on the calling
/// thread as each item finishes, in the order they finish (for progress reports).
pub fn run_indexed<T: Send>(
    items: usize,
    threads: usize,
    work: impl Fn(usize) -> T + Sync,
    mut done: impl FnMut(usize, &T),
) -> Vec<T> {
    let mut slots: Vec<Option<T>> = (0..items).map(|_| None).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        let (sender, receiver) = mpsc::channel();
        for _ in 0..threads.clamp(1, items.max(1)) {
            let (sender, next, work) = (sender.clone(), &next, &work);
            scope.spawn(move || {
                loop {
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
    slots
        .into_iter()
        .map(|slot| slot.expect("every item was run"))
        .collect()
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
}
