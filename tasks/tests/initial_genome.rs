//! A run's first structure: minimal, one hidden layer, or the self-loop, refused where
//! the task cannot take it.

use eant_common::driver::{MemoryReporter, run_in_process};
use eant_common::genome::{Activation, Gene, Genome};
use eant_common::task::initial_genome;

fn initial(toml: &str) -> Genome {
    let config = eant_tasks::config_from_toml(toml).unwrap();
    let task = eant_tasks::registry().build(&config).unwrap();
    initial_genome(task.as_ref(), &config).unwrap()
}

#[test]
fn the_first_structure_is_minimal_or_the_configured_hidden_layer() {
    let minimal = initial("seed = 1\n");
    assert_eq!((minimal.neuron_count(), minimal.weight_count()), (3, 30));
    let mlp = initial("initial_hidden = 8\n");
    assert_eq!((mlp.inputs(), mlp.outputs()), (10, 3));
    assert_eq!(
        (mlp.neuron_count(), mlp.weight_count()),
        (11, 8 * 11 + 3 * 9)
    );
    let linear = initial("initial_hidden = 0\n");
    assert_eq!((linear.neuron_count(), linear.weight_count()), (3, 33));
    // A pole task's preset output (tanh) carries over to the network's output.
    let pole = initial("task = \"dpv\"\ninitial_hidden = 2\n");
    assert_eq!((pole.inputs(), pole.weight_count()), (6, 2 * 7 + 3));
    assert!(matches!(
        pole.genes()[0],
        Gene::Neuron {
            activation: Activation::Tanh,
            ..
        }
    ));
}

/// The self-loop start: the one tanh output fed by every input and by itself; refused
/// beside a hidden layer, on the servo task and with another output activation.
#[test]
fn the_self_loop_start_has_memory_and_is_refused_where_it_cannot_be() {
    let looped = initial("task = \"dpnv\"\ninitial_self_loop = true\n");
    assert_eq!(looped, Genome::self_loop(3).unwrap());
    assert!(
        looped
            .genes()
            .iter()
            .any(|g| matches!(g, Gene::Recurrent { .. }))
    );
    let with_bias =
        initial("task = \"dpnv\"\ninitial_self_loop = true\n[pole]\nbias_input = true\n");
    assert_eq!(with_bias.inputs(), 4);
    for (toml, named) in [
        (
            "task = \"dpnv\"\ninitial_self_loop = true\ninitial_hidden = 2\n",
            "initial_hidden",
        ),
        ("initial_self_loop = true\n", "three"),
    ] {
        let said = eant_tasks::config_from_toml(toml).unwrap_err().to_string();
        assert!(
            said.contains("initial_self_loop") && said.contains(named),
            "{said}"
        );
    }
    let linear = eant_tasks::config_from_toml(
        "task = \"dpv\"\ninitial_self_loop = true\noutput_activation = \"linear\"\n",
    )
    .unwrap();
    let task = eant_tasks::registry().build(&linear).unwrap();
    let said = initial_genome(task.as_ref(), &linear)
        .unwrap_err()
        .to_string();
    assert!(said.contains("tanh"), "{said}");
}

/// One generation from a fixed hidden layer is CMA-ES on that topology: the champion
/// keeps its structure, with tuned weights.
#[test]
fn one_generation_from_a_hidden_layer_optimises_that_fixed_topology() {
    let config = eant_tasks::config_from_toml(
        "task = \"dpv\"\ninitial_hidden = 2\ngenerations = 1\n[cmaes]\nmax_fevals = 300\n",
    )
    .unwrap();
    let task = eant_tasks::registry().build(&config).unwrap();
    let start = initial_genome(task.as_ref(), &config).unwrap();
    let summary = run_in_process(
        task.as_ref(),
        config,
        start.clone(),
        2,
        &mut MemoryReporter::default(),
    )
    .unwrap();
    let champion = &summary.champion.genome;
    assert_eq!(summary.generations, 1);
    assert_eq!(champion.neuron_count(), start.neuron_count());
    assert_eq!(champion.weight_count(), start.weight_count());
    assert_ne!(
        champion.weights(),
        start.weights(),
        "the weights were tuned"
    );
}

/// `initial_recurrence` wires the hidden layer's loops (the outputs' without one), and is
/// refused without a hidden layer to wire.
#[test]
fn initial_recurrence_gives_the_fixed_recurrent_topologies() {
    use eant_common::genome::Recurrence;
    let looped = initial("task = \"dpnv\"\ninitial_hidden = 4\ninitial_recurrence = \"self\"\n");
    assert_eq!(
        looped,
        Genome::one_hidden_layer_recurrent(3, 4, 1, Activation::Tanh, Recurrence::SelfLoops)
            .unwrap()
    );
    let recurrent = |g: &Genome| {
        g.genes()
            .iter()
            .filter(|g| matches!(g, Gene::Recurrent { .. }))
            .count()
    };
    assert_eq!(recurrent(&looped), 4);
    let full = initial("task = \"dpnv\"\ninitial_hidden = 4\ninitial_recurrence = \"full\"\n");
    assert_eq!(recurrent(&full), 16);
    let outputs = initial("initial_hidden = 0\ninitial_recurrence = \"full\"\n");
    assert_eq!((recurrent(&outputs), outputs.weight_count()), (9, 3 * 14));
    assert_eq!(
        recurrent(&initial(
            "initial_hidden = 4\ninitial_recurrence = \"none\"\n"
        )),
        0
    );
    let said = eant_tasks::config_from_toml("initial_recurrence = \"self\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        said.contains("initial_recurrence") && said.contains("initial_hidden"),
        "{said}"
    );
    let said = eant_tasks::config_from_toml("initial_hidden = 2\ninitial_recurrence = \"elman\"\n")
        .unwrap_err()
        .to_string();
    assert!(said.contains("elman"), "{said}");
}
