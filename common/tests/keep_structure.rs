//! `mutation.keep_structure`: children copy their parent, so the generations are local
//! restarts of one fixed network, the control for what a structural change adds.

use eant_common::config::{CmaesConfig, MutationOperators, RunConfig, Strategy};
use eant_common::explore::Exploration;
use eant_common::genome::Genome;
use eant_common::task::{QuadraticTask, initial_genome};

const TASK: QuadraticTask = QuadraticTask {
    inputs: 4,
    outputs: 2,
};

fn config(inherit: bool) -> RunConfig {
    RunConfig {
        seed: 5,
        generations: 5,
        max_population: 2,
        initial_hidden: Some(2),
        strategy: Strategy::Cmaes,
        mutation: MutationOperators {
            keep_structure: true,
            ..MutationOperators::default()
        },
        cmaes: CmaesConfig {
            max_fevals: 300,
            child_sigma0: Some(0.05),
            inherit_search: inherit,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    }
}

fn initial(config: &RunConfig) -> Genome {
    initial_genome(&TASK, config).unwrap()
}

#[test]
fn every_child_is_its_parent_and_the_restarts_still_improve_the_best() {
    let config = config(false);
    let mut exploration = Exploration::new(config.clone(), initial(&config)).unwrap();
    let structure = initial(&config);
    let mut best = Vec::new();
    for generation in 0..config.generations {
        let parents = exploration.population().to_vec();
        let jobs = exploration.jobs_for_generation().unwrap();
        for job in &jobs {
            assert_eq!(job.genome.weight_count(), structure.weight_count());
            if generation > 0 {
                let parent = parents
                    .iter()
                    .find(|p| Some(p.id) == job.parent)
                    .expect("a child's parent is in the population");
                assert_eq!(
                    job.genome, parent.genome,
                    "the child is a copy of its parent"
                );
                assert!(
                    job.start.is_none(),
                    "without inherit_search it starts isotropic"
                );
            }
            let results = job.run_all(&TASK, 1).unwrap();
            exploration.accept(job.individual, results).unwrap();
        }
        exploration.finish_generation().unwrap();
        best.push(exploration.population()[0].error);
    }
    assert!(
        best.windows(2).all(|w| w[1] <= w[0]),
        "the best never gets worse: {best:?}"
    );
    assert!(
        best.last() < best.first(),
        "restarts around the best weights improve on generation 0: {best:?}"
    );
}

#[test]
fn with_inheritance_a_copy_starts_from_its_parents_distribution_unchanged() {
    let config = config(true);
    let mut exploration = Exploration::new(config.clone(), initial(&config)).unwrap();
    let jobs = exploration.jobs_for_generation().unwrap();
    for job in &jobs {
        let results = job.run_all(&TASK, 1).unwrap();
        exploration.accept(job.individual, results).unwrap();
    }
    exploration.finish_generation().unwrap();
    let parents = exploration.population().to_vec();
    for child in exploration.jobs_for_generation().unwrap() {
        let parent = parents.iter().find(|p| Some(p.id) == child.parent).unwrap();
        assert_eq!(child.genome, parent.genome);
        assert_eq!(child.start.as_ref(), parent.search.as_ref());
    }
}

#[test]
fn all_operators_off_is_refused_unless_the_structure_is_kept() {
    let off = MutationOperators {
        add_subnetwork: false,
        add_forward_jumper: false,
        ..MutationOperators::default()
    };
    let refused = RunConfig {
        mutation: off.clone(),
        ..RunConfig::default()
    };
    let message = refused.validate().unwrap_err().to_string();
    assert!(message.contains("mutation"), "{message}");
    let kept = RunConfig {
        mutation: MutationOperators {
            keep_structure: true,
            ..off
        },
        ..RunConfig::default()
    };
    assert_eq!(kept.validate().map_err(|e| e.to_string()), Ok(()));
}
