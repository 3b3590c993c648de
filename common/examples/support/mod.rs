//! Timing shared by the benchmark examples.

use std::time::Instant;

/// Median over `repeats` timings of `iters` calls of `f`, in seconds per call.
pub fn median_seconds(repeats: usize, iters: usize, mut f: impl FnMut()) -> f64 {
    let mut samples: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..iters {
                f();
            }
            start.elapsed().as_secs_f64() / iters as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[repeats / 2]
}
