//! Throughput of the compiled network against the reference interpreter, on a batch of 937
//! input vectors (the servo test set's size). Run with
//! `cargo run --release -p eant-common --example network_bench`.

mod support;

use std::hint::black_box;

use eant_common::genome::Genome;
use eant_common::network::{CompiledNetwork, Interpreter, Workspace};
use eant_common::simd::Kernel;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const LANES: usize = 937;

fn time_ns(repeats: usize, iters: usize, f: impl FnMut()) -> f64 {
    support::median_seconds(repeats, iters, f) * 1e9
}

fn bench(name: &str, genome: &Genome, rng: &mut ChaCha8Rng) {
    let weights: Vec<f64> = (0..genome.weight_count())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let genome = genome.with_weights(&weights).expect("weights fit");
    let inputs: Vec<f64> = (0..genome.inputs() * LANES)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let net = CompiledNetwork::new(&genome);
    let mut ws = Workspace::new(&net, LANES);
    ws.set_inputs(&inputs).expect("shapes fit");
    let compiled = time_ns(15, 200, || {
        net.evaluate(black_box(&weights), &mut ws)
            .expect("shapes fit");
        black_box(net.output(&ws, 0));
    });
    let portable = time_ns(15, 200, || {
        net.evaluate_with(black_box(&weights), &mut ws, Kernel::Portable)
            .expect("shapes fit");
        black_box(net.output(&ws, 0));
    });
    let rows: Vec<Vec<f64>> = (0..LANES)
        .map(|lane| {
            (0..genome.inputs())
                .map(|k| inputs[k * LANES + lane])
                .collect()
        })
        .collect();
    let mut interp = Interpreter::new(&genome);
    let interpreted = time_ns(5, 5, || {
        for row in &rows {
            black_box(interp.step(black_box(row)).expect("shapes fit"));
        }
    });
    println!(
        "{{\"genome\":\"{name}\",\"weights\":{},\"lanes\":{LANES},\"compiled_ns_per_vector\":{:.2},\"compiled_us_per_batch\":{:.2},\"portable_ns_per_vector\":{:.2},\"interpreter_ns_per_vector\":{:.1},\"speedup\":{:.1}}}",
        genome.weight_count(),
        compiled / LANES as f64,
        compiled / 1e3,
        portable / LANES as f64,
        interpreted / LANES as f64,
        interpreted / compiled
    );
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    bench(
        "minimal 10-3",
        &Genome::minimal(10, 3).expect("valid"),
        &mut rng,
    );
    bench(
        "10-8-3 tanh",
        &Genome::one_hidden_layer(10, 8, 3).expect("valid"),
        &mut rng,
    );
}
