//! Run configs read with the built-in tasks: the paper's defaults, presets, and the
//! refusal of a bad key, named.

use eant_common::config::{RunConfig, Strategy};
use eant_common::genome::Activation;
use eant_tasks::pole::PoleSettings;
use eant_tasks::servo::{PoseSet, ServoSettings};
use eant_tasks::{config_from_toml, preset, registry};

#[test]
fn defaults_are_the_papers_and_round_trip_through_toml() {
    let config = preset("servo3").unwrap();
    assert_eq!(config.max_population, 20);
    assert_eq!(config.structural_mutation_rate, 0.5);
    assert_eq!(config.runs_per_individual, 3);
    assert_eq!(config.max_results_per_individual, 2);
    assert_eq!(config.strategy, Strategy::Cmaes);
    assert!(config.mutation.add_subnetwork && config.mutation.add_forward_jumper);
    assert!(!config.mutation.add_recurrent_jumper && !config.mutation.crossover);
    assert_eq!(
        (config.es.population_factor, config.es.generations),
        (7, 15)
    );
    assert_eq!(config_from_toml("").unwrap(), config);
    assert_eq!(config_from_toml(&config.to_toml()).unwrap(), config);
    let custom = config_from_toml(
        "seed = 9\nstrategy = \"es\"\ntarget_error = 150.0\n[es]\npopulation_factor = 14\ngenerations = 30\n",
    )
    .unwrap();
    assert_eq!((custom.seed, custom.strategy), (9, Strategy::Es));
    assert_eq!(custom.target_error, Some(150.0));
    assert_eq!(
        (custom.es.population_factor, custom.es.generations),
        (14, 30)
    );
    assert_eq!(config_from_toml(&custom.to_toml()).unwrap(), custom);
    let beyond = config_from_toml(
        "[cmaes]\nchild_sigma0 = 0.01\nfevals_per_weight = 300\n[servo]\nfitness_set = \"extra2000\"\nfitness_margin = 0.03\n",
    )
    .unwrap();
    let servo = ServoSettings::of(&beyond).unwrap();
    assert_eq!(
        (servo.fitness_set, servo.fitness_margin),
        (PoseSet::Extra2000, 0.03)
    );
    assert_eq!(config_from_toml(&beyond.to_toml()).unwrap(), beyond);
    assert!(beyond.to_toml().contains("fitness_set = \"extra2000\""));
    // The names before the sets were named by what they are still read, for a release.
    let old = config_from_toml("[servo]\nfitness_set = \"train\"\n").unwrap();
    assert_eq!(
        ServoSettings::of(&old).unwrap().fitness_set,
        PoseSet::Extra2000
    );
    let old = config_from_toml("[servo]\nfitness_set = \"test\"\n").unwrap();
    assert_eq!(
        ServoSettings::of(&old).unwrap().fitness_set,
        PoseSet::Paper937
    );
}

fn refused(text: &str) -> String {
    config_from_toml(text).unwrap_err().to_string()
}

#[test]
fn bad_configs_are_refused_naming_the_key() {
    let unknown = refused("seed = 1\nmutation_rate = 0.5\n");
    assert!(unknown.contains("mutation_rate"), "{unknown}");
    let nested = refused("[cmaes]\nsigma = 0.5\n");
    assert!(nested.contains("sigma"), "{nested}");
    let rate = refused("structural_mutation_rate = 1.5\n");
    assert!(
        rate.contains("structural_mutation_rate") && rate.contains("[0, 1]"),
        "{rate}"
    );
    let runs = refused("runs_per_individual = 0\n");
    assert!(runs.contains("runs_per_individual"), "{runs}");
    let child = refused("[cmaes]\nchild_sigma0 = 0.0\n");
    assert!(child.contains("cmaes.child_sigma0"), "{child}");
    let margin = refused("[servo]\nfitness_margin = 0.5\n");
    assert!(margin.contains("servo.fitness_margin"), "{margin}");
    let set = refused("[servo]\nfitness_set = \"validation\"\n");
    assert!(
        set.contains("validation") && set.contains("paper937") && set.contains("extra2000"),
        "{set}"
    );
    // The servo task's keys live in its section.
    let top = refused("fitness_set = \"extra2000\"\n");
    assert!(top.contains("fitness_set"), "{top}");
    let servo_key = refused("[servo]\nposes = 3\n");
    assert!(
        servo_key.contains("`servo`") && servo_key.contains("poses"),
        "{servo_key}"
    );
    let sigma = refused("[es]\nsigma0 = -1.0\n");
    assert!(sigma.contains("es.sigma0"), "{sigma}");
    let crossover = refused("[mutation]\ncrossover = true\n");
    assert!(crossover.contains("mutation.crossover"), "{crossover}");
    let strategy = refused("strategy = \"neat\"\n");
    assert!(strategy.contains("neat"), "{strategy}");
    let wrong_type = refused("generations = \"ten\"\n");
    assert!(
        wrong_type.contains("generations") || wrong_type.contains("integer"),
        "{wrong_type}"
    );
    let none_on = refused("[mutation]\nadd_subnetwork = false\nadd_forward_jumper = false\n");
    assert!(none_on.contains("mutation"), "{none_on}");
    let hidden = refused("initial_hidden = 5000\n");
    assert!(
        hidden.contains("initial_hidden") && hidden.contains("4096"),
        "{hidden}"
    );
    let no_budget = refused("max_total_fevals = 0\n");
    assert!(no_budget.contains("max_total_fevals"), "{no_budget}");
    let negative = refused("initial_hidden = -1\n");
    assert!(negative.contains("initial_hidden"), "{negative}");
}

/// The pole presets in `experiments/` spell out the built-in ones, so `run --task`
/// and `seeds --config experiments/<task>.toml` run the same settings.
#[test]
fn the_pole_preset_files_are_the_built_in_presets() {
    for (file, task) in [("dpv", "dpv"), ("dpnv", "dpnv")] {
        let path = format!("{}/../experiments/{file}.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap();
        let from_file = config_from_toml(&text).unwrap();
        assert_eq!(from_file, preset(task).unwrap(), "{path}");
    }
    // DPNV's headline starts minimal, as NEAT and EANT did; the self-loop is a variant.
    let dpnv = preset("dpnv").unwrap();
    assert!(!dpnv.initial_self_loop && dpnv.restart_after == 1);
    let path = format!(
        "{}/../experiments/dpnv-self-loop.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let variant = config_from_toml(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(
        variant,
        RunConfig {
            initial_self_loop: true,
            ..dpnv
        }
    );
}

#[test]
fn an_initial_hidden_layer_is_kept_through_the_written_settings() {
    let fixed = config_from_toml("initial_hidden = 8\ngenerations = 1\n").unwrap();
    assert_eq!(fixed.initial_hidden, Some(8));
    assert_eq!(config_from_toml(&fixed.to_toml()).unwrap(), fixed);
    let default = preset("servo3").unwrap();
    assert!(!default.to_toml().contains("initial_hidden"));
    assert_eq!(config_from_toml(&default.to_toml()).unwrap(), default);
}

#[test]
fn a_task_fills_absent_keys_from_its_preset_and_keeps_the_given_ones() {
    let dpnv = config_from_toml("task = \"dpnv\"\n").unwrap();
    assert_eq!(dpnv, preset("dpnv").unwrap());
    assert!(dpnv.mutation.add_recurrent_jumper && dpnv.mutation.add_subnetwork);
    assert_eq!(dpnv.output_activation, Activation::Tanh);
    assert_eq!((dpnv.cmaes.sigma0, dpnv.cmaes.max_fevals), (1.0, 300));
    let pole = PoleSettings::of(&dpnv).unwrap();
    assert!(!pole.cart_friction && !pole.bias_input);
    // A nested key keeps its table's other preset values.
    let tuned = config_from_toml(
        "task = \"dpnv\"\n[cmaes]\nmax_fevals = 500\n[pole]\ncart_friction = true\n",
    )
    .unwrap();
    assert_eq!((tuned.cmaes.max_fevals, tuned.cmaes.sigma0), (500, 1.0));
    assert!(PoleSettings::of(&tuned).unwrap().cart_friction);
    assert!(tuned.mutation.add_recurrent_jumper);
    assert_eq!(config_from_toml(&tuned.to_toml()).unwrap(), tuned);
    // The command line's task wins over the file's, with its own preset.
    let dpv = registry()
        .config_from_toml("task = \"dpnv\"\nseed = 4\n", Some("dpv"))
        .unwrap();
    assert_eq!((dpv.task.as_str(), dpv.seed), ("dpv", 4));
    assert!(!dpv.mutation.add_recurrent_jumper);
    assert_eq!(dpv.cmaes.max_fevals, 2_000);
    // The servo task's defaults are the paper's, as before.
    assert_eq!(preset("servo3").unwrap(), preset("servo3").unwrap());
    assert_eq!(
        config_from_toml("task = \"servo3\"\n").unwrap(),
        preset("servo3").unwrap()
    );
}

#[test]
fn pole_task_keys_are_checked() {
    let unknown = refused("task = \"cartpole\"\n");
    assert!(
        unknown.contains("cartpole") && unknown.contains("dpnv"),
        "{unknown}"
    );
    let margin = refused("task = \"dpv\"\n[servo]\nfitness_margin = 0.03\n");
    assert!(
        margin.contains("[servo]") && margin.contains("another task") && margin.contains("[pole]"),
        "{margin}"
    );
    let pole_key = refused("task = \"dpv\"\n[pole]\nfriction = true\n");
    assert!(pole_key.contains("friction"), "{pole_key}");
    let sigmoid = refused("task = \"dpv\"\noutput_activation = \"sigmoid\"\n");
    assert!(sigmoid.contains("output_activation"), "{sigmoid}");
    let sp = refused("task = \"sp\"\n[pole]\ncart_friction = true\n");
    assert!(sp.contains("pole.cart_friction"), "{sp}");
    let not_a_string = refused("task = 3\n");
    assert!(not_a_string.contains("task"), "{not_a_string}");
    for task in registry().names() {
        assert_eq!(preset(task).unwrap().task, task);
    }
}

#[test]
fn differences_name_every_differing_key_with_both_values() {
    let base = preset("servo3").unwrap();
    assert!(base.differences(&base.clone()).is_empty());
    let other =
        config_from_toml("seed = 9\ntarget_error = 50.0\n[cmaes]\nmax_fevals = 123\n").unwrap();
    let keys: Vec<String> = base.differences(&other).into_iter().map(|d| d.0).collect();
    assert_eq!(keys, ["cmaes.max_fevals", "seed", "target_error"]);
    let seed = base
        .differences(&other)
        .into_iter()
        .find(|d| d.0 == "seed")
        .unwrap();
    assert_eq!((seed.1.as_str(), seed.2.as_str()), ("1", "9"));
}
