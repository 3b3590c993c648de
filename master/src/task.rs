//! The task a run's configuration names, built once for the engine and described to the
//! workers by the `TaskSpec` they rebuild it from (and fingerprint, to prove it is the same).

use anyhow::Result;
use eant_common::config::{RunConfig, TaskName};
use eant_common::genome::Genome;
use eant_common::pole::PoleTask;
use eant_common::servo::ServoTask;
use eant_common::task::Task;
use eant_proto::v1;

/// A run's fitness task.
pub enum RunTask {
    Servo(Box<ServoTask>),
    Pole(PoleTask),
}

impl RunTask {
    pub fn for_config(config: &RunConfig) -> Result<Self> {
        Ok(match config.task.pole() {
            None => RunTask::Servo(Box::new(ServoTask::with_margin(
                config.fitness_set,
                config.fitness_margin,
            )?)),
            Some(kind) => RunTask::Pole(PoleTask::new(kind, config.pole)),
        })
    }

    pub fn task(&self) -> &dyn Task {
        match self {
            RunTask::Servo(t) => t.as_ref(),
            RunTask::Pole(t) => t,
        }
    }

    pub fn into_shared(self) -> std::sync::Arc<dyn Task> {
        match self {
            RunTask::Servo(t) => std::sync::Arc::new(*t),
            RunTask::Pole(t) => std::sync::Arc::new(t),
        }
    }

    /// What a worker needs to build the same task.
    pub fn spec(config: &RunConfig) -> v1::TaskSpec {
        match config.task {
            TaskName::Servo3 => v1::TaskSpec {
                name: "servo".into(),
                pose_set: config.fitness_set.name().into(),
                margin: config.fitness_margin,
                ..Default::default()
            },
            pole => v1::TaskSpec {
                name: pole.name().into(),
                cart_friction: config.pole.cart_friction,
                bias_input: config.pole.bias_input,
                test_each_iteration: config.pole.test_each_iteration,
                ..Default::default()
            },
        }
    }

    /// The run's first structure: the minimal one, the one-hidden-layer network of
    /// `initial_hidden`, or the self-loop of `initial_self_loop`, with the configured
    /// output neurons.
    pub fn initial_genome(&self, config: &RunConfig) -> Result<Genome> {
        let task = self.task();
        let (inputs, outputs) = (task.inputs(), task.outputs());
        if config.initial_self_loop {
            anyhow::ensure!(
                outputs == 1,
                "initial_self_loop needs a task with one output; {} has {outputs}",
                task.name()
            );
            anyhow::ensure!(
                config.output_activation == eant_common::genome::Activation::Tanh,
                "initial_self_loop's output is tanh; output_activation is {:?}",
                config.output_activation
            );
            return Ok(Genome::self_loop(inputs)?);
        }
        Ok(match config.initial_hidden {
            None => Genome::minimal_with(inputs, outputs, config.output_activation)?,
            Some(hidden) => {
                Genome::one_hidden_layer_with(inputs, hidden, outputs, config.output_activation)?
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eant_common::driver::{MemoryReporter, run_in_process};
    use eant_common::genome::{Activation, Gene};

    fn initial(toml: &str) -> Genome {
        let config = RunConfig::from_toml(toml).unwrap();
        RunTask::for_config(&config)
            .unwrap()
            .initial_genome(&config)
            .unwrap()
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
            let said = RunConfig::from_toml(toml).unwrap_err().to_string();
            assert!(
                said.contains("initial_self_loop") && said.contains(named),
                "{said}"
            );
        }
        let linear = RunConfig::from_toml(
            "task = \"dpv\"\ninitial_self_loop = true\noutput_activation = \"linear\"\n",
        )
        .unwrap();
        let said = RunTask::for_config(&linear)
            .unwrap()
            .initial_genome(&linear)
            .unwrap_err()
            .to_string();
        assert!(said.contains("tanh"), "{said}");
    }

    /// One generation from a fixed hidden layer is CMA-ES on that topology: the champion
    /// keeps its structure, with tuned weights.
    #[test]
    fn one_generation_from_a_hidden_layer_optimises_that_fixed_topology() {
        let config = RunConfig::from_toml(
            "task = \"dpv\"\ninitial_hidden = 2\ngenerations = 1\n[cmaes]\nmax_fevals = 300\n",
        )
        .unwrap();
        let task = RunTask::for_config(&config).unwrap();
        let start = task.initial_genome(&config).unwrap();
        let summary = run_in_process(
            task.task(),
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
}
