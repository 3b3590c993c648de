//! The reference interpreter: genes are read right to left; each pushes a value onto a
//! stack, and a neuron pops the values of its children. It is the definition that the
//! compiled form must match, so it favours literal faithfulness over speed.

use super::NetworkError;
use crate::genome::{Gene, Genome};

/// Steps one genome through time, one input vector per step.
pub struct Interpreter<'g> {
    genome: &'g Genome,
    /// A neuron's activation at the current step, by gene index.
    value: Vec<f64>,
    computed: Vec<bool>,
    /// A neuron's activation at the previous step (0 before the first and after `reset`).
    previous: Vec<f64>,
    stack: Vec<f64>,
}

impl<'g> Interpreter<'g> {
    /// An interpreter for `genome` from a fresh state: every previous value is 0.
    pub fn new(genome: &'g Genome) -> Self {
        let n = genome.len();
        Interpreter {
            genome,
            value: vec![0.0; n],
            computed: vec![false; n],
            previous: vec![0.0; n],
            stack: Vec::with_capacity(n),
        }
    }

    /// Forgets the previous step: recurrent jumpers read 0 again.
    pub fn reset(&mut self) {
        self.previous.fill(0.0);
    }

    /// Evaluates one step and returns the output neurons' values, in genome order.
    pub fn step(&mut self, inputs: &[f64]) -> Result<Vec<f64>, NetworkError> {
        if inputs.len() != self.genome.inputs() {
            return Err(NetworkError::InputLength {
                expected: self.genome.inputs(),
                found: inputs.len(),
            });
        }
        self.computed.fill(false);
        self.stack.clear();
        self.eval_range(0, self.genome.len(), inputs);
        let outputs = self
            .genome
            .layout()
            .roots()
            .iter()
            .map(|&r| self.value[r])
            .collect();
        self.previous.copy_from_slice(&self.value);
        Ok(outputs)
    }

    /// Evaluates genes `start..end` (a sequence of whole subtrees) right to left, leaving
    /// one value per subtree on the stack.
    fn eval_range(&mut self, start: usize, end: usize, inputs: &[f64]) {
        let genome = self.genome;
        for i in (start..end).rev() {
            let pushed = match genome.genes()[i] {
                Gene::Input { index, weight } => inputs[index as usize] * weight,
                Gene::Bias { weight } => 1.0 * weight,
                Gene::Recurrent { source, weight } => self.previous[self.index(source)] * weight,
                Gene::Forward { source, weight } => {
                    let s = self.index(source);
                    if !self.computed[s] {
                        // The source lies to the left and has not been reached yet:
                        // evaluate its subtree now; the scan will reuse the memoised value.
                        self.eval_range(s, genome.layout().subtree_end(s), inputs);
                        self.stack.pop();
                    }
                    self.value[s] * weight
                }
                Gene::Neuron {
                    inputs: k,
                    activation,
                    weight,
                    ..
                } => {
                    let base = self.stack.len() - k as usize;
                    // The leftmost child was pushed last: summing from the top down adds the
                    // children in genome order.
                    let sum = self.stack[base..].iter().rev().fold(0.0, |acc, &v| acc + v);
                    self.stack.truncate(base);
                    if !self.computed[i] {
                        self.value[i] = activation.apply(sum);
                        self.computed[i] = true;
                    }
                    self.value[i] * weight
                }
            };
            self.stack.push(pushed);
        }
    }

    fn index(&self, id: u32) -> usize {
        // Validation guarantees that every jumper source exists.
        self.genome.index_of(id).unwrap_or_default()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::genome::Activation;

    fn neuron(id: u32, inputs: u32, weight: f64) -> Gene {
        Gene::Neuron {
            id,
            inputs,
            activation: Activation::Linear,
            weight,
        }
    }

    /// The thesis's worked example: `N0 .6 | N1 .8 | N3 .9 | Ix .1 | Iy .4 | Iy .5 | N2 .2 |
    /// JF3 .3 | Ix .7 | Iy .8 | JR0 .2`, linear neurons, x = y = 1.
    pub(crate) fn thesis_example() -> Genome {
        let (x, y) = (0, 1);
        let genes = vec![
            neuron(0, 2, 0.6),
            neuron(1, 2, 0.8),
            neuron(3, 2, 0.9),
            Gene::Input {
                index: x,
                weight: 0.1,
            },
            Gene::Input {
                index: y,
                weight: 0.4,
            },
            Gene::Input {
                index: y,
                weight: 0.5,
            },
            neuron(2, 4, 0.2),
            Gene::Forward {
                source: 3,
                weight: 0.3,
            },
            Gene::Input {
                index: x,
                weight: 0.7,
            },
            Gene::Input {
                index: y,
                weight: 0.8,
            },
            Gene::Recurrent {
                source: 0,
                weight: 0.2,
            },
        ];
        Genome::new(2, 1, genes).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn thesis_worked_example_two_steps() {
        let g = thesis_example();
        let mut net = Interpreter::new(&g);
        // Step 1 (the recurrent jumper reads 0):
        //   N3 = .1·1 + .4·1                    = 0.5,  pushes 0.5·.9  = 0.45
        //   N1 = 0.45 + .5·1                    = 0.95, pushes 0.95·.8 = 0.76
        //   JF3 = N3 · .3 (the jumper's weight) = 0.15
        //        (the published figure uses N3's weight .9 here, which would give 0.45)
        //   N2 = 0.15 + .7 + .8 + 0·.2          = 1.65, pushes 1.65·.2 = 0.33
        //   N0 = 0.76 + 0.33                    = 1.09  (an output: its weight .6 is unused)
        let out = net.step(&[1.0, 1.0]).unwrap();
        assert_eq!(out.len(), 1);
        assert!(close(out[0], 1.09), "step 1: {}", out[0]);
        // Step 2: JR0 = N0(previous) · .2 = 1.09·.2 = 0.218
        //   N2 = 0.15 + .7 + .8 + 0.218 = 1.868, pushes 1.868·.2 = 0.3736
        //   N0 = 0.76 + 0.3736          = 1.1336
        let out = net.step(&[1.0, 1.0]).unwrap();
        assert!(close(out[0], 1.1336), "step 2: {}", out[0]);
        // After reset the recurrent jumper reads 0 again.
        net.reset();
        assert!(close(net.step(&[1.0, 1.0]).unwrap()[0], 1.09));
    }

    #[test]
    fn each_gene_pushes_its_value() {
        let act = |activation| Gene::Neuron {
            id: 1,
            inputs: 1,
            activation,
            weight: 2.0,
        };
        for (activation, expect) in [
            (Activation::Linear, 2.0 * 0.75),
            (Activation::Tanh, 2.0 * crate::detmath::tanh(0.75)),
            (Activation::Sigmoid, 2.0 * crate::detmath::logistic(0.75)),
        ] {
            // out = 3·x1 + 0.5 (bias) + 2·act(0.25·x0 + ...)
            let genes = vec![
                Gene::Neuron {
                    id: 0,
                    inputs: 3,
                    activation: Activation::Linear,
                    weight: 9.0,
                },
                Gene::Input {
                    index: 1,
                    weight: 3.0,
                },
                Gene::Bias { weight: 0.5 },
                act(activation),
                Gene::Input {
                    index: 0,
                    weight: 0.25,
                },
            ];
            let g = Genome::new(2, 1, genes).unwrap();
            let out = Interpreter::new(&g).step(&[3.0, 2.0]).unwrap();
            assert!(
                close(out[0], 6.0 + 0.5 + expect),
                "{activation:?}: {}",
                out[0]
            );
        }
    }

    #[test]
    fn a_forward_jumper_reads_a_source_to_its_right() {
        // The thesis example covers a source to the left (evaluated on demand); here output
        // 0 reads hidden neuron 2 of output 1, which the right-to-left scan reaches first.
        let genes = vec![
            neuron(0, 2, 1.0),
            Gene::Input {
                index: 0,
                weight: 1.0,
            },
            Gene::Forward {
                source: 2,
                weight: -1.0,
            },
            neuron(1, 1, 1.0),
            Gene::Neuron {
                id: 2,
                inputs: 1,
                activation: Activation::Tanh,
                weight: 3.0,
            },
            Gene::Input {
                index: 0,
                weight: 1.0,
            },
        ];
        let g = Genome::new(1, 2, genes).unwrap();
        let out = Interpreter::new(&g).step(&[0.5]).unwrap();
        assert!(close(out[0], 0.5 - crate::detmath::tanh(0.5)), "{}", out[0]);
        assert!(close(out[1], 3.0 * crate::detmath::tanh(0.5)), "{}", out[1]);
    }

    #[test]
    fn wrong_input_length_is_an_error() {
        let g = thesis_example();
        assert_eq!(
            Interpreter::new(&g).step(&[1.0]),
            Err(NetworkError::InputLength {
                expected: 2,
                found: 1
            })
        );
    }
}
