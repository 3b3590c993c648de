//! The compiled form for the hot loop: neurons in a topological order, each a flat run of
//! connections `(source, parameter index)`, evaluated for a whole batch of input vectors at
//! once. Values are stored slot-major (`[neuron slot][lane]`) so every connection is one
//! contiguous multiply-add over the batch, which the compiler vectorises.
//!
//! The structure is compiled once per genome; the weights come with each call, so an
//! optimiser can evaluate thousands of weight vectors without recompiling or allocating.
//! Each neuron sums its connections in genome order, starting at 0.0, as the interpreter
//! does, so the two forms agree bit for bit.

mod kernel;
mod per_lane;

pub use per_lane::{LANES, LaneWorkspace, Lanes};

use super::NetworkError;
use crate::genome::{Activation, Gene, Genome};
use crate::simd::Kernel;

/// Where a connection reads from: a row of the workspace's value buffer, laid out as
/// `[inputs | a row of ones (bias) | previous step's neurons | this step's neurons]`, so
/// every source of a neuron is a row above its own.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Connection {
    row: u32,
    param: u32,
}

#[derive(Clone, Debug, PartialEq)]
struct NeuronOp {
    connections: std::ops::Range<u32>,
    activation: Activation,
}

/// A genome's structure, ready to evaluate with any weight vector of the right length.
#[derive(Clone, Debug, PartialEq)]
pub struct CompiledNetwork {
    inputs: usize,
    params: usize,
    neurons: Vec<NeuronOp>,
    connections: Vec<Connection>,
    /// Row of each output neuron.
    output_rows: Vec<u32>,
    recurrent: bool,
}

/// Reusable buffers for one network and one batch size: the value rows (inputs included,
/// so a fixed batch is loaded once) and, for recurrent networks, each lane's state.
#[derive(Clone, Debug)]
pub struct Workspace {
    lanes: usize,
    inputs: usize,
    neurons: usize,
    recurrent: bool,
    /// The rows described at [`Connection`].
    values: Vec<f64>,
    /// Each connection's weight for the current call, gathered once per call.
    weights: Vec<f64>,
    /// `weights` holds a checked weight vector.
    prepared: bool,
}

impl Workspace {
    /// Buffers for `network` evaluated on `lanes` input vectors at once; no weights yet.
    pub fn new(network: &CompiledNetwork, lanes: usize) -> Self {
        let mut values = vec![0.0; network.rows() * lanes];
        values[network.inputs * lanes..][..lanes].fill(1.0);
        Workspace {
            lanes,
            inputs: network.inputs,
            neurons: network.neurons.len(),
            recurrent: network.recurrent,
            values,
            weights: vec![0.0; network.connections.len()],
            prepared: false,
        }
    }

    /// The batch size: input vectors evaluated per call.
    pub fn lanes(&self) -> usize {
        self.lanes
    }

    /// Forgets every lane's previous step.
    pub fn reset(&mut self) {
        if self.recurrent {
            let start = (self.inputs + 1) * self.lanes;
            self.values[start..][..self.neurons * self.lanes].fill(0.0);
        }
    }

    /// Forgets lane `lane`'s previous step alone (one environment of a vectorised set
    /// starts a new episode while the others go on).
    ///
    /// # Panics
    /// When `lane` is not below [`lanes`](Self::lanes).
    pub fn reset_lane(&mut self, lane: usize) {
        assert!(lane < self.lanes, "lane {lane} of {}", self.lanes);
        if self.recurrent {
            let start = (self.inputs + 1) * self.lanes;
            for row in 0..self.neurons {
                self.values[start + row * self.lanes + lane] = 0.0;
            }
        }
    }

    /// Loads the batch's inputs, input-major: `inputs[k * lanes + lane]` is input `k` of
    /// lane `lane`. They stay until replaced.
    pub fn set_inputs(&mut self, inputs: &[f64]) -> Result<(), NetworkError> {
        let expected = self.inputs * self.lanes;
        if inputs.len() != expected {
            return Err(NetworkError::BatchShape {
                inputs: self.inputs,
                lanes: self.lanes,
                expected,
                found: inputs.len(),
            });
        }
        self.values[..expected].copy_from_slice(inputs);
        Ok(())
    }
}

impl CompiledNetwork {
    /// Compiles `genome`'s structure; its weights are not kept, each call brings its own.
    pub fn new(genome: &Genome) -> Self {
        let layout = genome.layout();
        let genes = genome.genes();
        let inputs = genome.inputs();
        let recurrent = genome.has_recurrent();
        let order = evaluation_order(genome);
        let previous_base = inputs as u32 + 1;
        let neuron_base = previous_base + if recurrent { order.len() as u32 } else { 0 };
        let mut slot_of = vec![0u32; genes.len()];
        for (slot, &g) in order.iter().enumerate() {
            slot_of[g] = slot as u32;
        }
        let mut param_of = vec![0u32; genes.len()];
        let mut params = 0u32;
        for (i, p) in param_of.iter_mut().enumerate() {
            if genome.is_optimisable(i) {
                *p = params;
                params += 1;
            }
        }
        let slot_of_id = |id| slot_of[genome.index_of(id).unwrap_or_default()];
        let mut connections = Vec::with_capacity(genes.len());
        let mut neurons = Vec::with_capacity(order.len());
        for &g in &order {
            let start = connections.len() as u32;
            for child in layout.children(g) {
                let row = match genes[child] {
                    Gene::Input { index, .. } => index,
                    Gene::Bias { .. } => inputs as u32,
                    Gene::Neuron { .. } => neuron_base + slot_of[child],
                    Gene::Forward { source, .. } => neuron_base + slot_of_id(source),
                    Gene::Recurrent { source, .. } => previous_base + slot_of_id(source),
                };
                connections.push(Connection {
                    row,
                    param: param_of[child],
                });
            }
            let activation = match genes[g] {
                Gene::Neuron { activation, .. } => activation,
                _ => Activation::Linear,
            };
            neurons.push(NeuronOp {
                connections: start..connections.len() as u32,
                activation,
            });
        }
        CompiledNetwork {
            inputs,
            params: params as usize,
            neurons,
            connections,
            output_rows: layout
                .roots()
                .iter()
                .map(|&r| neuron_base + slot_of[r])
                .collect(),
            recurrent,
        }
    }

    /// Rows of the value buffer: inputs, the ones row, previous values, current values.
    fn rows(&self) -> usize {
        let previous = if self.recurrent {
            self.neurons.len()
        } else {
            0
        };
        self.inputs + 1 + previous + self.neurons.len()
    }

    fn neuron_base(&self) -> usize {
        self.rows() - self.neurons.len()
    }

    /// Inputs the network reads.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Output neurons, one value each per lane.
    pub fn outputs(&self) -> usize {
        self.output_rows.len()
    }

    /// Length of the weight vector each call takes: one per optimisable gene.
    pub fn param_count(&self) -> usize {
        self.params
    }

    /// Neurons evaluated each step, output neurons included.
    pub fn neuron_count(&self) -> usize {
        self.neurons.len()
    }

    /// Connections of every neuron: inputs, bias, sub-neurons and jumpers.
    pub fn connection_count(&self) -> usize {
        self.connections.len()
    }

    /// Whether the genome has recurrent jumpers, so each lane keeps state between steps.
    pub fn is_recurrent(&self) -> bool {
        self.recurrent
    }

    /// Evaluates one step for every lane of the batch loaded by
    /// [`Workspace::set_inputs`]. Read the results with [`CompiledNetwork::output`].
    pub fn evaluate(&self, params: &[f64], ws: &mut Workspace) -> Result<(), NetworkError> {
        self.evaluate_with(params, ws, Kernel::Auto)
    }

    /// [`evaluate`](Self::evaluate) on a chosen kernel; every kernel gives the same bits.
    pub fn evaluate_with(
        &self,
        params: &[f64],
        ws: &mut Workspace,
        kernel: Kernel,
    ) -> Result<(), NetworkError> {
        self.prepare(params, ws)?;
        self.step(ws, kernel);
        Ok(())
    }

    /// Checks `ws` and `params` and loads the weights into `ws`, for
    /// [`evaluate_prepared`](Self::evaluate_prepared): an episodic task steps one weight
    /// vector through thousands of inputs, and needs the checks and the gathering once.
    pub fn prepare(&self, params: &[f64], ws: &mut Workspace) -> Result<(), NetworkError> {
        let lanes = ws.lanes;
        if ws.neurons != self.neurons.len()
            || ws.inputs != self.inputs
            || ws.recurrent != self.recurrent
            || ws.weights.len() != self.connections.len()
        {
            return Err(NetworkError::WorkspaceShape {
                ws_neurons: ws.neurons,
                ws_lanes: lanes,
                neurons: self.neurons.len(),
                lanes,
            });
        }
        if params.len() != self.params {
            return Err(NetworkError::ParameterCount {
                expected: self.params,
                found: params.len(),
            });
        }
        for (w, c) in ws.weights.iter_mut().zip(&self.connections) {
            *w = params[c.param as usize];
        }
        ws.prepared = true;
        Ok(())
    }

    /// One step with the weights of the last [`prepare`](Self::prepare) on `ws`, which
    /// must have been made for this network: the same bits as `evaluate`.
    pub fn evaluate_prepared(&self, ws: &mut Workspace) -> Result<(), NetworkError> {
        if !ws.prepared || ws.weights.len() != self.connections.len() {
            return Err(NetworkError::NotPrepared);
        }
        if ws.lanes == 1 {
            self.step_one_lane(ws);
        } else {
            self.step(ws, Kernel::Auto);
        }
        Ok(())
    }

    /// [`step`](Self::step) for one lane (an episode's controller): plain scalar sums and
    /// the scalar activations, which compute only the branch they need; the same bits.
    fn step_one_lane(&self, ws: &mut Workspace) {
        let base = self.neuron_base();
        let Workspace {
            values, weights, ..
        } = ws;
        for (slot, op) in self.neurons.iter().enumerate() {
            let range = op.connections.start as usize..op.connections.end as usize;
            let mut sum = 0.0;
            for (c, w) in self.connections[range.clone()].iter().zip(&weights[range]) {
                sum += values[c.row as usize] * w;
            }
            values[base + slot] = match op.activation {
                Activation::Linear => sum,
                Activation::Tanh => crate::detmath::tanh(sum),
                Activation::Sigmoid => crate::detmath::logistic(sum),
            };
        }
        if self.recurrent {
            let n = self.neurons.len();
            values.copy_within(base..base + n, self.inputs + 1);
        }
    }

    fn step(&self, ws: &mut Workspace, kernel: Kernel) {
        let lanes = ws.lanes;
        let base = self.neuron_base();
        let Workspace {
            values, weights, ..
        } = ws;
        // Every kernel does the same IEEE operations in the same order: the same bits.
        kernel::run_neurons(kernel, self, values, weights, lanes, base);
        if self.recurrent {
            let n = self.neurons.len() * lanes;
            let (above, current) = values.split_at_mut(base * lanes);
            above[(self.inputs + 1) * lanes..][..n].copy_from_slice(&current[..n]);
        }
    }

    /// Output `o` of the last [`evaluate`](Self::evaluate), one value per lane.
    pub fn output<'w>(&self, ws: &'w Workspace, o: usize) -> &'w [f64] {
        &ws.values[self.output_rows[o] as usize * ws.lanes..][..ws.lanes]
    }

    /// One input vector, one step, from a fresh state (allocates; not for the hot loop).
    pub fn evaluate_one(&self, params: &[f64], inputs: &[f64]) -> Result<Vec<f64>, NetworkError> {
        if inputs.len() != self.inputs {
            return Err(NetworkError::InputLength {
                expected: self.inputs,
                found: inputs.len(),
            });
        }
        let mut ws = Workspace::new(self, 1);
        ws.set_inputs(inputs)?;
        self.evaluate(params, &mut ws)?;
        Ok((0..self.outputs())
            .map(|o| self.output(&ws, o)[0])
            .collect())
    }
}

/// Gene indices of the neurons in an order where every neuron comes after the neurons it
/// reads at this step (tree children and forward-jumper sources): an iterative depth-first
/// post-order from the outputs, so deep genomes cannot overflow the call stack.
fn evaluation_order(genome: &Genome) -> Vec<usize> {
    let layout = genome.layout();
    let genes = genome.genes();
    let dependencies = |g: usize| -> Vec<usize> {
        layout
            .children(g)
            .filter_map(|c| match genes[c] {
                Gene::Neuron { .. } => Some(c),
                Gene::Forward { source, .. } => genome.index_of(source),
                _ => None,
            })
            .collect()
    };
    let mut visited = vec![false; genes.len()];
    let mut order = Vec::new();
    for &root in layout.roots() {
        let mut stack = vec![(root, dependencies(root), 0usize)];
        visited[root] = true;
        while let Some((node, deps, next)) = stack.last_mut() {
            if let Some(&d) = deps.get(*next) {
                *next += 1;
                if !visited[d] {
                    visited[d] = true;
                    stack.push((d, dependencies(d), 0));
                }
            } else {
                order.push(*node);
                stack.pop();
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Interpreter;
    use crate::network::interpreter::tests::thesis_example;

    /// Three lanes with different inputs (loaded input-major), and an interpreter for each.
    fn three_lanes<'g>(
        g: &'g Genome,
        net: &CompiledNetwork,
    ) -> ([[f64; 2]; 3], Workspace, Vec<Interpreter<'g>>) {
        let lanes = [[1.0, 1.0], [0.5, -2.0], [0.0, 3.0]];
        let inputs: Vec<f64> = (0..2)
            .flat_map(|k| lanes.iter().map(move |l| l[k]))
            .collect();
        let mut ws = Workspace::new(net, lanes.len());
        ws.set_inputs(&inputs).unwrap();
        let reference = lanes.iter().map(|_| Interpreter::new(g)).collect();
        (lanes, ws, reference)
    }

    #[test]
    fn thesis_example_matches_the_interpreter_over_steps_in_every_lane() {
        let g = thesis_example();
        let net = CompiledNetwork::new(&g);
        assert!(net.is_recurrent());
        assert_eq!(
            (
                net.neuron_count(),
                net.connection_count(),
                net.param_count()
            ),
            (4, 10, 10)
        );
        let (lanes, mut ws, mut reference) = three_lanes(&g, &net);
        for _step in 0..3 {
            net.evaluate(&g.weights(), &mut ws).unwrap();
            for (lane, x) in lanes.iter().enumerate() {
                let expect = reference[lane].step(x).unwrap();
                assert_eq!(net.output(&ws, 0)[lane], expect[0], "lane {lane}");
            }
        }
        ws.reset();
        net.evaluate(&g.weights(), &mut ws).unwrap();
        let fresh = Interpreter::new(&g).step(&lanes[0]).unwrap();
        assert_eq!(
            net.output(&ws, 0)[0],
            fresh[0],
            "reset forgets the previous step"
        );
    }

    /// A recurrent genome with a self-loop on a hidden neuron, one on the output, a
    /// recurrent jumper from a neuron later in the genome (deeper) and one from an
    /// earlier neuron: `N0 tanh | I0 | JR2 | N1 tanh | I1 | JR1 | N2 tanh | I2 | JR0 | JR0`.
    fn recurrent_example() -> Genome {
        let neuron = |id, inputs, weight| Gene::Neuron {
            id,
            inputs,
            activation: Activation::Tanh,
            weight,
        };
        let genes = vec![
            neuron(0, 4, 0.0),
            Gene::Input {
                index: 0,
                weight: 0.9,
            },
            Gene::Recurrent {
                source: 2,
                weight: -0.7,
            },
            neuron(1, 3, 1.3),
            Gene::Input {
                index: 1,
                weight: -1.1,
            },
            Gene::Recurrent {
                source: 1,
                weight: 0.8,
            },
            neuron(2, 2, 0.6),
            Gene::Input {
                index: 2,
                weight: 1.7,
            },
            Gene::Recurrent {
                source: 0,
                weight: -1.2,
            },
            Gene::Recurrent {
                source: 0,
                weight: 0.45,
            },
        ];
        Genome::new(3, 1, genes).unwrap()
    }

    #[test]
    fn recurrent_jumpers_agree_with_the_interpreter_over_1000_steps_and_reset_restores_step_one() {
        let g = recurrent_example();
        let net = CompiledNetwork::new(&g);
        assert!(net.is_recurrent());
        let mut ws = Workspace::new(&net, 1);
        let mut reference = Interpreter::new(&g);
        let input = |t: usize| {
            let t = t as f64;
            [
                crate::detmath::sin(0.1 * t),
                crate::detmath::cos(0.037 * t) * 1.5,
                0.2 - crate::detmath::sin(0.011 * t),
            ]
        };
        let params = g.weights();
        let mut first = None;
        let mut distinct = std::collections::BTreeSet::new();
        for t in 0..1000 {
            ws.set_inputs(&input(t)).unwrap();
            net.evaluate(&params, &mut ws).unwrap();
            let compiled = net.output(&ws, 0)[0];
            let interpreted = reference.step(&input(t)).unwrap()[0];
            assert_eq!(compiled.to_bits(), interpreted.to_bits(), "step {t}");
            first.get_or_insert(compiled);
            distinct.insert(compiled.to_bits());
        }
        assert!(
            distinct.len() > 900,
            "the state moves: {} values",
            distinct.len()
        );
        // The same input after 1000 steps gives another output: the state matters.
        ws.set_inputs(&input(0)).unwrap();
        net.evaluate(&params, &mut ws).unwrap();
        assert_ne!(net.output(&ws, 0)[0], first.unwrap());
        ws.reset();
        reference.reset();
        net.evaluate(&params, &mut ws).unwrap();
        assert_eq!(
            net.output(&ws, 0)[0],
            first.unwrap(),
            "reset restores step one"
        );
        assert_eq!(reference.step(&input(0)).unwrap()[0], first.unwrap());
    }

    /// A lane reset alone starts that lane's episode again while the others go on, to
    /// the bit of a separate network per lane.
    #[test]
    fn resetting_one_lane_restarts_that_lane_alone() {
        let g = thesis_example();
        let net = CompiledNetwork::new(&g);
        let (lanes, mut ws, mut reference) = three_lanes(&g, &net);
        for step in 0..4 {
            if step == 2 {
                ws.reset_lane(1);
                reference[1].reset();
            }
            net.evaluate(&g.weights(), &mut ws).unwrap();
            for (lane, interpreter) in reference.iter_mut().enumerate() {
                let expected = interpreter.step(&lanes[lane]).unwrap();
                for (o, value) in expected.iter().enumerate() {
                    assert_eq!(net.output(&ws, o)[lane].to_bits(), value.to_bits());
                }
            }
        }
    }

    #[test]
    fn weights_come_with_each_call() {
        let g = Genome::minimal(2, 2).unwrap();
        let net = CompiledNetwork::new(&g);
        let out = net
            .evaluate_one(&[1.0, 2.0, 3.0, 4.0], &[10.0, 100.0])
            .unwrap();
        assert_eq!(out, vec![210.0, 430.0]);
        let out = net.evaluate_one(&[0.0; 4], &[10.0, 100.0]).unwrap();
        assert_eq!(out, vec![0.0, 0.0]);
    }

    #[test]
    fn shape_mismatches_are_errors() {
        let g = Genome::minimal(2, 1).unwrap();
        let net = CompiledNetwork::new(&g);
        let mut ws = Workspace::new(&net, 4);
        assert_eq!(
            net.evaluate(&[1.0], &mut ws),
            Err(NetworkError::ParameterCount {
                expected: 2,
                found: 1
            })
        );
        assert!(matches!(
            ws.set_inputs(&[0.0; 7]),
            Err(NetworkError::BatchShape {
                expected: 8,
                found: 7,
                ..
            })
        ));
        let other = CompiledNetwork::new(&thesis_example());
        let mut wrong = Workspace::new(&other, 4);
        assert!(matches!(
            net.evaluate(&[1.0, 1.0], &mut wrong),
            Err(NetworkError::WorkspaceShape { .. })
        ));
        assert!(matches!(
            net.evaluate_one(&[1.0, 1.0], &[0.0; 3]),
            Err(NetworkError::InputLength {
                expected: 2,
                found: 3
            })
        ));
    }
}
