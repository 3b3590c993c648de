//! The symmetric eigendecomposition CMA-ES runs, against nalgebra's in the same run, on
//! covariance-like matrices (a rotated ellipsoid of condition 1e6, and identity plus a
//! small perturbation, as C is near the start). Prints one JSON line per (matrix, n) with
//! the median time of each over 15 repetitions. Run with
//! `cargo run --release -p eant-common --example eigen_bench`.

use std::hint::black_box;
use std::time::Instant;

use eant_common::optim::eigen::{EigenWork, symmetric_eigen};
use eant_common::simd::Kernel;
use nalgebra::DMatrix;

const REPETITIONS: usize = 15;

/// Deterministic entries in [-1, 1).
fn hashed(i: usize, j: usize, seed: usize) -> f64 {
    let h = ((i * 31 + j * 17 + seed * 7919) as u64).wrapping_mul(2654435761) % 2000;
    h as f64 / 1000.0 - 1.0
}

fn near_identity(n: usize) -> Vec<f64> {
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..=j {
            let v = 1e-2 * hashed(i.min(j), i.max(j), 1) + if i == j { 1.0 } else { 0.0 };
            a[j * n + i] = v;
            a[i * n + j] = v;
        }
    }
    a
}

fn rotated_ellipsoid(n: usize) -> Vec<f64> {
    let (mut values, mut basis) = (vec![0.0; n], vec![0.0; n * n]);
    let mut random = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..=j {
            random[j * n + i] = hashed(i, j, 2);
            random[i * n + j] = hashed(i, j, 2);
        }
    }
    assert!(symmetric_eigen(
        Kernel::Auto,
        &random,
        &mut values,
        &mut basis,
        &mut EigenWork::default()
    ));
    let scale: Vec<f64> = (0..n)
        // A benchmark's test matrix, no fitness: libm is fine here.
        .map(|k| {
            #[allow(clippy::disallowed_methods)]
            10f64.powf(6.0 * k as f64 / (n - 1) as f64)
        })
        .collect();
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            a[j * n + i] = (0..n)
                .map(|k| basis[k * n + i] * scale[k] * basis[k * n + j])
                .sum();
        }
    }
    for j in 0..n {
        for i in 0..j {
            a[i * n + j] = a[j * n + i];
        }
    }
    a
}

fn median_us(mut run: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..REPETITIONS)
        .map(|_| {
            let start = Instant::now();
            run();
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[REPETITIONS / 2]
}

fn main() {
    for n in [10, 30, 100] {
        for (name, a) in [
            ("near_identity", near_identity(n)),
            ("ellipsoid_1e6", rotated_ellipsoid(n)),
        ] {
            let (mut values, mut vectors, mut work) =
                (vec![0.0; n], vec![0.0; n * n], EigenWork::default());
            let ours = median_us(|| {
                assert!(symmetric_eigen(
                    Kernel::Auto,
                    black_box(&a),
                    &mut values,
                    &mut vectors,
                    &mut work
                ));
            });
            let portable = median_us(|| {
                assert!(symmetric_eigen(
                    Kernel::Portable,
                    black_box(&a),
                    &mut values,
                    &mut vectors,
                    &mut work
                ));
            });
            let matrix = DMatrix::from_column_slice(n, n, &a);
            let nalgebra = median_us(|| {
                black_box(black_box(&matrix).clone().symmetric_eigen());
            });
            println!(
                "{{\"matrix\":\"{name}\",\"n\":{n},\"ours_us\":{ours:.1},\"ours_portable_us\":{portable:.1},\"nalgebra_us\":{nalgebra:.1},\"speedup\":{:.2}}}",
                nalgebra / ours
            );
        }
    }
}
