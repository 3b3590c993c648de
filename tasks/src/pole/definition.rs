//! The pole benchmarks as registrations: one per benchmark, sharing the `[pole]`
//! settings; each champion's line carries its steps, fitness and success test; a run's
//! end writes `summary.json` (the evaluation counts) and, when solved, `solution.json`.

use std::sync::Arc;

use super::outcome::Outcome;
use super::{PoleKind, PoleSettings, PoleTask};
use eant_common::config::{CmaesConfig, ConfigError, MutationOperators, RunConfig};
use eant_common::driver::RunSummary;
use eant_common::genome::{Activation, Genome};
use eant_common::registry::{BoxError, Evaluation, JsonMap, RunEnd, TaskDefinition, TaskReport};
use eant_common::task::{Task, TaskError};

/// A pole benchmark, registered under its kind's name.
#[derive(Clone, Copy, Debug)]
pub struct PoleDefinition(pub PoleKind);

impl PoleSettings {
    /// The settings of a pole run's config (the tools and tests that read run settings).
    pub fn of(config: &RunConfig) -> Option<Self> {
        PoleKind::from_name(&config.task)?;
        let section = config.sections.get("pole").cloned().unwrap_or_default();
        section.try_into().ok()
    }
}

impl TaskDefinition for PoleDefinition {
    type Settings = PoleSettings;

    fn name(&self) -> &'static str {
        self.0.name()
    }

    fn about(&self) -> &'static str {
        match self.0 {
            PoleKind::Sp => "single pole balancing (a smoke test)",
            PoleKind::Dpv => "double pole balancing with velocities",
            PoleKind::Dpnv => "double pole balancing without velocities (needs memory)",
        }
    }

    fn section(&self) -> &'static str {
        "pole"
    }

    fn setting_doc(&self, key: &str) -> Option<&'static str> {
        use documented::DocumentedFields;
        super::PoleSettings::get_field_docs(key).ok()
    }

    /// Tanh outputs (F = 10·y, Shark's mapping) and budgets sized for the fast solutions
    /// (EXPERIMENTS.md), with recurrent jumpers on for DPNV, which needs memory.
    fn preset(&self, config: &mut RunConfig) {
        config.output_activation = Activation::Tanh;
        config.cmaes = CmaesConfig {
            sigma0: 1.0,
            max_fevals: 2_000,
            ..CmaesConfig::default()
        };
        match self.0 {
            PoleKind::Sp => {}
            // One run per structure keeps the count to the generation's end near the
            // first solver's (both are the spec's counts).
            PoleKind::Dpv => config.runs_per_individual = 1,
            // Counted to the end of the generation whose best passes the test, small
            // generations win: one structure, one run, started again whenever a
            // generation brings no improvement. From the minimal structure, as NEAT and
            // EANT started: the memory is for the search to find.
            PoleKind::Dpnv => {
                config.generations = 300;
                config.max_population = 1;
                config.runs_per_individual = 1;
                config.max_results_per_individual = 1;
                config.restart_after = 1;
                config.mutation = MutationOperators {
                    add_recurrent_jumper: true,
                    ..MutationOperators::default()
                };
                config.cmaes.max_fevals = 300;
            }
        }
    }

    fn check(&self, settings: &PoleSettings, config: &RunConfig) -> Result<(), ConfigError> {
        if config.output_activation == Activation::Sigmoid {
            return Err(ConfigError::Unsupported {
                key: "output_activation",
                reason: "a pole task maps an output y to o = (y + 1)/2; a sigmoid's (0, 1) \
                         could only push one way (use tanh or linear)",
            });
        }
        if settings.robust_success > super::robust::NUDGED_STARTS as u32 {
            return Err(ConfigError::Unsupported {
                key: "pole.robust_success",
                reason: "there are 12 nudged starts (each state component up and down)",
            });
        }
        if self.0 == PoleKind::Sp && settings.robust_success > 0 {
            return Err(ConfigError::Unsupported {
                key: "pole.robust_success",
                reason: "the single pole is a smoke test with no long balance to perturb",
            });
        }
        if self.0 == PoleKind::Sp && settings.cart_friction {
            return Err(ConfigError::Unsupported {
                key: "pole.cart_friction",
                reason: "the single pole (Wieland/RK4) has no cart friction in the spec",
            });
        }
        Ok(())
    }

    fn build(&self, settings: &PoleSettings) -> Result<Arc<dyn Task>, BoxError> {
        Ok(Arc::new(PoleTask::new(self.0, *settings)))
    }

    fn report(&self, settings: &PoleSettings) -> Result<Box<dyn TaskReport>, BoxError> {
        Ok(Box::new(PoleReport(PoleTask::new(self.0, *settings))))
    }

    fn tools(&self) -> Option<&dyn eant_common::tools::TaskTools> {
        Some(self)
    }
}

/// The normative assessment (the reference interpreter) of each champion.
struct PoleReport(PoleTask);

impl TaskReport for PoleReport {
    fn champion(&self, genome: &Genome) -> Result<JsonMap, TaskError> {
        let a = self.0.assess_genome(genome)?;
        let mut fields = JsonMap::new();
        fields.insert("champion_steps".into(), a.steps.into());
        fields.insert("champion_fitness".into(), a.fitness.into());
        fields.insert("champion_solved".into(), a.solved.into());
        if let Some(score) = a.generalization {
            fields.insert("champion_generalization".into(), score.into());
        }
        Ok(fields)
    }

    fn eval(&self, genome: &Genome) -> Result<Evaluation, TaskError> {
        let task = &self.0;
        let (kind, settings) = (task.kind(), task.settings());
        let a = task.assess_genome(genome)?;
        let mut json = serde_json::json!({
            "task": kind.name(),
            "cart_friction": settings.cart_friction,
            "bias_input": settings.bias_input,
            "steps": a.steps,
            "max_steps": task.max_steps(),
            "fitness": a.fitness,
            "error": a.error,
            "solved": a.solved,
        });
        if kind == PoleKind::Dpnv {
            json["long_test_steps"] = serde_json::json!(a.long_test_steps);
            json["generalization"] = serde_json::json!(a.generalization);
        }
        if settings.robust_success > 0 {
            // DPV's success is then a test too; say it ran, and with how many nudges.
            json["long_test_steps"] = serde_json::json!(a.long_test_steps);
            json["robust_success"] = settings.robust_success.into();
        }
        let on_off = |on: bool| if on { "on" } else { "off" };
        let mut text = format!(
            "on {} (cart friction {}, bias input {}):\n  steps balanced    {} of {}\n  \
             fitness           {}\n",
            kind.name(),
            on_off(settings.cart_friction),
            on_off(settings.bias_input),
            a.steps,
            task.max_steps(),
            a.fitness
        );
        if let Some(steps) = a.long_test_steps {
            text.push_str(&format!("  long test         {steps} steps\n"));
        }
        if let Some(score) = a.generalization {
            text.push_str(&format!("  generalisation    {score} of 625\n"));
        }
        text.push_str(&format!("  solved            {}\n", a.solved));
        Ok(Evaluation { text, json })
    }

    fn run_end(&self, config: &RunConfig, summary: &RunSummary) -> Result<RunEnd, TaskError> {
        let outcome = Outcome::of(&self.0, config, summary);
        let record = serde_json::to_value(&outcome).expect("an outcome serialises");
        let mut files = vec![(
            "summary.json".to_string(),
            serde_json::to_string_pretty(&outcome).expect("an outcome serialises") + "\n",
        )];
        if let Some(solution) = &summary.solution {
            files.push(("solution.json".into(), solution.genome.to_json()));
        }
        Ok(RunEnd {
            lines: vec![outcome.line()],
            files,
            record: Some(record),
        })
    }
}
