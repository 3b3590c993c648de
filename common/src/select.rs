//! Selection (docs/engine.md, section 3): the current population and every returned result, ranked
//! by error with ties to the lower id (then the lower run), kept greedily: at most
//! `max_population`, never two identical genomes, at most `max_results_per_individual`
//! results of the same child. A pure function of its inputs, so the order in which
//! results arrived cannot matter.

use crate::genome::Genome;
use crate::optim::SearchState;

/// A member of the population: a structure, its optimised weights and their error.
#[derive(Clone, Debug, PartialEq)]
pub struct Individual {
    /// Its id, unique within the run.
    pub id: u64,
    /// The generation whose job optimised it.
    pub generation: u32,
    /// The individual whose mutation made its structure (none for generation 0).
    pub parent: Option<u64>,
    /// The error of its weights on the task; lower is better.
    pub error: f64,
    /// Its structure with its optimised weights.
    pub genome: Genome,
    /// The search distribution its weights' run ended with, kept when children inherit
    /// it (`cmaes.inherit_search`).
    pub search: Option<SearchState>,
}

/// One optimisation result of a child made this generation, with the child's weights
/// replaced by the result's.
#[derive(Clone, Debug, PartialEq)]
pub struct Offspring {
    /// The child's id, which its first kept result takes.
    pub child: u64,
    /// The optimisation run that gave this result; breaks ties after the id.
    pub run: u32,
    /// The generation whose job optimised the child.
    pub generation: u32,
    /// The individual whose mutation made the child's structure (none for generation 0).
    pub parent: Option<u64>,
    /// The error of the result's weights on the task; lower is better.
    pub error: f64,
    /// The child's structure with the result's weights.
    pub genome: Genome,
    /// The search distribution the result's run ended with, if kept.
    pub search: Option<SearchState>,
}

/// The bounds selection keeps to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// The most individuals the next population holds.
    pub max_population: usize,
    /// The most results of one child that are kept (surviving members are not counted).
    pub max_results_per_individual: usize,
}

/// The next population. The first kept result of a child takes the child's id; a further
/// one gets a fresh id from `next_id`, in rank order.
pub fn select(
    population: &[Individual],
    offspring: &[Offspring],
    limits: Limits,
    next_id: &mut u64,
) -> Vec<Individual> {
    enum Source<'a> {
        Member(&'a Individual),
        Result(&'a Offspring),
    }
    let key = |s: &Source| match s {
        Source::Member(m) => (m.error, m.id, 0),
        Source::Result(o) => (o.error, o.child, o.run),
    };
    let mut ranked: Vec<Source> = population
        .iter()
        .map(Source::Member)
        .chain(offspring.iter().map(Source::Result))
        .collect();
    ranked.sort_by(|a, b| {
        let (ea, ia, ra) = key(a);
        let (eb, ib, rb) = key(b);
        ea.total_cmp(&eb).then(ia.cmp(&ib)).then(ra.cmp(&rb))
    });

    let mut kept: Vec<Individual> = Vec::with_capacity(limits.max_population);
    let mut kept_per_child: std::collections::BTreeMap<u64, usize> = Default::default();
    for source in ranked {
        if kept.len() == limits.max_population {
            break;
        }
        let genome = match &source {
            Source::Member(m) => &m.genome,
            Source::Result(o) => &o.genome,
        };
        if kept.iter().any(|k| &k.genome == genome) {
            continue;
        }
        match source {
            Source::Member(m) => kept.push(m.clone()),
            Source::Result(o) => {
                let count = kept_per_child.entry(o.child).or_insert(0);
                if *count == limits.max_results_per_individual {
                    continue;
                }
                let id = if *count == 0 {
                    o.child
                } else {
                    let id = *next_id;
                    *next_id += 1;
                    id
                };
                *count += 1;
                kept.push(Individual {
                    id,
                    generation: o.generation,
                    parent: o.parent,
                    error: o.error,
                    genome: o.genome.clone(),
                    search: o.search.clone(),
                });
            }
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distinct genomes: the minimal 2→1 genome with its two weights set to (tag, 0).
    fn genome(tag: f64) -> Genome {
        Genome::minimal(2, 1)
            .unwrap()
            .with_weights(&[tag, 0.0])
            .unwrap()
    }

    fn member(id: u64, error: f64, tag: f64) -> Individual {
        Individual {
            id,
            generation: 0,
            parent: None,
            error,
            genome: genome(tag),
            search: None,
        }
    }

    fn result(child: u64, run: u32, error: f64, tag: f64) -> Offspring {
        Offspring {
            child,
            run,
            generation: 1,
            parent: Some(0),
            error,
            genome: genome(tag),
            search: None,
        }
    }

    const LIMITS: Limits = Limits {
        max_population: 20,
        max_results_per_individual: 2,
    };

    fn ids(kept: &[Individual]) -> Vec<u64> {
        kept.iter().map(|k| k.id).collect()
    }

    #[test]
    fn ranks_by_error_and_breaks_ties_by_id_then_run() {
        let population = [member(4, 10.0, 1.0), member(2, 10.0, 2.0)];
        let offspring = [
            result(9, 1, 5.0, 3.0),
            result(7, 0, 10.0, 4.0),
            result(9, 0, 5.0, 5.0),
        ];
        let mut next_id = 20;
        let kept = select(&population, &offspring, LIMITS, &mut next_id);
        // Child 9's run 0 before its run 1 at equal error; at error 10, ids 2, 4, 7.
        assert_eq!(ids(&kept), vec![9, 20, 2, 4, 7]);
        assert_eq!(kept[0].genome, genome(5.0));
        assert_eq!(kept[1].genome, genome(3.0));
        assert_eq!(next_id, 21);
    }

    #[test]
    fn an_identical_genome_is_kept_once() {
        let population = [member(1, 50.0, 1.0)];
        // Run 0 found the same weights as the member; run 1 found the same as run 0 did.
        let offspring = [
            result(5, 0, 50.0, 1.0),
            result(6, 0, 40.0, 2.0),
            result(6, 1, 40.0, 2.0),
        ];
        let kept = select(&population, &offspring, LIMITS, &mut 100);
        assert_eq!(ids(&kept), vec![6, 1]);
    }

    #[test]
    fn a_third_result_of_one_child_is_dropped() {
        let offspring = [
            result(3, 0, 1.0, 1.0),
            result(3, 1, 2.0, 2.0),
            result(3, 2, 3.0, 3.0),
            result(4, 0, 4.0, 4.0),
        ];
        let kept = select(&[], &offspring, LIMITS, &mut 10);
        assert_eq!(ids(&kept), vec![3, 10, 4]);
        assert!(kept.iter().all(|k| k.genome != genome(3.0)));
    }

    #[test]
    fn the_population_is_capped() {
        let population: Vec<Individual> = (0..15)
            .map(|i| member(i, 100.0 + i as f64, i as f64))
            .collect();
        let offspring: Vec<Offspring> = (0..10)
            .map(|i| result(100 + i, 0, 50.0 + i as f64, 1000.0 + i as f64))
            .collect();
        let kept = select(&population, &offspring, LIMITS, &mut 1000);
        assert_eq!(kept.len(), 20);
        // All ten children (errors 50–59) and the ten best members (errors 100–109).
        let mut expected: Vec<u64> = (100..110).collect();
        expected.extend(0..10);
        assert_eq!(ids(&kept), expected);
        let smaller = Limits {
            max_population: 3,
            ..LIMITS
        };
        assert_eq!(
            ids(&select(&population, &offspring, smaller, &mut 1000)),
            vec![100, 101, 102]
        );
    }
}
