//! The rules of the encoding (docs/genome.md, section 2), checked in one left-to-right pass plus
//! one pass over the jumpers. Each failure names the gene index and the rule.

use std::collections::BTreeMap;
use std::fmt;

use super::{Gene, NeuronId};

/// Largest genome accepted, checked before anything else is done with one.
pub const MAX_GENES: usize = 1 << 20;

/// The rules a genome must obey; every [`GenomeError`] names one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rule {
    /// At most [`MAX_GENES`] genes.
    SizeLimit,
    /// The task has at least one input and one output.
    TaskShape,
    /// A neuron consumes at least one gene.
    NeuronHasInputs,
    /// A neuron is followed by exactly `inputs` children.
    ChildCount,
    /// Neuron ids are unique.
    UniqueIds,
    /// Input genes address an existing input.
    InputInRange,
    /// Jumper sources are neurons of the genome.
    SourceExists,
    /// A forward jumper's source is deeper than the neuron it feeds. Every connection then
    /// runs from deeper to shallower, so forward jumpers can form no cycle.
    ForwardDeeper,
    /// Only neurons stand at the top level (are outputs).
    OnlyNeuronsAreOutputs,
    /// The number of output neurons equals the task's.
    OutputCount,
    /// Every weight is finite.
    FiniteWeights,
    /// A weight vector has one entry per optimisable weight.
    WeightCount,
}

impl Rule {
    /// The rule's kebab-case name, which error messages give.
    pub fn name(self) -> &'static str {
        match self {
            Rule::SizeLimit => "size-limit",
            Rule::TaskShape => "task-shape",
            Rule::NeuronHasInputs => "neuron-has-inputs",
            Rule::ChildCount => "child-count",
            Rule::UniqueIds => "unique-ids",
            Rule::InputInRange => "input-in-range",
            Rule::SourceExists => "source-exists",
            Rule::ForwardDeeper => "forward-source-deeper",
            Rule::OnlyNeuronsAreOutputs => "only-neurons-are-outputs",
            Rule::OutputCount => "output-count",
            Rule::FiniteWeights => "finite-weights",
            Rule::WeightCount => "weight-count",
        }
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a genome (or a weight vector for it) is not acceptable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GenomeError {
    /// More genes than [`MAX_GENES`].
    #[error(
        "rule {}: the genome has {count} genes, more than the limit of {max}",
        Rule::SizeLimit
    )]
    TooManyGenes {
        /// How many genes the genome has.
        count: usize,
        /// The limit, [`MAX_GENES`].
        max: usize,
    },
    /// The task has no input or no output.
    #[error(
        "rule {}: a genome needs at least one input and one output (got {inputs} inputs, {outputs} outputs)",
        Rule::TaskShape
    )]
    TaskShape {
        /// The number of task inputs given.
        inputs: usize,
        /// The number of task outputs given.
        outputs: usize,
    },
    /// A neuron declares 0 inputs.
    #[error(
        "gene {gene}: rule {}: neuron {id} consumes 0 genes; a neuron needs at least one input",
        Rule::NeuronHasInputs
    )]
    NeuronWithoutInputs {
        /// The neuron's gene index.
        gene: usize,
        /// The neuron's id.
        id: NeuronId,
    },
    /// The genome ends before a neuron has all the children it declares.
    #[error(
        "gene {gene}: rule {}: neuron {id} declares {expected} inputs but only {found} genes follow it",
        Rule::ChildCount
    )]
    MissingChildren {
        /// The neuron's gene index.
        gene: usize,
        /// The neuron's id.
        id: NeuronId,
        /// The children it declares (its `inputs`).
        expected: u32,
        /// The children it has before the genome ends.
        found: u32,
    },
    /// Two neurons share an id.
    #[error(
        "gene {gene}: rule {}: neuron id {id} is already used by gene {first}",
        Rule::UniqueIds
    )]
    DuplicateId {
        /// The gene index of the later neuron.
        gene: usize,
        /// The shared id.
        id: NeuronId,
        /// The gene index of the first neuron with that id.
        first: usize,
    },
    /// An input gene addresses an input the task does not have.
    #[error(
        "gene {gene}: rule {}: input {index} does not exist (the genome has {inputs} inputs)",
        Rule::InputInRange
    )]
    InputOutOfRange {
        /// The input gene's index.
        gene: usize,
        /// The input it addresses.
        index: u32,
        /// The task's number of inputs.
        inputs: usize,
    },
    /// A jumper's source is not the id of a neuron in the genome.
    #[error(
        "gene {gene}: rule {}: jumper source {id} is not a neuron of the genome",
        Rule::SourceExists
    )]
    UnknownSource {
        /// The jumper's gene index.
        gene: usize,
        /// The source id it names.
        id: NeuronId,
    },
    /// A forward jumper's source is not deeper than the neuron it feeds.
    #[error(
        "gene {gene}: rule {}: forward jumper from neuron {from} (depth {from_depth}) into neuron {target} (depth {target_depth}); the source must be deeper",
        Rule::ForwardDeeper
    )]
    ForwardNotDeeper {
        /// The forward jumper's gene index.
        gene: usize,
        /// The id of the jumper's source neuron.
        from: NeuronId,
        /// The source's depth.
        from_depth: u32,
        /// The id of the neuron the jumper feeds.
        target: NeuronId,
        /// That neuron's depth.
        target_depth: u32,
    },
    /// A gene other than a neuron stands at the top level, where only outputs may.
    #[error(
        "gene {gene}: rule {}: {} {kind} gene stands at the top level, where only output neurons may (does a neuron before it have more children than it declares?)",
        Rule::OnlyNeuronsAreOutputs,
        article(kind)
    )]
    NotANeuronAtTop {
        /// The gene's index.
        gene: usize,
        /// The gene's kind: `input`, `bias`, `forward` or `recurrent`.
        kind: &'static str,
    },
    /// The number of output neurons differs from the task's outputs.
    #[error(
        "rule {}: the genome has {found} output neurons, the task {expected}",
        Rule::OutputCount
    )]
    OutputCount {
        /// The task's outputs.
        expected: usize,
        /// The genome's top-level neurons.
        found: usize,
    },
    /// A gene's weight is NaN or infinite.
    #[error(
        "gene {gene}: rule {}: weight {weight} is not finite",
        Rule::FiniteWeights
    )]
    NonFiniteWeight {
        /// The gene's index.
        gene: usize,
        /// The weight.
        weight: f64,
    },
    /// An entry of a weight vector given to `set_weights` is NaN or infinite.
    #[error("rule {}: parameter {position} is not finite", Rule::FiniteWeights)]
    NonFiniteParameter {
        /// The entry's index in the weight vector.
        position: usize,
    },
    /// A weight vector given to `set_weights` has the wrong length.
    #[error("rule {}: expected {expected} weights, got {found}", Rule::WeightCount)]
    WeightCount {
        /// The genome's number of optimisable weights.
        expected: usize,
        /// The vector's length.
        found: usize,
    },
}

impl GenomeError {
    /// The rule this error reports.
    pub fn rule(&self) -> Rule {
        match self {
            GenomeError::TooManyGenes { .. } => Rule::SizeLimit,
            GenomeError::TaskShape { .. } => Rule::TaskShape,
            GenomeError::NeuronWithoutInputs { .. } => Rule::NeuronHasInputs,
            GenomeError::MissingChildren { .. } => Rule::ChildCount,
            GenomeError::DuplicateId { .. } => Rule::UniqueIds,
            GenomeError::InputOutOfRange { .. } => Rule::InputInRange,
            GenomeError::UnknownSource { .. } => Rule::SourceExists,
            GenomeError::ForwardNotDeeper { .. } => Rule::ForwardDeeper,
            GenomeError::NotANeuronAtTop { .. } => Rule::OnlyNeuronsAreOutputs,
            GenomeError::OutputCount { .. } => Rule::OutputCount,
            GenomeError::NonFiniteWeight { .. } | GenomeError::NonFiniteParameter { .. } => {
                Rule::FiniteWeights
            }
            GenomeError::WeightCount { .. } => Rule::WeightCount,
        }
    }

    /// The index of the offending gene, where one gene is to blame.
    pub fn gene(&self) -> Option<usize> {
        match *self {
            GenomeError::NeuronWithoutInputs { gene, .. }
            | GenomeError::MissingChildren { gene, .. }
            | GenomeError::DuplicateId { gene, .. }
            | GenomeError::InputOutOfRange { gene, .. }
            | GenomeError::UnknownSource { gene, .. }
            | GenomeError::ForwardNotDeeper { gene, .. }
            | GenomeError::NotANeuronAtTop { gene, .. }
            | GenomeError::NonFiniteWeight { gene, .. } => Some(gene),
            _ => None,
        }
    }
}

/// The tree structure implied by a valid genome's prefix order.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Gene index of each gene's parent neuron; `None` for outputs.
    parent: Vec<Option<u32>>,
    /// Number of neuron ancestors: 0 for outputs.
    depth: Vec<u32>,
    /// One past the last gene of each gene's subtree.
    subtree_end: Vec<u32>,
    roots: Vec<usize>,
    index_of_id: BTreeMap<NeuronId, usize>,
}

impl Layout {
    /// Gene index of gene `gene`'s parent neuron; `None` for an output.
    pub fn parent(&self, gene: usize) -> Option<usize> {
        self.parent[gene].map(|p| p as usize)
    }

    /// The number of neuron ancestors of gene `gene`: 0 for an output.
    pub fn depth(&self, gene: usize) -> u32 {
        self.depth[gene]
    }

    /// Genes `gene..subtree_end(gene)` form the subtree rooted at `gene`.
    pub fn subtree_end(&self, gene: usize) -> usize {
        self.subtree_end[gene] as usize
    }

    /// Gene indices of the output neurons, in genome order.
    pub fn roots(&self) -> &[usize] {
        &self.roots
    }

    /// Gene index of the neuron with id `id`, if the genome has one.
    pub fn index_of(&self, id: NeuronId) -> Option<usize> {
        self.index_of_id.get(&id).copied()
    }

    /// Gene indices of the direct children of the neuron at `gene`.
    pub fn children(&self, gene: usize) -> impl Iterator<Item = usize> + '_ {
        let end = self.subtree_end(gene);
        let mut next = gene + 1;
        std::iter::from_fn(move || {
            if next >= end {
                return None;
            }
            let child = next;
            next = self.subtree_end(child);
            Some(child)
        })
    }

    /// The largest neuron id in the genome, if it has a neuron.
    pub fn max_id(&self) -> Option<NeuronId> {
        self.index_of_id.keys().next_back().copied()
    }
}

fn kind(gene: &Gene) -> &'static str {
    match gene {
        Gene::Neuron { .. } => "neuron",
        Gene::Input { .. } => "input",
        Gene::Bias { .. } => "bias",
        Gene::Forward { .. } => "forward",
        Gene::Recurrent { .. } => "recurrent",
    }
}

struct OpenNeuron {
    gene: usize,
    id: NeuronId,
    inputs: u32,
    remaining: u32,
}

pub(super) fn validate(
    inputs: usize,
    outputs: usize,
    genes: &[Gene],
) -> Result<Layout, GenomeError> {
    if genes.len() > MAX_GENES {
        return Err(GenomeError::TooManyGenes {
            count: genes.len(),
            max: MAX_GENES,
        });
    }
    if inputs == 0 || outputs == 0 {
        return Err(GenomeError::TaskShape { inputs, outputs });
    }
    let n = genes.len();
    let mut layout = Layout {
        parent: vec![None; n],
        depth: vec![0; n],
        subtree_end: vec![0; n],
        roots: Vec::new(),
        index_of_id: BTreeMap::new(),
    };
    // Neurons whose children are still being read.
    let mut open: Vec<OpenNeuron> = Vec::new();
    for (i, gene) in genes.iter().enumerate() {
        let weight = gene.weight();
        if !weight.is_finite() {
            return Err(GenomeError::NonFiniteWeight { gene: i, weight });
        }
        match open.last_mut() {
            Some(parent) => {
                layout.parent[i] = Some(parent.gene as u32);
                layout.depth[i] = layout.depth[parent.gene] + 1;
                parent.remaining -= 1;
            }
            None if gene.is_neuron() => layout.roots.push(i),
            None => {
                return Err(GenomeError::NotANeuronAtTop {
                    gene: i,
                    kind: kind(gene),
                });
            }
        }
        layout.subtree_end[i] = i as u32 + 1;
        match *gene {
            Gene::Neuron { id, inputs: k, .. } => {
                if let Some(first) = layout.index_of_id.insert(id, i) {
                    return Err(GenomeError::DuplicateId { gene: i, id, first });
                }
                if k == 0 {
                    return Err(GenomeError::NeuronWithoutInputs { gene: i, id });
                }
                open.push(OpenNeuron {
                    gene: i,
                    id,
                    inputs: k,
                    remaining: k,
                });
            }
            Gene::Input { index, .. } if index as usize >= inputs => {
                return Err(GenomeError::InputOutOfRange {
                    gene: i,
                    index,
                    inputs,
                });
            }
            _ => {}
        }
        while let Some(neuron) = open.pop_if(|n| n.remaining == 0) {
            layout.subtree_end[neuron.gene] = i as u32 + 1;
        }
    }
    if let Some(n) = open.last() {
        return Err(GenomeError::MissingChildren {
            gene: n.gene,
            id: n.id,
            expected: n.inputs,
            found: n.inputs - n.remaining,
        });
    }
    if layout.roots.len() != outputs {
        return Err(GenomeError::OutputCount {
            expected: outputs,
            found: layout.roots.len(),
        });
    }
    for (i, gene) in genes.iter().enumerate() {
        let (source, forward) = match *gene {
            Gene::Forward { source, .. } => (source, true),
            Gene::Recurrent { source, .. } => (source, false),
            _ => continue,
        };
        let Some(source_index) = layout.index_of(source) else {
            return Err(GenomeError::UnknownSource {
                gene: i,
                id: source,
            });
        };
        if forward {
            // A jumper is never a root, so it has a parent: the neuron it feeds.
            let target = layout.parent(i).unwrap_or(i);
            let (source_depth, target_depth) = (layout.depth[source_index], layout.depth[target]);
            if source_depth <= target_depth {
                return Err(GenomeError::ForwardNotDeeper {
                    gene: i,
                    from: source,
                    from_depth: source_depth,
                    target: genes[target].neuron_id().unwrap_or_default(),
                    target_depth,
                });
            }
        }
    }
    Ok(layout)
}

/// "an" before a vowel, "a" before anything else: "an input gene", "a bias gene".
fn article(word: &str) -> &'static str {
    match word.chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::genome::{Activation, Genome};

    fn n(id: NeuronId, inputs: u32) -> Gene {
        Gene::Neuron {
            id,
            inputs,
            activation: Activation::Linear,
            weight: 1.0,
        }
    }
    fn i(index: u32) -> Gene {
        Gene::Input { index, weight: 1.0 }
    }
    fn f(source: NeuronId) -> Gene {
        Gene::Forward {
            source,
            weight: 1.0,
        }
    }

    fn refused(inputs: usize, outputs: usize, genes: Vec<Gene>) -> GenomeError {
        Genome::new(inputs, outputs, genes).expect_err("genome must be refused")
    }

    /// Asserts the rule, the blamed gene, and that the message names both.
    fn assert_violation(err: &GenomeError, rule: Rule, gene: Option<usize>) {
        assert_eq!(err.rule(), rule, "{err}");
        assert_eq!(err.gene(), gene, "{err}");
        let text = err.to_string();
        assert!(text.contains(rule.name()), "message names the rule: {text}");
        if let Some(g) = gene {
            assert!(
                text.contains(&format!("gene {g}")),
                "message names the gene: {text}"
            );
        }
    }

    #[test]
    fn every_gene_type_is_accepted_in_a_valid_genome() {
        let genes = vec![
            n(0, 5),
            i(0),
            Gene::Bias { weight: 0.5 },
            Gene::Recurrent {
                source: 0,
                weight: 0.5,
            },
            n(1, 2),
            i(1),
            Gene::Recurrent {
                source: 1,
                weight: 0.5,
            },
            f(1),
        ];
        let g = Genome::new(2, 1, genes).unwrap();
        let l = g.layout();
        assert_eq!(l.roots(), &[0]);
        assert_eq!(l.children(0).collect::<Vec<_>>(), vec![1, 2, 3, 4, 7]);
        assert_eq!(l.children(4).collect::<Vec<_>>(), vec![5, 6]);
        assert_eq!((l.depth(0), l.depth(4), l.depth(5)), (0, 1, 2));
        assert_eq!(l.parent(6), Some(4));
        assert_eq!(l.subtree_end(4), 7);
        assert_eq!(l.subtree_end(0), 8);
        assert_eq!(g.weight_count(), 7);
    }

    #[test]
    fn size_limit() {
        let genes = vec![i(0); MAX_GENES + 1];
        assert_violation(&refused(1, 1, genes), Rule::SizeLimit, None);
    }

    #[test]
    fn task_shape() {
        assert_violation(&refused(0, 1, vec![n(0, 1), i(0)]), Rule::TaskShape, None);
        assert_violation(&refused(1, 0, vec![]), Rule::TaskShape, None);
    }

    #[test]
    fn neuron_has_inputs() {
        let err = refused(1, 2, vec![n(0, 1), i(0), n(1, 0)]);
        assert_violation(&err, Rule::NeuronHasInputs, Some(2));
    }

    #[test]
    fn child_count_too_few() {
        let err = refused(2, 1, vec![n(0, 3), i(0), i(1)]);
        assert_violation(&err, Rule::ChildCount, Some(0));
        assert!(err.to_string().contains("declares 3 inputs but only 2"));
        // The innermost open neuron is the one blamed.
        let err = refused(2, 1, vec![n(0, 2), i(0), n(1, 2), i(1)]);
        assert_violation(&err, Rule::ChildCount, Some(2));
    }

    #[test]
    fn child_count_too_many_shows_as_a_non_neuron_at_the_top() {
        let err = refused(2, 1, vec![n(0, 1), i(0), i(1)]);
        assert_violation(&err, Rule::OnlyNeuronsAreOutputs, Some(2));
        let err = refused(1, 1, vec![i(0)]);
        assert_violation(&err, Rule::OnlyNeuronsAreOutputs, Some(0));
    }

    #[test]
    fn unique_ids() {
        let err = refused(2, 2, vec![n(0, 1), i(0), n(0, 1), i(1)]);
        assert_violation(&err, Rule::UniqueIds, Some(2));
    }

    #[test]
    fn input_in_range() {
        let err = refused(2, 1, vec![n(0, 2), i(0), i(2)]);
        assert_violation(&err, Rule::InputInRange, Some(2));
    }

    #[test]
    fn source_exists() {
        let err = refused(1, 1, vec![n(0, 2), i(0), f(7)]);
        assert_violation(&err, Rule::SourceExists, Some(2));
        let recurrent = Gene::Recurrent {
            source: 7,
            weight: 1.0,
        };
        let err = refused(1, 1, vec![n(0, 2), i(0), recurrent]);
        assert_violation(&err, Rule::SourceExists, Some(2));
    }

    #[test]
    fn forward_source_deeper() {
        // Siblings at the same depth.
        let err = refused(1, 1, vec![n(0, 2), n(1, 1), f(2), n(2, 1), i(0)]);
        assert_violation(&err, Rule::ForwardDeeper, Some(2));
        // From an ancestor: a jumper into a neuron from its own parent.
        let err = refused(1, 1, vec![n(0, 1), n(1, 2), i(0), f(0)]);
        assert_violation(&err, Rule::ForwardDeeper, Some(3));
        // A neuron feeding itself.
        let err = refused(1, 1, vec![n(0, 1), n(1, 2), i(0), f(1)]);
        assert_violation(&err, Rule::ForwardDeeper, Some(3));
    }

    #[test]
    fn forward_cycles_are_refused() {
        // 1 → 2 and 2 → 1 across two outputs: one of the two edges must go shallower.
        let genes = vec![n(0, 1), n(1, 2), i(0), f(2), n(3, 1), n(2, 2), i(0), f(1)];
        let err = refused(1, 2, genes);
        assert_violation(&err, Rule::ForwardDeeper, Some(3));
        // Recurrent jumpers may close loops: they read the previous step.
        let recurrent = |source| Gene::Recurrent {
            source,
            weight: 1.0,
        };
        let genes = vec![
            n(0, 1),
            n(1, 2),
            i(0),
            recurrent(2),
            n(3, 1),
            n(2, 2),
            i(0),
            recurrent(1),
        ];
        assert!(Genome::new(1, 2, genes).is_ok());
    }

    #[test]
    fn forward_from_deeper_neuron_of_another_output_is_accepted() {
        let genes = vec![n(0, 2), i(0), f(2), n(1, 1), n(2, 1), i(0)];
        assert!(Genome::new(1, 2, genes).is_ok());
    }

    #[test]
    fn output_count() {
        let err = refused(1, 3, vec![n(0, 1), i(0), n(1, 1), i(0)]);
        assert_violation(&err, Rule::OutputCount, None);
        assert!(err.to_string().contains("2 output neurons, the task 3"));
        assert_violation(&refused(1, 1, vec![]), Rule::OutputCount, None);
    }

    #[test]
    fn finite_weights() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let genes = vec![
                n(0, 2),
                i(0),
                Gene::Input {
                    index: 0,
                    weight: bad,
                },
            ];
            assert_violation(&refused(1, 1, genes), Rule::FiniteWeights, Some(2));
        }
    }

    #[test]
    fn weight_count() {
        let mut g = Genome::minimal(2, 1).unwrap();
        let err = g.set_weights(&[1.0, 2.0, 3.0]).unwrap_err();
        assert_violation(&err, Rule::WeightCount, None);
    }
}
