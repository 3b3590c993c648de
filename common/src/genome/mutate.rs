//! Structural mutation (docs/genome.md, section 4). Every operator returns a new genome that passes
//! validation; operators that add structure give it weight 0 on the path to the rest of
//! the network, so the child computes the same function as its parent. All randomness
//! comes from the `Rng` passed in.

use rand::{Rng, RngExt};

use super::{Activation, Gene, Genome, GenomeError, NeuronId};

/// One structural change, applied to a chosen neuron.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MutationOp {
    /// Insert a new hidden neuron as the target's first child, fed by a random subset of the
    /// inputs; its outgoing weight is 0.
    AddSubnetwork,
    /// Feed the target from a deeper neuron through a forward jumper of weight 0.
    AddForwardJumper,
    /// Feed the target from any neuron's previous value through a recurrent jumper of weight 0.
    AddRecurrentJumper,
    /// Remove one input, bias or jumper gene from the target (which keeps at least one child).
    RemoveConnection,
    /// Give the target a bias gene of weight 0 (if it has none).
    AddBias,
}

/// Which operators are on, and how new neurons are made. Defaults are the paper's runs:
/// sub-networks and forward jumpers only.
#[derive(Clone, Debug, PartialEq)]
pub struct MutationSettings {
    /// Whether [`MutationOp::AddSubnetwork`] is on.
    pub add_subnetwork: bool,
    /// Whether [`MutationOp::AddForwardJumper`] is on.
    pub add_forward_jumper: bool,
    /// Whether [`MutationOp::AddRecurrentJumper`] is on.
    pub add_recurrent_jumper: bool,
    /// Whether [`MutationOp::RemoveConnection`] is on.
    pub remove_connection: bool,
    /// Whether [`MutationOp::AddBias`] is on.
    pub add_bias: bool,
    /// Probability that a new hidden neuron is fed by each input (at least one is chosen).
    pub new_neuron_input_fraction: f64,
    /// Initial incoming weights of a new neuron are uniform in ±this.
    pub new_neuron_weight_range: f64,
    /// The transfer function of a new hidden neuron (tanh by default).
    pub new_neuron_activation: Activation,
}

impl Default for MutationSettings {
    fn default() -> Self {
        MutationSettings {
            add_subnetwork: true,
            add_forward_jumper: true,
            add_recurrent_jumper: false,
            remove_connection: false,
            add_bias: false,
            new_neuron_input_fraction: 0.5,
            new_neuron_weight_range: 1.0,
            new_neuron_activation: Activation::Tanh,
        }
    }
}

impl MutationSettings {
    /// The operators switched on, in a fixed order.
    pub fn enabled(&self) -> Vec<MutationOp> {
        [
            (self.add_subnetwork, MutationOp::AddSubnetwork),
            (self.add_forward_jumper, MutationOp::AddForwardJumper),
            (self.add_recurrent_jumper, MutationOp::AddRecurrentJumper),
            (self.remove_connection, MutationOp::RemoveConnection),
            (self.add_bias, MutationOp::AddBias),
        ]
        .into_iter()
        .filter_map(|(on, op)| on.then_some(op))
        .collect()
    }

    fn check(&self) -> Result<(), MutationError> {
        let p = self.new_neuron_input_fraction;
        if !(p > 0.0 && p <= 1.0) {
            return Err(MutationError::Setting {
                name: "new_neuron_input_fraction",
                value: p,
                allowed: "(0, 1]",
            });
        }
        let r = self.new_neuron_weight_range;
        if !(r.is_finite() && r >= 0.0) {
            return Err(MutationError::Setting {
                name: "new_neuron_weight_range",
                value: r,
                allowed: "[0, inf)",
            });
        }
        Ok(())
    }
}

/// Why a mutation could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MutationError {
    /// A setting (or the mutation rate) is outside its allowed range.
    #[error("mutation setting {name} = {value} is outside {allowed}")]
    Setting {
        /// The setting's name, as in the configuration.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range, in interval notation.
        allowed: &'static str,
    },
    /// The target gene index is not a neuron (or lies beyond the genome).
    #[error("gene {gene} is not a neuron; structural mutations target neurons")]
    NotANeuron {
        /// The target gene index.
        gene: usize,
    },
    /// Every operator is switched off.
    #[error("no structural mutation operator is enabled")]
    NoOperatorEnabled,
    /// No enabled operator applies to any neuron, so no child can differ from its parent.
    #[error("none of the enabled operators ({ops}) applies to any neuron of this genome")]
    NothingApplicable {
        /// The enabled operators' names, comma-separated.
        ops: String,
    },
    /// A mutation produced a genome that fails validation: a bug in an operator.
    #[error("a mutation produced an invalid genome (a bug): {0}")]
    Broken(#[from] GenomeError),
}

/// A change that was made, for logs and tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AppliedMutation {
    /// The operator applied.
    pub op: MutationOp,
    /// The id of the neuron it was applied to.
    pub target: NeuronId,
}

impl Genome {
    /// Applies `op` to the neuron at gene index `target`; `Ok(None)` when the operator has
    /// nothing to do there (no eligible source, nothing removable, a bias already present).
    pub fn apply_mutation<R: Rng + ?Sized>(
        &self,
        op: MutationOp,
        target: usize,
        settings: &MutationSettings,
        rng: &mut R,
    ) -> Result<Option<Genome>, MutationError> {
        settings.check()?;
        if !self.genes.get(target).is_some_and(Gene::is_neuron) {
            return Err(MutationError::NotANeuron { gene: target });
        }
        let inserted = match op {
            MutationOp::AddSubnetwork => Some(self.new_subnetwork(settings, rng)),
            MutationOp::AddForwardJumper => {
                let depth = self.layout.depth(target);
                let direct: Vec<usize> = self.layout.children(target).collect();
                let candidates: Vec<NeuronId> = self
                    .neuron_indices()
                    .filter(|&s| self.layout.depth(s) > depth && !direct.contains(&s))
                    .filter_map(|s| self.genes[s].neuron_id())
                    .filter(|&id| {
                        !self.has_child(
                            target,
                            |g| matches!(g, Gene::Forward { source, .. } if *source == id),
                        )
                    })
                    .collect();
                pick(&candidates, rng).map(|source| {
                    vec![Gene::Forward {
                        source,
                        weight: 0.0,
                    }]
                })
            }
            MutationOp::AddRecurrentJumper => {
                let candidates: Vec<NeuronId> = self
                    .neuron_indices()
                    .filter_map(|s| self.genes[s].neuron_id())
                    .filter(|&id| {
                        !self.has_child(
                            target,
                            |g| matches!(g, Gene::Recurrent { source, .. } if *source == id),
                        )
                    })
                    .collect();
                pick(&candidates, rng).map(|source| {
                    vec![Gene::Recurrent {
                        source,
                        weight: 0.0,
                    }]
                })
            }
            MutationOp::AddBias => (!self.has_child(target, |g| matches!(g, Gene::Bias { .. })))
                .then(|| vec![Gene::Bias { weight: 0.0 }]),
            MutationOp::RemoveConnection => return self.remove_connection(target, rng),
        };
        let Some(new_genes) = inserted else {
            return Ok(None);
        };
        let mut genes = Vec::with_capacity(self.genes.len() + new_genes.len());
        genes.extend_from_slice(&self.genes[..=target]);
        if let Some(Gene::Neuron { inputs, .. }) = genes.last_mut() {
            *inputs += 1;
        }
        genes.extend(new_genes);
        genes.extend_from_slice(&self.genes[target + 1..]);
        Ok(Some(Genome::new(self.inputs, self.outputs, genes)?))
    }

    /// One child structure: every neuron of `self` is mutated with probability `rate` by an
    /// operator drawn uniformly from the enabled ones; if nothing changed, random
    /// (neuron, operator) pairs are tried until one applies, so the child always differs.
    pub fn mutate<R: Rng + ?Sized>(
        &self,
        rate: f64,
        settings: &MutationSettings,
        rng: &mut R,
    ) -> Result<(Genome, Vec<AppliedMutation>), MutationError> {
        if !(0.0..=1.0).contains(&rate) {
            return Err(MutationError::Setting {
                name: "structural_mutation_rate",
                value: rate,
                allowed: "[0, 1]",
            });
        }
        settings.check()?;
        let ops = settings.enabled();
        if ops.is_empty() {
            return Err(MutationError::NoOperatorEnabled);
        }
        // Targets are named by id: the gene indices shift as genes are inserted.
        let targets: Vec<NeuronId> = self
            .neuron_indices()
            .filter_map(|i| self.genes[i].neuron_id())
            .collect();
        let mut child = self.clone();
        let mut applied = Vec::new();
        for &id in &targets {
            if rng.random_bool(rate) {
                let op = ops[rng.random_range(0..ops.len())];
                if let Some(next) = child.mutate_neuron(op, id, settings, rng)? {
                    child = next;
                    applied.push(AppliedMutation { op, target: id });
                }
            }
        }
        if applied.is_empty() {
            // Every (neuron, operator) pair in a random order: bounded, and exhaustive.
            let mut pairs: Vec<(NeuronId, MutationOp)> = targets
                .iter()
                .flat_map(|&id| ops.iter().map(move |&op| (id, op)))
                .collect();
            while !pairs.is_empty() {
                let (id, op) = pairs.swap_remove(rng.random_range(0..pairs.len()));
                if let Some(next) = child.mutate_neuron(op, id, settings, rng)? {
                    child = next;
                    applied.push(AppliedMutation { op, target: id });
                    break;
                }
            }
        }
        if applied.is_empty() {
            let names: Vec<String> = ops.iter().map(|op| format!("{op:?}")).collect();
            return Err(MutationError::NothingApplicable {
                ops: names.join(", "),
            });
        }
        Ok((child, applied))
    }

    fn mutate_neuron<R: Rng + ?Sized>(
        &self,
        op: MutationOp,
        id: NeuronId,
        settings: &MutationSettings,
        rng: &mut R,
    ) -> Result<Option<Genome>, MutationError> {
        match self.index_of(id) {
            Some(target) => self.apply_mutation(op, target, settings, rng),
            None => Ok(None),
        }
    }

    fn has_child(&self, target: usize, pred: impl Fn(&Gene) -> bool) -> bool {
        self.layout.children(target).any(|c| pred(&self.genes[c]))
    }

    /// A new hidden neuron with its input genes, ready to insert.
    fn new_subnetwork<R: Rng + ?Sized>(
        &self,
        settings: &MutationSettings,
        rng: &mut R,
    ) -> Vec<Gene> {
        let mut chosen: Vec<u32> = (0..self.inputs as u32)
            .filter(|_| rng.random_bool(settings.new_neuron_input_fraction))
            .collect();
        if chosen.is_empty() {
            chosen.push(rng.random_range(0..self.inputs as u32));
        }
        let id = self.layout.max_id().map_or(0, |m| m + 1);
        let range = settings.new_neuron_weight_range;
        let mut genes = vec![Gene::Neuron {
            id,
            inputs: chosen.len() as u32,
            activation: settings.new_neuron_activation,
            weight: 0.0,
        }];
        genes.extend(chosen.into_iter().map(|index| Gene::Input {
            index,
            weight: if range > 0.0 {
                rng.random_range(-range..=range)
            } else {
                0.0
            },
        }));
        genes
    }

    fn remove_connection<R: Rng + ?Sized>(
        &self,
        target: usize,
        rng: &mut R,
    ) -> Result<Option<Genome>, MutationError> {
        let children: Vec<usize> = self.layout.children(target).collect();
        let removable: Vec<usize> = children
            .iter()
            .copied()
            .filter(|&c| !self.genes[c].is_neuron())
            .collect();
        if children.len() < 2 {
            return Ok(None);
        }
        let Some(victim) = pick(&removable, rng) else {
            return Ok(None);
        };
        let mut genes = self.genes.clone();
        genes.remove(victim);
        if let Gene::Neuron { inputs, .. } = &mut genes[target] {
            *inputs -= 1;
        }
        Ok(Some(Genome::new(self.inputs, self.outputs, genes)?))
    }
}

fn pick<T: Copy, R: Rng + ?Sized>(items: &[T], rng: &mut R) -> Option<T> {
    (!items.is_empty()).then(|| items[rng.random_range(0..items.len())])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::Interpreter;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    /// The minimal 4→2 genome with nonzero weights and one hidden neuron under output 1.
    fn parent() -> Genome {
        let g = Genome::minimal(4, 2).unwrap();
        let s = MutationSettings::default();
        let mut g = g
            .apply_mutation(MutationOp::AddSubnetwork, 5, &s, &mut rng(1))
            .unwrap()
            .unwrap();
        let w: Vec<f64> = (0..g.weight_count())
            .map(|i| 0.3 * i as f64 - 1.1)
            .collect();
        g.set_weights(&w).unwrap();
        g
    }

    fn outputs_over_steps(g: &Genome, steps: usize) -> Vec<Vec<f64>> {
        let mut net = Interpreter::new(g);
        (0..steps)
            .map(|t| {
                let x: Vec<f64> = (0..g.inputs())
                    .map(|k| (k as f64 + 1.0) * 0.37 - t as f64)
                    .collect();
                net.step(&x).unwrap()
            })
            .collect()
    }

    fn apply(g: &Genome, op: MutationOp, target: usize, seed: u64) -> Option<Genome> {
        g.apply_mutation(op, target, &MutationSettings::default(), &mut rng(seed))
            .unwrap()
    }

    #[test]
    fn add_subnetwork_inserts_a_silent_hidden_neuron_after_the_target() {
        let p = parent();
        let target = p.index_of(1).unwrap();
        let child = apply(&p, MutationOp::AddSubnetwork, target, 7).unwrap();
        let Gene::Neuron { inputs, .. } = child.genes()[target] else {
            panic!("target is a neuron")
        };
        let Gene::Neuron { inputs: before, .. } = p.genes()[target] else {
            panic!("target is a neuron")
        };
        assert_eq!(inputs, before + 1);
        let Gene::Neuron {
            id,
            inputs: k,
            activation,
            weight,
        } = child.genes()[target + 1]
        else {
            panic!("new neuron follows the target")
        };
        assert_eq!(
            (id, activation, weight),
            (p.layout().max_id().unwrap() + 1, Activation::Tanh, 0.0)
        );
        assert!(k >= 1);
        for c in child.layout().children(target + 1) {
            assert!(matches!(child.genes()[c], Gene::Input { weight, .. } if weight.abs() <= 1.0));
        }
        assert_eq!(outputs_over_steps(&child, 2), outputs_over_steps(&p, 2));
    }

    #[test]
    fn new_neuron_input_fraction_controls_how_many_inputs_feed_it() {
        let g = Genome::minimal(10, 1).unwrap();
        let count = |fraction: f64| -> u32 {
            let s = MutationSettings {
                new_neuron_input_fraction: fraction,
                ..Default::default()
            };
            (0..200)
                .map(|seed| {
                    let c = g
                        .apply_mutation(MutationOp::AddSubnetwork, 0, &s, &mut rng(seed))
                        .unwrap()
                        .unwrap();
                    match c.genes()[1] {
                        Gene::Neuron { inputs, .. } => inputs,
                        _ => 0,
                    }
                })
                .sum()
        };
        assert_eq!(count(1.0), 200 * 10);
        let half = count(0.5) as f64 / 200.0;
        assert!((4.0..6.0).contains(&half), "mean inputs at p = 0.5: {half}");
        let rare = count(0.01) as f64 / 200.0;
        assert!((1.0..1.5).contains(&rare), "at least one input: {rare}");
    }

    #[test]
    fn add_forward_jumper_connects_a_deeper_neuron_silently() {
        let p = parent();
        // Output 0 (depth 0) may read the hidden neuron (depth 1) of output 1.
        let child = apply(&p, MutationOp::AddForwardJumper, 0, 3).unwrap();
        let hidden = p.layout().max_id().unwrap();
        assert_eq!(
            child.genes()[1],
            Gene::Forward {
                source: hidden,
                weight: 0.0
            }
        );
        assert_eq!(outputs_over_steps(&child, 2), outputs_over_steps(&p, 2));
        // Once connected, nothing deeper is left for output 0; the hidden neuron has nothing deeper.
        assert_eq!(apply(&child, MutationOp::AddForwardJumper, 0, 3), None);
        let h = child.index_of(hidden).unwrap();
        assert_eq!(apply(&child, MutationOp::AddForwardJumper, h, 3), None);
        // The minimal genome has no deeper neuron at all.
        assert_eq!(
            apply(
                &Genome::minimal(3, 2).unwrap(),
                MutationOp::AddForwardJumper,
                0,
                3
            ),
            None
        );
    }

    #[test]
    fn add_recurrent_jumper_and_bias_are_silent() {
        let p = parent();
        let r = apply(&p, MutationOp::AddRecurrentJumper, 0, 5).unwrap();
        assert!(r.has_recurrent());
        assert!(matches!(r.genes()[1], Gene::Recurrent { weight: 0.0, .. }));
        assert_eq!(outputs_over_steps(&r, 3), outputs_over_steps(&p, 3));
        let b = apply(&p, MutationOp::AddBias, 0, 5).unwrap();
        assert_eq!(b.genes()[1], Gene::Bias { weight: 0.0 });
        assert_eq!(outputs_over_steps(&b, 2), outputs_over_steps(&p, 2));
        assert_eq!(
            apply(&b, MutationOp::AddBias, 0, 5),
            None,
            "one bias per neuron"
        );
    }

    #[test]
    fn remove_connection_removes_one_non_neuron_child() {
        let p = parent();
        let child = apply(&p, MutationOp::RemoveConnection, 0, 9).unwrap();
        assert_eq!(child.len(), p.len() - 1);
        assert_eq!(child.layout().children(0).count(), 3);
        // A neuron with a single child keeps it.
        let lone = Genome::new(
            1,
            1,
            vec![
                Gene::Neuron {
                    id: 0,
                    inputs: 1,
                    activation: Activation::Linear,
                    weight: 1.0,
                },
                Gene::Input {
                    index: 0,
                    weight: 1.0,
                },
            ],
        )
        .unwrap();
        assert_eq!(apply(&lone, MutationOp::RemoveConnection, 0, 9), None);
    }

    #[test]
    fn operators_refuse_a_target_that_is_not_a_neuron() {
        let p = parent();
        let err = p
            .apply_mutation(
                MutationOp::AddBias,
                1,
                &MutationSettings::default(),
                &mut rng(0),
            )
            .unwrap_err();
        assert_eq!(err, MutationError::NotANeuron { gene: 1 });
        let err = p
            .apply_mutation(
                MutationOp::AddBias,
                999,
                &MutationSettings::default(),
                &mut rng(0),
            )
            .unwrap_err();
        assert_eq!(err, MutationError::NotANeuron { gene: 999 });
    }

    #[test]
    fn mutate_always_changes_the_structure_and_is_seeded() {
        let p = parent();
        let s = MutationSettings::default();
        for rate in [0.0, 0.5, 1.0] {
            for seed in 0..50 {
                let (child, applied) = p.mutate(rate, &s, &mut rng(seed)).unwrap();
                assert!(!applied.is_empty());
                assert_ne!(child.genes().len(), p.genes().len());
                if rate == 0.0 {
                    assert_eq!(applied.len(), 1, "the fallback applies exactly one");
                }
                let (again, _) = p.mutate(rate, &s, &mut rng(seed)).unwrap();
                assert_eq!(again, child, "same seed, same child");
            }
        }
        let all: Vec<usize> = (0..20)
            .map(|seed| p.mutate(1.0, &s, &mut rng(seed)).unwrap().1.len())
            .collect();
        assert!(all.iter().all(|&k| k <= p.neuron_count()));
        assert!(
            all.iter().any(|&k| k > 1),
            "rate 1 mutates every neuron it can: {all:?}"
        );
    }

    #[test]
    fn mutate_refuses_bad_settings() {
        let p = parent();
        let off = MutationSettings {
            add_subnetwork: false,
            add_forward_jumper: false,
            ..Default::default()
        };
        assert_eq!(
            p.mutate(0.5, &off, &mut rng(0)).unwrap_err(),
            MutationError::NoOperatorEnabled
        );
        assert!(matches!(
            p.mutate(1.5, &MutationSettings::default(), &mut rng(0)),
            Err(MutationError::Setting {
                name: "structural_mutation_rate",
                ..
            })
        ));
        let zero = MutationSettings {
            new_neuron_input_fraction: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            p.mutate(0.5, &zero, &mut rng(0)),
            Err(MutationError::Setting {
                name: "new_neuron_input_fraction",
                ..
            })
        ));
        // Only bias on, and every neuron already has one: nothing can change.
        let bias_only = MutationSettings {
            add_subnetwork: false,
            add_forward_jumper: false,
            add_bias: true,
            ..Default::default()
        };
        let mut g = Genome::minimal(1, 1).unwrap();
        g = g
            .apply_mutation(MutationOp::AddBias, 0, &bias_only, &mut rng(0))
            .unwrap()
            .unwrap();
        assert!(matches!(
            g.mutate(0.5, &bias_only, &mut rng(0)),
            Err(MutationError::NothingApplicable { .. })
        ));
    }
}
