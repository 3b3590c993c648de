//! The Common Genetic Encoding: a linear genome in prefix order (docs/genome.md).
//!
//! A [`Genome`] can only be built through validation, so every value of the type obeys
//! every rule of the encoding; the derived [`Layout`] (parents, depths, subtree ends)
//! travels with it.

mod json;
mod lineage;
mod mutate;
mod validate;

pub use json::{FORMAT, JsonError};
pub use mutate::{AppliedMutation, MutationError, MutationOp, MutationSettings};
pub use validate::{GenomeError, Layout, MAX_GENES, Rule};

/// Transfer function of a neuron.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// The identity.
    Linear,
    /// The hyperbolic tangent.
    Tanh,
    /// The logistic function 1 / (1 + e^(−x)).
    Sigmoid,
}

impl Activation {
    /// The function at `x`, computed with [`crate::detmath`] so every machine gets the same bits.
    #[inline]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Linear => x,
            Activation::Tanh => crate::detmath::tanh(x),
            Activation::Sigmoid => crate::detmath::logistic(x),
        }
    }

    /// The lower-case name used in genome JSON: `linear`, `tanh` or `sigmoid`.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Linear => "linear",
            Activation::Tanh => "tanh",
            Activation::Sigmoid => "sigmoid",
        }
    }

    /// The activation called `name` (as [`Self::name`] gives it), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "linear" => Some(Activation::Linear),
            "tanh" => Some(Activation::Tanh),
            "sigmoid" => Some(Activation::Sigmoid),
            _ => None,
        }
    }
}

/// Identifier of a neuron, unique within a genome.
pub type NeuronId = u32;

/// One gene of the linear genome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gene {
    /// Pops `inputs` values, sums them, applies `activation`; pushes value × `weight`.
    Neuron {
        /// The neuron's id, unique in the genome.
        id: NeuronId,
        /// How many child subtrees it has (at least 1).
        inputs: u32,
        /// Its transfer function.
        activation: Activation,
        /// The factor on its pushed value; an output neuron's is never read or optimised.
        weight: f64,
    },
    /// Pushes input `index` × `weight`.
    Input {
        /// The index into the task's input vector.
        index: u32,
        /// The factor on the input.
        weight: f64,
    },
    /// Pushes 1.0 × `weight`.
    Bias {
        /// The bias value pushed.
        weight: f64,
    },
    /// Pushes the source neuron's value at this step × `weight`.
    Forward {
        /// The id of the neuron read; it must lie deeper than the neuron this gene feeds.
        source: NeuronId,
        /// The jumper's own factor (the source's weight is not used).
        weight: f64,
    },
    /// Pushes the source neuron's value at the previous step × `weight`.
    Recurrent {
        /// The id of the neuron read (any neuron, the fed one included).
        source: NeuronId,
        /// The jumper's own factor (the source's weight is not used).
        weight: f64,
    },
}

impl Gene {
    /// The gene's weight, whatever its kind.
    pub fn weight(&self) -> f64 {
        match *self {
            Gene::Neuron { weight, .. }
            | Gene::Input { weight, .. }
            | Gene::Bias { weight }
            | Gene::Forward { weight, .. }
            | Gene::Recurrent { weight, .. } => weight,
        }
    }

    fn weight_mut(&mut self) -> &mut f64 {
        match self {
            Gene::Neuron { weight, .. }
            | Gene::Input { weight, .. }
            | Gene::Bias { weight }
            | Gene::Forward { weight, .. }
            | Gene::Recurrent { weight, .. } => weight,
        }
    }

    /// Whether this is a neuron gene.
    pub fn is_neuron(&self) -> bool {
        matches!(self, Gene::Neuron { .. })
    }

    /// The neuron's id, for neuron genes.
    pub fn neuron_id(&self) -> Option<NeuronId> {
        match *self {
            Gene::Neuron { id, .. } => Some(id),
            _ => None,
        }
    }
}

/// A validated genome: `genes` in prefix order, for a task with `inputs` inputs and
/// `outputs` outputs (the output neurons are the roots, in genome order).
#[derive(Clone, Debug, PartialEq)]
pub struct Genome {
    inputs: usize,
    outputs: usize,
    genes: Vec<Gene>,
    layout: Layout,
}

/// One input gene per input, in order, all weights 0.
fn input_genes(inputs: usize) -> impl Iterator<Item = Gene> {
    (0..inputs as u32).map(|index| Gene::Input { index, weight: 0.0 })
}

/// Neuron `id` fed by every input, a bias and the previous values of the neurons
/// `remembered`, all weights 0.
fn fed_by_every_input(
    id: NeuronId,
    inputs: usize,
    activation: Activation,
    remembered: &[NeuronId],
) -> Vec<Gene> {
    let mut genes = vec![Gene::Neuron {
        id,
        inputs: (inputs + 1 + remembered.len()) as u32,
        activation,
        weight: 0.0,
    }];
    genes.extend(input_genes(inputs));
    genes.push(Gene::Bias { weight: 0.0 });
    genes.extend(remembered.iter().map(|&source| Gene::Recurrent {
        source,
        weight: 0.0,
    }));
    genes
}

/// The recurrent connections of a fixed one-hidden-layer network (`initial_recurrence`):
/// the layer that carries them is the hidden one, or the outputs when there is none.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Recurrence {
    /// None: a feed-forward network.
    #[default]
    #[serde(rename = "none")]
    FeedForward,
    /// Each neuron of the layer is fed by its own previous value.
    #[serde(rename = "self")]
    SelfLoops,
    /// Each neuron of the layer is fed by the previous values of all of them (Elman's
    /// simple recurrent network).
    #[serde(rename = "full")]
    Full,
}

impl Recurrence {
    /// The name as written in the config: `none`, `self` or `full`.
    pub fn name(self) -> &'static str {
        match self {
            Recurrence::FeedForward => "none",
            Recurrence::SelfLoops => "self",
            Recurrence::Full => "full",
        }
    }

    /// Whether the network stays feed-forward.
    pub fn is_feed_forward(&self) -> bool {
        *self == Recurrence::FeedForward
    }

    /// The neurons whose previous values feed neuron `id` of a layer `layer`.
    fn remembered(self, id: NeuronId, layer: &[NeuronId]) -> Vec<NeuronId> {
        match self {
            Recurrence::FeedForward => Vec::new(),
            Recurrence::SelfLoops => vec![id],
            Recurrence::Full => layer.to_vec(),
        }
    }
}

impl Genome {
    /// Validates `genes` against every rule of the encoding.
    pub fn new(inputs: usize, outputs: usize, genes: Vec<Gene>) -> Result<Self, GenomeError> {
        let layout = validate::validate(inputs, outputs, &genes)?;
        Ok(Genome {
            inputs,
            outputs,
            genes,
            layout,
        })
    }

    /// The minimal structure: `outputs` linear output neurons (ids 0..outputs), each fed by
    /// every input, all weights 0.
    pub fn minimal(inputs: usize, outputs: usize) -> Result<Self, GenomeError> {
        Self::minimal_with(inputs, outputs, Activation::Linear)
    }

    /// The minimal structure with `activation` on its output neurons.
    pub fn minimal_with(
        inputs: usize,
        outputs: usize,
        activation: Activation,
    ) -> Result<Self, GenomeError> {
        let mut genes = Vec::with_capacity(outputs * (inputs + 1));
        for o in 0..outputs {
            genes.push(Gene::Neuron {
                id: o as NeuronId,
                inputs: inputs as u32,
                activation,
                weight: 0.0,
            });
            genes.extend(input_genes(inputs));
        }
        Genome::new(inputs, outputs, genes)
    }

    /// y_t = tanh(w · x_t + v · y_{t−1}): one tanh output fed by every input and by its
    /// own previous value, all weights 0; the smallest network with memory.
    pub fn self_loop(inputs: usize) -> Result<Self, GenomeError> {
        let mut genes = vec![
            Gene::Neuron {
                id: 0,
                inputs: inputs as u32 + 1,
                activation: Activation::Tanh,
                weight: 0.0,
            },
            Gene::Recurrent {
                source: 0,
                weight: 0.0,
            },
        ];
        genes.extend(input_genes(inputs));
        Genome::new(inputs, 1, genes)
    }

    /// A fully connected network with one hidden layer of `hidden` tanh neurons, each with
    /// a bias, and `outputs` linear outputs, each with a bias; all weights 0. The hidden
    /// neurons live under output 0; the other outputs read them through forward jumpers.
    pub fn one_hidden_layer(
        inputs: usize,
        hidden: usize,
        outputs: usize,
    ) -> Result<Self, GenomeError> {
        Self::one_hidden_layer_with(inputs, hidden, outputs, Activation::Linear)
    }

    /// [`one_hidden_layer`](Self::one_hidden_layer) with `output_activation` on the
    /// outputs. With no hidden neuron it is the single layer: every input and a bias
    /// wired to each output.
    pub fn one_hidden_layer_with(
        inputs: usize,
        hidden: usize,
        outputs: usize,
        output_activation: Activation,
    ) -> Result<Self, GenomeError> {
        Self::one_hidden_layer_recurrent(
            inputs,
            hidden,
            outputs,
            output_activation,
            Recurrence::FeedForward,
        )
    }

    /// [`one_hidden_layer_with`](Self::one_hidden_layer_with) with `recurrence` on its
    /// hidden layer (with no hidden neuron, on its outputs), those weights 0 too.
    pub fn one_hidden_layer_recurrent(
        inputs: usize,
        hidden: usize,
        outputs: usize,
        output_activation: Activation,
        recurrence: Recurrence,
    ) -> Result<Self, GenomeError> {
        if hidden == 0 {
            let layer: Vec<NeuronId> = (0..outputs as NeuronId).collect();
            let genes = layer
                .iter()
                .flat_map(|&o| {
                    let remembered = recurrence.remembered(o, &layer);
                    fed_by_every_input(o, inputs, output_activation, &remembered)
                })
                .collect();
            return Genome::new(inputs, outputs, genes);
        }
        let hidden_id = |h: usize| (outputs + h) as NeuronId;
        let layer: Vec<NeuronId> = (0..hidden).map(hidden_id).collect();
        let mut genes = Vec::new();
        for o in 0..outputs {
            genes.push(Gene::Neuron {
                id: o as NeuronId,
                inputs: hidden as u32 + 1,
                activation: output_activation,
                weight: 0.0,
            });
            for h in 0..hidden {
                if o == 0 {
                    let remembered = recurrence.remembered(hidden_id(h), &layer);
                    genes.extend(fed_by_every_input(
                        hidden_id(h),
                        inputs,
                        Activation::Tanh,
                        &remembered,
                    ));
                } else {
                    genes.push(Gene::Forward {
                        source: hidden_id(h),
                        weight: 0.0,
                    });
                }
            }
            genes.push(Gene::Bias { weight: 0.0 });
        }
        Genome::new(inputs, outputs, genes)
    }

    /// The number of task inputs it reads.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The number of outputs (its root neurons).
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// The genes, in prefix order.
    pub fn genes(&self) -> &[Gene] {
        &self.genes
    }

    /// The structure derived at validation: each gene's parent, depth and subtree end.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The number of genes.
    pub fn len(&self) -> usize {
        self.genes.len()
    }

    /// Whether the genome has no genes.
    pub fn is_empty(&self) -> bool {
        self.genes.is_empty()
    }

    /// The number of neuron genes, outputs included.
    pub fn neuron_count(&self) -> usize {
        self.genes.iter().filter(|g| g.is_neuron()).count()
    }

    /// Whether any gene is a recurrent jumper, so the network has memory between steps.
    pub fn has_recurrent(&self) -> bool {
        self.genes
            .iter()
            .any(|g| matches!(g, Gene::Recurrent { .. }))
    }

    /// Whether gene `index` carries an optimisable weight (every gene but the output neurons).
    pub fn is_optimisable(&self, index: usize) -> bool {
        self.layout.parent(index).is_some()
    }

    /// Number of optimisable weights.
    pub fn weight_count(&self) -> usize {
        self.genes.len() - self.outputs
    }

    /// The optimisable weights, in genome order.
    pub fn weights(&self) -> Vec<f64> {
        (0..self.genes.len())
            .filter(|&i| self.is_optimisable(i))
            .map(|i| self.genes[i].weight())
            .collect()
    }

    /// Replaces the optimisable weights; the length must match and every weight be finite.
    pub fn set_weights(&mut self, weights: &[f64]) -> Result<(), GenomeError> {
        let expected = self.weight_count();
        if weights.len() != expected {
            return Err(GenomeError::WeightCount {
                expected,
                found: weights.len(),
            });
        }
        if let Some(position) = weights.iter().position(|w| !w.is_finite()) {
            return Err(GenomeError::NonFiniteParameter { position });
        }
        let layout = &self.layout;
        let targets = (0..self.genes.len()).filter(|&i| layout.parent(i).is_some());
        for (i, &w) in targets.zip(weights) {
            *self.genes[i].weight_mut() = w;
        }
        Ok(())
    }

    /// A copy with `weights` in place of the optimisable weights.
    pub fn with_weights(&self, weights: &[f64]) -> Result<Self, GenomeError> {
        let mut g = self.clone();
        g.set_weights(weights)?;
        Ok(g)
    }

    /// The gene index of every neuron, in genome order.
    pub fn neuron_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.genes
            .iter()
            .enumerate()
            .filter(|(_, g)| g.is_neuron())
            .map(|(i, _)| i)
    }

    /// Gene index of the neuron with `id`.
    pub fn index_of(&self, id: NeuronId) -> Option<usize> {
        self.layout.index_of(id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimal_genome_has_one_linear_neuron_per_output_fed_by_every_input() {
        let g = Genome::minimal(10, 3).unwrap();
        assert_eq!(g.len(), 33);
        assert_eq!(g.neuron_count(), 3);
        assert_eq!(g.weight_count(), 30);
        assert!(g.weights().iter().all(|&w| w == 0.0));
        for (o, &root) in g.layout().roots().iter().enumerate() {
            assert_eq!(
                g.genes()[root],
                Gene::Neuron {
                    id: o as u32,
                    inputs: 10,
                    activation: Activation::Linear,
                    weight: 0.0
                }
            );
        }
    }

    #[test]
    fn one_hidden_layer_has_the_weights_of_a_biased_mlp() {
        let g = Genome::one_hidden_layer(10, 8, 3).unwrap();
        assert_eq!(g.weight_count(), 8 * 11 + 3 * 9);
        assert_eq!(g.neuron_count(), 11);
        assert_eq!(g.layout().roots().len(), 3);
        let linear = Genome::one_hidden_layer(10, 0, 3).unwrap();
        assert_eq!((linear.weight_count(), linear.neuron_count()), (3 * 11, 3));
        let tanh_out = Genome::one_hidden_layer_with(6, 4, 1, Activation::Tanh).unwrap();
        assert_eq!(tanh_out.weight_count(), 4 * 7 + 5);
        assert!(matches!(
            tanh_out.genes()[0],
            Gene::Neuron {
                activation: Activation::Tanh,
                ..
            }
        ));
    }

    #[test]
    fn recurrent_hidden_layers_remember_what_the_feed_forward_one_forgets() {
        let counts = |hidden, recurrence| {
            let g = Genome::one_hidden_layer_recurrent(2, hidden, 2, Activation::Tanh, recurrence)
                .unwrap();
            (g.weight_count(), g.has_recurrent())
        };
        assert_eq!(counts(4, Recurrence::FeedForward), (4 * 3 + 2 * 5, false));
        assert_eq!(counts(4, Recurrence::SelfLoops), (4 * 4 + 2 * 5, true));
        assert_eq!(counts(4, Recurrence::Full), (4 * 7 + 2 * 5, true));
        // With no hidden layer the outputs carry the loops.
        assert_eq!(counts(0, Recurrence::SelfLoops), (2 * 4, true));
        assert_eq!(counts(0, Recurrence::Full), (2 * 5, true));

        // One hidden neuron, one input, a linear output that copies it: with its self-loop
        // weight set, the output still answers an input that is gone.
        let mut g =
            Genome::one_hidden_layer_recurrent(1, 1, 1, Activation::Linear, Recurrence::SelfLoops)
                .unwrap();
        let genes = g.genes().to_vec();
        let weights: Vec<f64> = genes
            .iter()
            .enumerate()
            .filter(|&(i, _)| g.is_optimisable(i))
            .map(|(_, gene)| match gene {
                Gene::Neuron { .. } | Gene::Input { .. } | Gene::Recurrent { .. } => 1.0,
                _ => 0.0,
            })
            .collect();
        g.set_weights(&weights).unwrap();
        let mut net = crate::network::Interpreter::new(&g);
        let first = net.step(&[0.5]).unwrap()[0];
        let after = net.step(&[0.0]).unwrap()[0];
        assert_eq!(first, crate::detmath::tanh(0.5));
        assert_eq!(
            after,
            crate::detmath::tanh(first),
            "the self-loop carries it on"
        );
        let ff = Genome::one_hidden_layer_recurrent(
            1,
            1,
            1,
            Activation::Linear,
            Recurrence::FeedForward,
        )
        .unwrap();
        assert!(
            ff.genes()
                .iter()
                .all(|g| !matches!(g, Gene::Recurrent { .. }))
        );
    }

    #[test]
    fn set_weights_skips_output_neurons_and_checks_length_and_finiteness() {
        let mut g = Genome::minimal(2, 1).unwrap();
        g.set_weights(&[0.5, -1.5]).unwrap();
        assert_eq!(g.weights(), vec![0.5, -1.5]);
        assert_eq!(g.genes()[0].weight(), 0.0, "output weight is not optimised");
        assert_eq!(
            g.set_weights(&[1.0]),
            Err(GenomeError::WeightCount {
                expected: 2,
                found: 1
            })
        );
        assert_eq!(
            g.set_weights(&[1.0, f64::NAN]),
            Err(GenomeError::NonFiniteParameter { position: 1 })
        );
        assert_eq!(
            g.weights(),
            vec![0.5, -1.5],
            "a refused update changes nothing"
        );
    }

    #[test]
    fn activations_compute_their_functions() {
        assert_eq!(Activation::Linear.apply(-2.5), -2.5);
        assert_eq!(Activation::Tanh.apply(0.5), crate::detmath::tanh(0.5));
        assert_eq!(Activation::Sigmoid.apply(0.0), 0.5);
        for a in [Activation::Linear, Activation::Tanh, Activation::Sigmoid] {
            assert_eq!(Activation::from_name(a.name()), Some(a));
        }
        assert_eq!(Activation::from_name("relu"), None);
    }
}
