//! The loops of a network step over the lanes of a batch, compiled for each SIMD kernel:
//! per lane the same operations in the same order, so every kernel gives the same bits.

use super::CompiledNetwork;
use crate::detmath;
use crate::genome::Activation;
use crate::simd::kernel_fn;

/// Connections summed per pass over the lanes.
const GROUP: usize = 8;

kernel_fn! {
    pub(super) fn run_neurons<R>(
        network: &CompiledNetwork,
        values: &mut [f64],
        weights: &[f64],
        lanes: usize,
        base: usize
    ) {
        // Lanes in blocks, so that one block's rows of every neuron stay in the L1 cache
        // while the whole network runs over it; lanes are independent, so the bits are
        // those of one pass over all lanes.
        let mut start = 0;
        while start < lanes {
            let width = LANE_BLOCK.min(lanes - start);
            run_block::<R>(network, values, weights, lanes, base, start, width);
            start += width;
        }
    }
}

/// The lanes per block of [`run_neurons`]: 24 rows of 128 doubles fill 24 KiB.
const LANE_BLOCK: usize = 256;

/// Every neuron of `network` over lanes `start..start + width`.
#[inline(always)]
fn run_block<R: detmath::ExactResidual>(
    network: &CompiledNetwork,
    values: &mut [f64],
    weights: &[f64],
    lanes: usize,
    base: usize,
    start: usize,
    width: usize,
) {
    for (slot, op) in network.neurons.iter().enumerate() {
        // Every source row lies above this neuron's row, in `done`.
        let (done, rest) = values.split_at_mut((base + slot) * lanes);
        let out = &mut rest[start..start + width];
        let range = op.connections.start as usize..op.connections.end as usize;
        // Summed from 0.0 over the connections in genome order, as the interpreter
        // does; up to GROUP connections per pass over the lanes, so the partial sums
        // make one round trip through memory per group instead of one per connection.
        let connections = &network.connections[range.clone()];
        let mut fresh = true;
        for (c, w) in connections.chunks(GROUP).zip(weights[range].chunks(GROUP)) {
            let row = |k: usize| &done[c[k].row as usize * lanes + start..][..width];
            macro_rules! pass {
                ($($k:literal)+) => {
                    accumulate(out, [$(row($k)),+], [$(w[$k]),+], fresh)
                };
            }
            match w.len() {
                8 => pass!(0 1 2 3 4 5 6 7),
                7 => pass!(0 1 2 3 4 5 6),
                6 => pass!(0 1 2 3 4 5),
                5 => pass!(0 1 2 3 4),
                4 => pass!(0 1 2 3),
                3 => pass!(0 1 2),
                2 => pass!(0 1),
                _ => pass!(0),
            }
            fresh = false;
        }
        if fresh {
            out.fill(0.0);
        }
        // One plain loop per activation, each the scalar function's bits on wider
        // registers (a `for_each` would be a call compiled for the baseline target).
        match op.activation {
            Activation::Linear => {}
            Activation::Tanh => {
                for v in out.iter_mut() {
                    *v = detmath::tanh_branch_free_with::<R>(*v);
                }
            }
            Activation::Sigmoid => {
                for v in out.iter_mut() {
                    *v = detmath::logistic_with::<R>(*v);
                }
            }
        }
    }
}

/// `out[l] = (((start + x₀[l]·w₀) + x₁[l]·w₁) + …)`, where `start` is 0.0 for the first
/// connections of a neuron and the partial sum so far otherwise.
#[inline(always)]
fn accumulate<const K: usize>(out: &mut [f64], xs: [&[f64]; K], ws: [f64; K], fresh: bool) {
    let n = out.len();
    let xs = xs.map(|x| &x[..n]);
    if fresh {
        for (l, o) in out.iter_mut().enumerate() {
            let mut acc = 0.0;
            for k in 0..K {
                acc += xs[k][l] * ws[k];
            }
            *o = acc;
        }
    } else {
        for (l, o) in out.iter_mut().enumerate() {
            let mut acc = *o;
            for k in 0..K {
                acc += xs[k][l] * ws[k];
            }
            *o = acc;
        }
    }
}
