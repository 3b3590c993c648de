//! One structure, [`LANES`] weight vectors: the networks of several candidates stepped
//! side by side, lane `l` holding candidate `l`'s weights and values. An episodic task
//! (the pole benchmarks) steps one network per candidate through thousands of dependent
//! steps, so one episode cannot fill a vector register; several episodes can.
//!
//! Per lane, every neuron sums its connections from 0.0 in genome order and applies the
//! same activation as [`CompiledNetwork::evaluate`], so each lane has the one-lane bits.

use super::{CompiledNetwork, NetworkError, Workspace};
use crate::detmath;
use crate::genome::Activation;

/// Networks per batch: one AVX-512 register of doubles (two AVX2, four SSE2).
pub const LANES: usize = 8;

/// One value per lane.
pub type Lanes = [f64; LANES];

/// The value rows (laid out as [`CompiledNetwork`]'s workspace: inputs, ones, previous
/// step, this step) and each connection's weight, one column per lane.
#[derive(Clone, Debug)]
pub struct LaneWorkspace {
    inputs: usize,
    params: usize,
    previous: std::ops::Range<usize>,
    values: Vec<Lanes>,
    weights: Vec<Lanes>,
}

impl LaneWorkspace {
    /// Every lane with zero weights and a fresh state.
    pub fn new(network: &CompiledNetwork) -> Self {
        let mut values = vec![[0.0; LANES]; network.rows()];
        values[network.inputs] = [1.0; LANES];
        let previous_start = network.inputs + 1;
        let previous = if network.recurrent {
            previous_start..previous_start + network.neurons.len()
        } else {
            previous_start..previous_start
        };
        LaneWorkspace {
            inputs: network.inputs,
            params: network.params,
            previous,
            values,
            weights: vec![[0.0; LANES]; network.connections.len()],
        }
    }

    /// Gives lane `lane` the weights `params` and forgets its previous step.
    pub fn load(
        &mut self,
        network: &CompiledNetwork,
        lane: usize,
        params: &[f64],
    ) -> Result<(), NetworkError> {
        if params.len() != network.params || params.len() != self.params {
            return Err(NetworkError::ParameterCount {
                expected: network.params,
                found: params.len(),
            });
        }
        for (w, c) in self.weights.iter_mut().zip(&network.connections) {
            w[lane] = params[c.param as usize];
        }
        self.reset_lane(lane);
        Ok(())
    }

    /// Forgets lane `lane`'s previous step (a recurrent network's state).
    pub fn reset_lane(&mut self, lane: usize) {
        for row in &mut self.values[self.previous.clone()] {
            row[lane] = 0.0;
        }
    }

    /// Copies lane `lane`'s values (a recurrent network's state among them) into the
    /// one-lane workspace `ws` of the same network, which then steps on as the lane would.
    pub fn copy_lane_into(&self, lane: usize, ws: &mut Workspace) -> Result<(), NetworkError> {
        if ws.lanes != 1 || ws.values.len() != self.values.len() {
            return Err(NetworkError::WorkspaceShape {
                ws_neurons: ws.neurons,
                ws_lanes: ws.lanes,
                neurons: self.values.len() - self.inputs - 1 - self.previous.len(),
                lanes: 1,
            });
        }
        for (v, row) in ws.values.iter_mut().zip(&self.values) {
            *v = row[lane];
        }
        Ok(())
    }

    /// Input `k` of every lane, to be written before a step.
    #[inline(always)]
    pub fn input_mut(&mut self, k: usize) -> &mut Lanes {
        debug_assert!(k < self.inputs);
        &mut self.values[k]
    }
}

impl CompiledNetwork {
    /// One step of every lane of `ws` (made for this network). Always inlined, so that it
    /// takes the SIMD kernel of the loop that calls it, whose [`detmath::ExactResidual`]
    /// it uses (the bits are the same with either).
    #[inline(always)]
    pub fn step_lanes<R: detmath::ExactResidual>(&self, ws: &mut LaneWorkspace) {
        let base = self.neuron_base();
        for (slot, op) in self.neurons.iter().enumerate() {
            let range = op.connections.start as usize..op.connections.end as usize;
            let mut sum = [0.0; LANES];
            for (c, w) in self.connections[range.clone()]
                .iter()
                .zip(&ws.weights[range])
            {
                let x = ws.values[c.row as usize];
                for l in 0..LANES {
                    sum[l] += x[l] * w[l];
                }
            }
            match op.activation {
                Activation::Linear => {}
                Activation::Tanh => {
                    for v in &mut sum {
                        *v = detmath::tanh_branch_free_with::<R>(*v);
                    }
                }
                Activation::Sigmoid => {
                    for v in &mut sum {
                        *v = detmath::logistic_with::<R>(*v);
                    }
                }
            }
            ws.values[base + slot] = sum;
        }
        let previous = ws.previous.clone();
        if !previous.is_empty() {
            ws.values
                .copy_within(base..base + previous.len(), previous.start);
        }
    }

    /// Output `o` of every lane after [`step_lanes`](Self::step_lanes).
    #[inline(always)]
    pub fn output_lanes<'w>(&self, ws: &'w LaneWorkspace, o: usize) -> &'w Lanes {
        &ws.values[self.output_rows[o] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::genome::{Gene, Genome};
    use crate::network::interpreter::tests::thesis_example;

    /// A recurrent network with hidden tanh and sigmoid neurons: every lane, with its own
    /// weights, matches the one-lane compiled form step after step.
    #[test]
    fn every_lane_has_the_one_lane_bits() {
        // The thesis example (forward and recurrent jumpers), one neuron a sigmoid.
        let thesis = thesis_example();
        let genes = thesis
            .genes()
            .iter()
            .map(|&g| match g {
                Gene::Neuron {
                    id: 1,
                    inputs,
                    weight,
                    ..
                } => Gene::Neuron {
                    id: 1,
                    inputs,
                    activation: Activation::Sigmoid,
                    weight,
                },
                other => other,
            })
            .collect();
        let genome = Genome::new(thesis.inputs(), thesis.outputs(), genes).expect("valid");
        let network = CompiledNetwork::new(&genome);
        let params = network.param_count();
        let weights: Vec<Vec<f64>> = (0..LANES)
            .map(|l| {
                (0..params)
                    .map(|p| ((l * 7 + p * 3) % 11) as f64 / 4.0 - 1.2)
                    .collect()
            })
            .collect();
        let mut lanes = LaneWorkspace::new(&network);
        let mut singles: Vec<Workspace> = weights
            .iter()
            .map(|w| {
                let mut ws = Workspace::new(&network, 1);
                network.prepare(w, &mut ws).expect("prepared");
                ws
            })
            .collect();
        for (l, w) in weights.iter().enumerate() {
            lanes.load(&network, l, w).expect("loaded");
        }
        for step in 0..20 {
            for k in 0..network.inputs() {
                let x: Lanes = std::array::from_fn(|l| ((step * 5 + k + l) % 9) as f64 - 4.0);
                *lanes.input_mut(k) = x;
            }
            network.step_lanes::<detmath::SeparateProducts>(&mut lanes);
            for (l, ws) in singles.iter_mut().enumerate() {
                let x: Vec<f64> = (0..network.inputs()).map(|k| lanes.values[k][l]).collect();
                ws.set_inputs(&x).expect("inputs");
                network.evaluate_prepared(ws).expect("step");
                for o in 0..network.outputs() {
                    assert_eq!(
                        network.output_lanes(&lanes, o)[l].to_bits(),
                        network.output(ws, o)[0].to_bits(),
                        "lane {l}, output {o}, step {step}"
                    );
                }
            }
        }
        // A lane handed to the one-lane form steps on with the same bits.
        let mut handed = Workspace::new(&network, 1);
        network.prepare(&weights[3], &mut handed).expect("prepared");
        lanes.copy_lane_into(3, &mut handed).expect("same network");
        network.step_lanes::<detmath::SeparateProducts>(&mut lanes);
        network.evaluate_prepared(&mut handed).expect("step");
        assert_eq!(
            network.output_lanes(&lanes, 0)[3].to_bits(),
            network.output(&handed, 0)[0].to_bits()
        );
        assert!(
            lanes
                .copy_lane_into(0, &mut Workspace::new(&network, 2))
                .is_err()
        );
        assert!(
            LaneWorkspace::new(&network)
                .load(&network, 0, &weights[0][1..])
                .is_err()
        );
    }
}
