//! The settings of one EANT run: one struct, read from TOML, every key with the paper's
//! default (section 3.1) and checked before anything runs. Unknown keys are errors, so a
//! misspelt setting cannot be silently ignored.

use serde::{Deserialize, Serialize};

use std::collections::{BTreeMap, BTreeSet};

use crate::genome::{Activation, MutationSettings, Recurrence};
use crate::optim::{CmaesSettings, EsSettings};

/// Why a configuration was refused; the message names the key.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The document is not valid TOML, has an unknown or mistyped key, or names no known task.
    #[error("config: {0}")]
    Parse(String),
    /// A key's value lies outside the range it allows.
    #[error("config key `{key}` = {value} is outside the allowed range {allowed}")]
    OutOfRange {
        /// The key, dotted (e.g. `servo.fitness_margin`).
        key: &'static str,
        /// The refused value, as text.
        value: String,
        /// The allowed range, in interval notation (e.g. `[1, ∞)`).
        allowed: &'static str,
    },
    /// A setting, or a combination of settings, that the run does not support.
    #[error("config key `{key}`: {reason}")]
    Unsupported {
        /// The key (or table) refused.
        key: &'static str,
        /// Why it is refused, and what to set instead.
        reason: &'static str,
    },
    /// A task's own check (its key and reason are its own words).
    #[error("config key `{key}`: {reason}")]
    Invalid {
        /// The key refused, as the task names it.
        key: String,
        /// Why the task refused it.
        reason: String,
    },
}

/// How each structure's weights are optimised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// CMA-ES, the paper's new exploitation.
    Cmaes,
    /// The original EANT's self-adaptive evolution strategy.
    Es,
}

impl Strategy {
    /// The strategy's name as written in the config: `cmaes` or `es`.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Cmaes => "cmaes",
            Strategy::Es => "es",
        }
    }
}

/// Which structural mutation operators are on. The paper's runs: new sub-networks and
/// forward connections; recurrent connections and crossover off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, documented::DocumentedFields)]
#[serde(deny_unknown_fields, default)]
pub struct MutationOperators {
    /// Insert a new hidden neuron fed by a random subset of the inputs.
    pub add_subnetwork: bool,
    /// Connect a deeper neuron forward to a shallower one.
    pub add_forward_jumper: bool,
    /// Feed a neuron's previous value back (recurrent networks).
    pub add_recurrent_jumper: bool,
    /// Remove an input, bias or jumper connection.
    pub remove_connection: bool,
    /// Give a neuron a bias input.
    pub add_bias: bool,
    /// Crossover between structures. Not implemented: `true` is refused.
    pub crossover: bool,
    /// Every child keeps its parent's structure and weights (the operators above are
    /// then unused), so each generation restarts the optimisation around its parents'
    /// best weights: the control that tells what structural change adds to a restart.
    pub keep_structure: bool,
}

impl Default for MutationOperators {
    fn default() -> Self {
        MutationOperators {
            add_subnetwork: true,
            add_forward_jumper: true,
            add_recurrent_jumper: false,
            remove_connection: false,
            add_bias: false,
            crossover: false,
            keep_structure: false,
        }
    }
}

/// CMA-ES exploitation (every other CMA-ES parameter is Hansen's default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, documented::DocumentedFields)]
#[serde(deny_unknown_fields, default)]
pub struct CmaesConfig {
    /// Initial step size σ₀ around the individual's current weights. The servo task
    /// scales network outputs so that useful weights are of order 0.1 to 1; from the
    /// minimal genome, 0.05–0.1 reached the lowest errors in 10,000 evaluations (BENCHMARKS.md).
    pub sigma0: f64,
    /// σ₀ of a child's runs, which start from its parent's tuned weights; absent: `sigma0`.
    /// From a tuned 80-weight champion, σ₀ = 0.1 finds nothing better in 10,000
    /// evaluations where 0.01 gains 19 % (EXPERIMENTS.md).
    pub child_sigma0: Option<f64>,
    /// A child's runs start from its parent's search distribution (the step size and
    /// covariance its best run ended with) rather than from an isotropic σ₀: weights it
    /// inherited keep their learned scales and correlations, a new weight gets step
    /// `child_sigma0` (else `sigma0`), removed weights are dropped. Off: the paper's
    /// fresh start at every structure.
    pub inherit_search: bool,
    /// With `inherit_search`: a child whose parent's run ended with a median weight step
    /// σ·√Cᵢᵢ below `child_sigma0` (else `sigma0`) starts with σ raised to make it that,
    /// its covariance's shape kept. A stalled parent's steps have shrunk to nothing, and
    /// its children would otherwise only polish its optimum. Off: σ is the parent's.
    pub inherit_step_floor: bool,
    /// Evaluation budget of one optimisation run.
    pub max_fevals: u64,
    /// A budget that grows with the structure: a run of n weights gets
    /// max(`max_fevals`, `fevals_per_weight` · n) evaluations; 0: `max_fevals` alone.
    pub fevals_per_weight: u64,
    /// Candidates per iteration; by default 4 + ⌊3 ln n⌋ for n weights.
    pub population: Option<usize>,
    /// Stop when the recent best errors, and the current iteration's, range over less
    /// than this (in units of e; e is of order 10² to 10³ on the servo task).
    pub tol_fun: f64,
    /// Stop when every coordinate's step is below this.
    pub tol_x: f64,
    /// Stop when the condition number of C exceeds this.
    pub max_condition: f64,
}

impl Default for CmaesConfig {
    fn default() -> Self {
        CmaesConfig {
            sigma0: 0.1,
            child_sigma0: None,
            inherit_search: false,
            inherit_step_floor: false,
            max_fevals: 10_000,
            fevals_per_weight: 0,
            population: None,
            tol_fun: 1e-4,
            tol_x: 1e-9,
            max_condition: 1e14,
        }
    }
}

impl CmaesConfig {
    /// The evaluation budget of one run on `weights` weights.
    pub fn budget(&self, weights: usize) -> u64 {
        self.max_fevals
            .max(self.fevals_per_weight.saturating_mul(weights as u64))
    }

    /// σ₀ of a run: a child's (`has_parent`) or a generation-0 structure's.
    pub fn sigma0_for(&self, has_parent: bool) -> f64 {
        match self.child_sigma0 {
            Some(sigma) if has_parent => sigma,
            _ => self.sigma0,
        }
    }

    /// The optimiser's settings for a run on `weights` weights.
    pub fn settings(&self, weights: usize) -> CmaesSettings {
        CmaesSettings {
            population: self.population,
            max_fevals: Some(self.budget(weights)),
            tol_fun: Some(self.tol_fun),
            tol_x: Some(self.tol_x),
            max_condition: Some(self.max_condition),
            ..CmaesSettings::default()
        }
    }
}

/// The original EANT exploitation: a self-adaptive (μ,λ) evolution strategy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, documented::DocumentedFields)]
#[serde(deny_unknown_fields, default)]
pub struct EsConfig {
    /// Initial step size of every weight.
    pub sigma0: f64,
    /// λ = population_factor × the number of weights (the paper: 7 or 14).
    pub population_factor: usize,
    /// Generations per optimisation run (the paper: 15 or 30).
    pub generations: u64,
    /// ε₀, the smallest step size a weight may have.
    pub sigma_floor: f64,
}

impl Default for EsConfig {
    fn default() -> Self {
        EsConfig {
            sigma0: 0.1,
            population_factor: 7,
            generations: 15,
            sigma_floor: 1e-6,
        }
    }
}

impl EsConfig {
    /// The optimiser's settings for one run; every other setting keeps its default.
    pub fn settings(&self) -> EsSettings {
        EsSettings {
            population_factor: self.population_factor,
            generations: self.generations,
            sigma_floor: self.sigma_floor,
            ..EsSettings::default()
        }
    }
}

/// Everything an EANT run depends on; with the seed, it fixes the run bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, documented::DocumentedFields)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The fitness task, by its registered name; absent keys take this task's preset
    /// (`Registry::preset`).
    pub task: String,
    /// Every random stream of the run is derived from this seed (see `seed.rs`).
    pub seed: u64,
    /// Exploration generations to run, counting generation 0 (which optimises the
    /// minimal structure). The paper's Figure 3 shows generations 0–9 for CMA-ES.
    pub generations: u32,
    /// Stop early once the best error is at or below this; absent: never.
    pub target_error: Option<f64>,
    /// Restart the search when it stalls: once this many generations have passed since
    /// the best individual was made, the next generation starts again from the initial
    /// structure (with that generation's random streams) and drops the old population;
    /// 0: never.
    pub restart_after: u32,
    /// Stop after the generation that brings the run's evaluations to this many or more
    /// (the champion of a budget B is then the last generation's at or below B); absent:
    /// `generations` alone.
    pub max_total_fevals: Option<u64>,
    /// The most individuals kept by selection (the paper: up to 20).
    pub max_population: usize,
    /// Probability that each neuron of a parent undergoes a structural mutation (the
    /// paper's 50 %); every child gets at least one.
    pub structural_mutation_rate: f64,
    /// Probability that a new hidden neuron is fed by each input (the paper: ≈ 50 %).
    pub new_neuron_input_fraction: f64,
    /// A new neuron's incoming weights start uniform in ±this (its outgoing weight is 0).
    pub new_neuron_weight_range: f64,
    /// Which structural mutation operators are on.
    pub mutation: MutationOperators,
    /// Independent optimisations of each new structure (the paper: 3, in parallel).
    pub runs_per_individual: usize,
    /// The most results of one structure's runs that selection keeps (the paper: 2).
    pub max_results_per_individual: usize,
    /// `cmaes` (the paper's method) or `es` (the original EANT's).
    pub strategy: Strategy,
    /// The CMA-ES settings, used when `strategy` is `cmaes`.
    pub cmaes: CmaesConfig,
    /// The evolution strategy's settings, used when `strategy` is `es`.
    pub es: EsConfig,
    /// Transfer function of the initial structure's output neurons (the paper's: linear).
    pub output_activation: Activation,
    /// The run's first structure. Absent: EANT's minimal one (every input wired to each
    /// output). H: a fully connected network with one layer of H tanh neurons, every
    /// neuron with a bias (H = 0: every input and a bias wired to each output). With
    /// `generations = 1` the run is CMA-ES on that fixed topology, the baseline EANT's
    /// structure search has to beat at equal evaluations.
    pub initial_hidden: Option<usize>,
    /// Recurrent connections of the `initial_hidden` network's hidden layer (with no
    /// hidden neuron, of its outputs): `none`, `self` (each neuron fed by its own previous
    /// value) or `full` (each fed by the previous values of the whole layer). A fixed
    /// recurrent topology for the baselines of tasks with hidden state.
    pub initial_recurrence: Recurrence,
    /// Start from the smallest network with memory instead: the one output fed by every
    /// input and by its own previous value (the pole tasks; Kassahun's minimal network
    /// for DPNV has such a self-recurrent neuron).
    pub initial_self_loop: bool,
    /// Every optimisation run records its best so far at 1, 2, 3 and 5 × 10ᵏ
    /// evaluations (its weights too), and the run writes them to `trace.jsonl` with
    /// their errors on both pose sets: one run then gives its result at every budget.
    pub trace_runs: bool,
    /// The task's own settings: its section of the file (`[servo]`, `[pole]`, ...), by
    /// section name. Written as top-level tables; only the task's own section is allowed.
    pub sections: BTreeMap<String, toml::Table>,
}

/// The paper's engine settings, naming no task and with no task settings: a base for
/// configs built in code. A config a run reads comes from a [`Registry`], whose tasks
/// fill in their presets (`Registry::config_from_toml`, `Registry::preset`).
///
/// [`Registry`]: crate::registry::Registry
impl Default for RunConfig {
    fn default() -> Self {
        RunConfig::engine_defaults("")
    }
}

impl RunConfig {
    /// The paper's engine settings (section 3.1) for `task`, with no task settings yet:
    /// what a task's preset starts from.
    pub fn engine_defaults(task: &str) -> Self {
        RunConfig {
            task: task.to_string(),
            seed: 1,
            generations: 10,
            target_error: None,
            restart_after: 0,
            max_total_fevals: None,
            max_population: 20,
            structural_mutation_rate: 0.5,
            new_neuron_input_fraction: 0.5,
            new_neuron_weight_range: 1.0,
            mutation: MutationOperators::default(),
            runs_per_individual: 3,
            max_results_per_individual: 2,
            strategy: Strategy::Cmaes,
            cmaes: CmaesConfig::default(),
            es: EsConfig::default(),
            output_activation: Activation::Linear,
            initial_hidden: None,
            initial_recurrence: Recurrence::FeedForward,
            initial_self_loop: false,
            trace_runs: false,
            sections: BTreeMap::new(),
        }
    }
}

/// The most hidden neurons `initial_hidden` takes: far beyond any useful controller, and a
/// bound on what a mistyped value can allocate.
pub const MAX_INITIAL_HIDDEN: usize = 4096;

fn out_of_range(key: &'static str, value: impl ToString, allowed: &'static str) -> ConfigError {
    ConfigError::OutOfRange {
        key,
        value: value.to_string(),
        allowed,
    }
}

fn check_positive(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(key, value, "(0, ∞)"))
    }
}

fn check_at_least(
    key: &'static str,
    value: u64,
    min: u64,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if value >= min {
        Ok(())
    } else {
        Err(out_of_range(key, value, allowed))
    }
}

/// Writes `top`'s keys over `base`'s, table by table.
pub fn overlay(base: &mut toml::Table, top: toml::Table) {
    for (key, value) in top {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(below)), toml::Value::Table(above)) => overlay(below, above),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

impl RunConfig {
    /// The config of a whole TOML table, whose tables named in `sections` are tasks'
    /// settings; any other key must be an engine key.
    pub fn from_table(
        mut table: toml::Table,
        sections: &BTreeSet<&str>,
    ) -> Result<Self, ConfigError> {
        if table.contains_key("sections") {
            return Err(ConfigError::Parse("unknown field `sections`".into()));
        }
        let mut found = toml::Table::new();
        for name in sections {
            if let Some(value) = table.remove(*name) {
                found.insert((*name).to_string(), value);
            }
        }
        table.insert("sections".into(), toml::Value::Table(found));
        table
            .try_into()
            .map_err(|err: toml::de::Error| ConfigError::Parse(err.to_string()))
    }

    /// Every key as a TOML table, the task's section a table of its own.
    pub fn to_table(&self) -> toml::Table {
        let mut table = toml::Table::try_from(self).expect("a RunConfig always serialises");
        table.remove("sections");
        for (name, section) in &self.sections {
            table.insert(name.clone(), toml::Value::Table(section.clone()));
        }
        table
    }

    /// The keys (dotted, e.g. `cmaes.max_fevals`) whose values differ between two
    /// configurations, each with both values; empty when they are the same.
    pub fn differences(&self, other: &RunConfig) -> Vec<(String, String, String)> {
        fn walk(
            prefix: &str,
            a: &serde_json::Value,
            b: &serde_json::Value,
            out: &mut Vec<(String, String, String)>,
        ) {
            use serde_json::Value::Object;
            match (a, b) {
                (Object(a), Object(b)) => {
                    let keys: std::collections::BTreeSet<&String> =
                        a.keys().chain(b.keys()).collect();
                    let null = serde_json::Value::Null;
                    for key in keys {
                        let path = if prefix.is_empty() {
                            key.clone()
                        } else {
                            format!("{prefix}.{key}")
                        };
                        walk(
                            &path,
                            a.get(key).unwrap_or(&null),
                            b.get(key).unwrap_or(&null),
                            out,
                        );
                    }
                }
                _ if a != b => out.push((prefix.to_string(), a.to_string(), b.to_string())),
                _ => {}
            }
        }
        let as_value = |c: &RunConfig| {
            serde_json::to_value(c.to_table()).expect("a RunConfig always serialises")
        };
        let mut out = Vec::new();
        walk("", &as_value(self), &as_value(other), &mut out);
        out
    }

    /// The effective settings as TOML, every key written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.to_table()).expect("a RunConfig always serialises")
    }

    /// Checks the engine keys; `Registry::check` checks the task's too.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_at_least("generations", self.generations.into(), 1, "[1, ∞)")?;
        if let Some(hidden) = self.initial_hidden
            && hidden > MAX_INITIAL_HIDDEN
        {
            return Err(out_of_range("initial_hidden", hidden, "[0, 4096]"));
        }
        if self.initial_self_loop && self.initial_hidden.is_some() {
            return Err(ConfigError::Unsupported {
                key: "initial_self_loop",
                reason: "a run starts from one structure: initial_hidden or the self-loop, not both",
            });
        }
        if !self.initial_recurrence.is_feed_forward() && self.initial_hidden.is_none() {
            return Err(ConfigError::Unsupported {
                key: "initial_recurrence",
                reason: "it wires the initial_hidden network; set initial_hidden too",
            });
        }
        if self.max_total_fevals == Some(0) {
            return Err(out_of_range("max_total_fevals", 0, "[1, ∞)"));
        }
        if let Some(target) = self.target_error
            && !(target.is_finite() && target >= 0.0)
        {
            return Err(out_of_range("target_error", target, "[0, ∞)"));
        }
        check_at_least("max_population", self.max_population as u64, 1, "[1, ∞)")?;
        let rate = self.structural_mutation_rate;
        if !(0.0..=1.0).contains(&rate) {
            return Err(out_of_range("structural_mutation_rate", rate, "[0, 1]"));
        }
        let fraction = self.new_neuron_input_fraction;
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(out_of_range(
                "new_neuron_input_fraction",
                fraction,
                "(0, 1]",
            ));
        }
        let range = self.new_neuron_weight_range;
        if !(range.is_finite() && range >= 0.0) {
            return Err(out_of_range("new_neuron_weight_range", range, "[0, ∞)"));
        }
        let ops = &self.mutation;
        if ops.crossover {
            return Err(ConfigError::Unsupported {
                key: "mutation.crossover",
                reason: "crossover is not implemented; set it to false",
            });
        }
        if !(ops.keep_structure
            || ops.add_subnetwork
            || ops.add_forward_jumper
            || ops.add_recurrent_jumper
            || ops.remove_connection
            || ops.add_bias)
        {
            return Err(ConfigError::Unsupported {
                key: "mutation",
                reason: "at least one structural mutation operator must be on",
            });
        }
        check_at_least(
            "runs_per_individual",
            self.runs_per_individual as u64,
            1,
            "[1, ∞)",
        )?;
        check_at_least(
            "max_results_per_individual",
            self.max_results_per_individual as u64,
            1,
            "[1, ∞)",
        )?;
        let c = &self.cmaes;
        check_positive("cmaes.sigma0", c.sigma0)?;
        if let Some(sigma) = c.child_sigma0 {
            check_positive("cmaes.child_sigma0", sigma)?;
        }
        if c.inherit_search && self.strategy != Strategy::Cmaes {
            return Err(ConfigError::Unsupported {
                key: "cmaes.inherit_search",
                reason: "only CMA-ES has a search distribution to inherit; set strategy = \"cmaes\"",
            });
        }
        if c.inherit_step_floor && !c.inherit_search {
            return Err(ConfigError::Unsupported {
                key: "cmaes.inherit_step_floor",
                reason: "it raises an inherited step size; set cmaes.inherit_search = true",
            });
        }
        check_at_least("cmaes.max_fevals", c.max_fevals, 1, "[1, ∞)")?;
        if let Some(lambda) = c.population {
            check_at_least("cmaes.population", lambda as u64, 2, "[2, ∞)")?;
        }
        check_positive("cmaes.tol_fun", c.tol_fun)?;
        check_positive("cmaes.tol_x", c.tol_x)?;
        if !(c.max_condition.is_finite() && c.max_condition > 1.0) {
            return Err(out_of_range(
                "cmaes.max_condition",
                c.max_condition,
                "(1, ∞)",
            ));
        }
        let e = &self.es;
        check_positive("es.sigma0", e.sigma0)?;
        check_at_least(
            "es.population_factor",
            e.population_factor as u64,
            1,
            "[1, ∞)",
        )?;
        check_at_least("es.generations", e.generations, 1, "[1, ∞)")?;
        check_positive("es.sigma_floor", e.sigma_floor)?;
        Ok(())
    }

    /// The structural mutation settings these keys describe.
    pub fn mutation_settings(&self) -> MutationSettings {
        MutationSettings {
            add_subnetwork: self.mutation.add_subnetwork,
            add_forward_jumper: self.mutation.add_forward_jumper,
            add_recurrent_jumper: self.mutation.add_recurrent_jumper,
            remove_connection: self.mutation.remove_connection,
            add_bias: self.mutation.add_bias,
            new_neuron_input_fraction: self.new_neuron_input_fraction,
            new_neuron_weight_range: self.new_neuron_weight_range,
            new_neuron_activation: Activation::Tanh,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_grows_with_the_weights_and_children_get_their_own_sigma() {
        let paper = CmaesConfig::default();
        assert_eq!((paper.budget(30), paper.budget(180)), (10_000, 10_000));
        assert_eq!(
            (paper.sigma0_for(false), paper.sigma0_for(true)),
            (0.1, 0.1)
        );
        let scaled = CmaesConfig {
            fevals_per_weight: 300,
            child_sigma0: Some(0.01),
            ..paper
        };
        // 300 · 30 = 9,000 is under the floor of 10,000; 300 · 80 = 24,000 is not.
        assert_eq!((scaled.budget(30), scaled.budget(80)), (10_000, 24_000));
        assert_eq!(scaled.settings(80).max_fevals, Some(24_000));
        assert_eq!(
            (scaled.sigma0_for(false), scaled.sigma0_for(true)),
            (0.1, 0.01)
        );
    }
}
