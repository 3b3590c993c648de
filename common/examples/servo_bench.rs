//! One fitness evaluation of the servo task (937 poses, one thread), fast path against the
//! normative path as the baseline. Run with
//! `cargo run --release -p eant-common --example servo_bench`.

mod support;

use std::hint::black_box;

use eant_common::genome::Genome;
use eant_common::servo::{FastEvaluator, PoseSet, ServoTask};
use eant_common::simd::Kernel;
use eant_common::task::Evaluator;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn time_us(repeats: usize, iters: usize, f: impl FnMut()) -> f64 {
    support::median_seconds(repeats, iters, f) * 1e6
}

fn main() {
    let task = ServoTask::new(PoseSet::Test);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (name, genome) in [
        ("minimal 10-3", Genome::minimal(10, 3).expect("valid")),
        (
            "10-8-3 tanh",
            Genome::one_hidden_layer(10, 8, 3).expect("valid"),
        ),
    ] {
        let w: Vec<f64> = (0..genome.weight_count())
            .map(|_| rng.random_range(-0.1..0.1))
            .collect();
        let genome = genome.with_weights(&w).expect("weights fit");
        let mut fast = FastEvaluator::new(&task, &genome).expect("shape fits");
        let fast_us = time_us(15, 300, || {
            black_box(fast.error(black_box(&w)).expect("finite"));
        });
        let mut portable = FastEvaluator::new(&task, &genome)
            .expect("shape fits")
            .with_kernel(Kernel::Portable);
        let portable_us = time_us(15, 300, || {
            black_box(portable.error(black_box(&w)).expect("finite"));
        });
        let normative_us = time_us(5, 10, || {
            black_box(
                task.evaluate_genome(black_box(&genome))
                    .expect("shape fits"),
            );
        });
        println!(
            "{{\"genome\":\"{name}\",\"weights\":{},\"poses\":937,\"avx2\":{},\"fast_us_per_eval\":{fast_us:.2},\"evals_per_second\":{:.0},\"portable_us_per_eval\":{portable_us:.2},\"normative_us_per_eval\":{normative_us:.1},\"speedup\":{:.1}}}",
            genome.weight_count(),
            eant_common::simd::has_avx2(),
            1e6 / fast_us,
            normative_us / fast_us
        );
    }
}
