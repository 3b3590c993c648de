//! Property test over long random mutation sequences: every genome stays valid, survives
//! the JSON round trip unchanged, and its compiled form agrees with the interpreter; every
//! mutation that adds structure leaves the network's function unchanged.

use eant_common::genome::{Gene, Genome, MutationOp, MutationSettings};
use eant_common::network::{CompiledNetwork, Interpreter, Workspace};
use eant_common::simd::Kernel;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CASES: u64 = 3000;
const LANES: usize = 5;
const STEPS: usize = 3;

fn all_operators() -> MutationSettings {
    MutationSettings {
        add_recurrent_jumper: true,
        remove_connection: true,
        add_bias: true,
        ..Default::default()
    }
}

const OPS: [MutationOp; 5] = [
    MutationOp::AddSubnetwork,
    MutationOp::AddForwardJumper,
    MutationOp::AddRecurrentJumper,
    MutationOp::RemoveConnection,
    MutationOp::AddBias,
];

/// Input-major batches, one per step.
fn random_batches(rng: &mut ChaCha8Rng, inputs: usize) -> Vec<Vec<f64>> {
    (0..STEPS)
        .map(|_| {
            (0..inputs * LANES)
                .map(|_| rng.random_range(-2.0..2.0))
                .collect()
        })
        .collect()
}

/// Outputs of the reference interpreter: `[step][lane][output]`.
fn interpreted(g: &Genome, batches: &[Vec<f64>]) -> Vec<Vec<Vec<f64>>> {
    let mut nets: Vec<Interpreter> = (0..LANES).map(|_| Interpreter::new(g)).collect();
    batches
        .iter()
        .map(|batch| {
            (0..LANES)
                .map(|lane| {
                    let x: Vec<f64> = (0..g.inputs()).map(|k| batch[k * LANES + lane]).collect();
                    nets[lane].step(&x).unwrap()
                })
                .collect()
        })
        .collect()
}

fn assert_compiled_agrees(g: &Genome, batches: &[Vec<f64>], case: u64) {
    let expected = interpreted(g, batches);
    let net = CompiledNetwork::new(g);
    let mut ws = Workspace::new(&net, LANES);
    // Each kernel this CPU runs, forced, on its own state: all must give the same bits.
    let kernels = Kernel::supported();
    let mut forced_ws: Vec<Workspace> = kernels
        .iter()
        .map(|_| Workspace::new(&net, LANES))
        .collect();
    let params = g.weights();
    for (step, batch) in batches.iter().enumerate() {
        ws.set_inputs(batch).unwrap();
        for (&kernel, forced) in kernels.iter().zip(&mut forced_ws) {
            forced.set_inputs(batch).unwrap();
            net.evaluate_with(&params, forced, kernel).unwrap();
        }
        net.evaluate(&params, &mut ws).unwrap();
        for (lane, lane_expected) in expected[step].iter().enumerate() {
            for (o, &b) in lane_expected.iter().enumerate() {
                let a = net.output(&ws, o)[lane];
                for (&kernel, forced) in kernels.iter().zip(&forced_ws) {
                    assert_eq!(
                        a.to_bits(),
                        net.output(forced, o)[lane].to_bits(),
                        "case {case}: the {kernel} kernel differs"
                    );
                }
                let tolerance = 1e-12 * a.abs().max(b.abs());
                assert!(
                    (a - b).abs() <= tolerance,
                    "case {case}, step {step}, lane {lane}, output {o}: compiled {a} vs interpreted {b}\n{}",
                    g.to_json()
                );
            }
        }
    }
}

#[test]
fn random_mutation_sequences_stay_valid_round_trip_and_agree() {
    let settings = all_operators();
    let mut sizes = Vec::new();
    let (mut with_forward, mut with_recurrent) = (0u32, 0u32);
    for case in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(case);
        let inputs = rng.random_range(1..=10);
        let outputs = rng.random_range(1..=3);
        let mut g = Genome::minimal(inputs, outputs).unwrap();
        let steps = rng.random_range(1..=10);
        for _ in 0..steps {
            // Random weights, so that every part of the network carries signal.
            let w: Vec<f64> = (0..g.weight_count())
                .map(|_| rng.random_range(-1.5..1.5))
                .collect();
            g.set_weights(&w).unwrap();
            let batches = random_batches(&mut rng, inputs);
            let child = if rng.random_bool(0.2) {
                g.mutate(0.5, &settings, &mut rng).unwrap().0
            } else {
                let neurons: Vec<usize> = g.neuron_indices().collect();
                let target = neurons[rng.random_range(0..neurons.len())];
                let op = OPS[rng.random_range(0..OPS.len())];
                match g.apply_mutation(op, target, &settings, &mut rng).unwrap() {
                    Some(child) => {
                        if op != MutationOp::RemoveConnection {
                            assert_eq!(
                                interpreted(&child, &batches),
                                interpreted(&g, &batches),
                                "case {case}: {op:?} on gene {target} changed the outputs"
                            );
                        }
                        child
                    }
                    None => continue,
                }
            };
            // Valid: the genes pass validation again from scratch.
            let rebuilt = Genome::new(child.inputs(), child.outputs(), child.genes().to_vec());
            assert_eq!(rebuilt.as_ref(), Ok(&child), "case {case}");
            let back = Genome::from_json(&child.to_json()).unwrap();
            assert_eq!(back, child, "case {case}: JSON round trip");
            g = child;
        }
        let w: Vec<f64> = (0..g.weight_count())
            .map(|_| rng.random_range(-1.5..1.5))
            .collect();
        g.set_weights(&w).unwrap();
        let batches = random_batches(&mut rng, inputs);
        assert_compiled_agrees(&g, &batches, case);
        sizes.push(g.len());
        with_forward += g.genes().iter().any(|x| matches!(x, Gene::Forward { .. })) as u32;
        with_recurrent += g.has_recurrent() as u32;
    }
    assert!(
        with_forward > 300 && with_recurrent > 300,
        "jumpers must be exercised: {with_forward} genomes with forward, {with_recurrent} with recurrent jumpers"
    );
    let max = sizes.iter().max().copied().unwrap_or(0);
    assert!(
        max > 40,
        "the sequences must grow real structure (largest genome: {max} genes)"
    );
}
