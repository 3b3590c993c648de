//! Which weights of a child structure it inherited from its parent, so that a child's
//! optimisation can start from its parent's search distribution.
//!
//! A weight is named by what it connects rather than by its position, which mutations
//! shift: the id of the neuron it feeds, what it is (a neuron's outgoing weight, an
//! input, a bias, a jumper) with its source, and how many equal genes that neuron has
//! before it. Mutations insert genes and remove connections but never rename a neuron,
//! so a name present in both genomes is the same connection.

use std::collections::HashMap;

use super::{Gene, Genome, NeuronId};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Source {
    Neuron(NeuronId),
    Input(u32),
    Bias,
    Forward(NeuronId),
    Recurrent(NeuronId),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct WeightName {
    feeds: NeuronId,
    source: Source,
    occurrence: u32,
}

impl Genome {
    /// The names of the optimisable weights, in weight order.
    fn weight_names(&self) -> Vec<WeightName> {
        let mut seen: HashMap<(NeuronId, Source), u32> = HashMap::new();
        (0..self.genes.len())
            .filter_map(|g| {
                let parent = self.layout.parent(g)?;
                let feeds = self.genes[parent].neuron_id()?;
                let source = match self.genes[g] {
                    Gene::Neuron { id, .. } => Source::Neuron(id),
                    Gene::Input { index, .. } => Source::Input(index),
                    Gene::Bias { .. } => Source::Bias,
                    Gene::Forward { source, .. } => Source::Forward(source),
                    Gene::Recurrent { source, .. } => Source::Recurrent(source),
                };
                let count = seen.entry((feeds, source)).or_insert(0);
                let occurrence = *count;
                *count += 1;
                Some(WeightName {
                    feeds,
                    source,
                    occurrence,
                })
            })
            .collect()
    }

    /// For each of this genome's optimisable weights, the index of the same connection
    /// among `parent`'s weights, or `None` for a connection the parent does not have.
    pub fn weights_from(&self, parent: &Genome) -> Vec<Option<usize>> {
        let index: HashMap<WeightName, usize> = parent
            .weight_names()
            .into_iter()
            .enumerate()
            .map(|(i, name)| (name, i))
            .collect();
        self.weight_names()
            .iter()
            .map(|name| index.get(name).copied())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::genome::{MutationOp, MutationSettings};

    use super::*;

    #[test]
    fn a_genome_inherits_every_weight_from_itself() {
        let g = Genome::one_hidden_layer(10, 3, 4).unwrap();
        let own = g.weights_from(&g);
        assert_eq!(own, (0..g.weight_count()).map(Some).collect::<Vec<_>>());
    }

    #[test]
    fn a_mutated_child_maps_its_old_weights_to_the_parents_and_marks_the_new_ones() {
        let settings = MutationSettings {
            add_recurrent_jumper: true,
            remove_connection: true,
            add_bias: true,
            ..MutationSettings::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut parent = Genome::one_hidden_layer(10, 3, 4).unwrap();
        // Distinct weights, so that a mapped weight can be checked by value.
        let distinct: Vec<f64> = (0..parent.weight_count())
            .map(|i| i as f64 + 10.5)
            .collect();
        parent.set_weights(&distinct).unwrap();
        for _ in 0..40 {
            let (child, _) = parent.mutate(0.3, &settings, &mut rng).unwrap();
            let from = child.weights_from(&parent);
            assert_eq!(from.len(), child.weight_count());
            let (pw, cw) = (parent.weights(), child.weights());
            let mut used = vec![false; pw.len()];
            for (k, origin) in from.iter().enumerate() {
                if let Some(p) = *origin {
                    assert_eq!(cw[k], pw[p], "weight {k} maps to parent weight {p}");
                    assert!(!used[p], "parent weight {p} is mapped twice");
                    used[p] = true;
                } else {
                    // A new gene starts at 0 or within the new-weight range (±1), never
                    // at one of the parent's values (10.5 and up).
                    assert!(cw[k].abs() <= 1.0, "new weight {k} is {}", cw[k]);
                }
            }
            let new = from.iter().filter(|o| o.is_none()).count();
            let dropped = used.iter().filter(|u| !**u).count();
            assert_eq!(child.weight_count(), parent.weight_count() + new - dropped);
        }
    }

    #[test]
    fn a_removed_connection_is_not_inherited_and_a_new_jumper_is_new() {
        let settings = MutationSettings::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let parent = Genome::one_hidden_layer(10, 3, 2).unwrap();
        let output = parent.neuron_indices().next().unwrap();
        let removed = parent
            .apply_mutation(MutationOp::RemoveConnection, output, &settings, &mut rng)
            .unwrap()
            .expect("an output neuron has a removable connection");
        let from = removed.weights_from(&parent);
        assert_eq!(from.len(), parent.weight_count() - 1);
        assert!(from.iter().all(Option::is_some));
        let hidden = parent.neuron_indices().nth(1).unwrap();
        let fresh = Genome::one_hidden_layer(10, 3, 2).unwrap();
        // A hidden neuron of one_hidden_layer already has its bias: add a jumper instead.
        let jumped = fresh
            .apply_mutation(MutationOp::AddRecurrentJumper, hidden, &settings, &mut rng)
            .unwrap()
            .expect("a recurrent jumper can always be added once");
        let from = jumped.weights_from(&fresh);
        assert_eq!(from.iter().filter(|o| o.is_none()).count(), 1);
    }
}
