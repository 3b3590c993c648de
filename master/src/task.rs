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
                ..Default::default()
            },
        }
    }

    /// The run's first structure: the minimal one, with the configured output neurons.
    pub fn initial_genome(&self, config: &RunConfig) -> Result<Genome> {
        let task = self.task();
        Ok(Genome::minimal_with(
            task.inputs(),
            task.outputs(),
            config.output_activation,
        )?)
    }
}
