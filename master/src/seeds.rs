//! `eant-master seeds`: one configuration for many seeds, in process, and the figures
//! a comparison with the published tables needs (docs/pole.md, section 9): success rate,
//! median, mean and range of the evaluation counts, generalisation scores, network sizes.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use eant_common::config::RunConfig;
use eant_common::driver::{ReportError, Reporter, continue_in_process};
use eant_common::explore::{Exploration, GenerationReport};
use eant_common::pole::outcome::Outcome;
use eant_common::pole::{PoleKind, PoleSettings, PoleTask};
use eant_common::registry::Registry;
use eant_common::select::Individual;
use eant_common::task::initial_genome;
use serde::Serialize;

pub struct SeedsArgs {
    pub registry: Registry,
    pub config: Option<PathBuf>,
    pub task: Option<String>,
    pub first: u64,
    pub count: u64,
    pub threads: usize,
    pub jsonl: Option<PathBuf>,
    /// Where each solved run's solution genome goes, as `<seed>.json`.
    pub solutions: Option<PathBuf>,
    pub json: bool,
}

/// Median, mean and range of some counts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Spread {
    pub median: f64,
    pub mean: f64,
    pub min: u64,
    pub max: u64,
}

impl Spread {
    pub fn of(values: &[u64]) -> Option<Self> {
        let mut v = values.to_vec();
        v.sort_unstable();
        let n = v.len();
        if n == 0 {
            return None;
        }
        let median = if n % 2 == 1 {
            v[n / 2] as f64
        } else {
            (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
        };
        Some(Spread {
            median,
            mean: v.iter().sum::<u64>() as f64 / n as f64,
            min: v[0],
            max: v[n - 1],
        })
    }
}

impl std::fmt::Display for Spread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "median {}, mean {:.1}, range {}–{}",
            self.median, self.mean, self.min, self.max
        )
    }
}

/// What many seeds of one configuration did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedsSummary {
    pub task: &'static str,
    pub cart_friction: bool,
    pub bias_input: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success_test: Option<&'static str>,
    pub runs: usize,
    pub solved: usize,
    /// Over the solved runs, as the published means are.
    pub evaluations: Option<Spread>,
    pub evaluations_neat_style: Option<Spread>,
    pub evaluations_total: Option<Spread>,
    pub evaluations_to_generation_end: Option<Spread>,
    pub generalization: Option<Spread>,
    pub hidden_neurons: Option<Spread>,
    pub weights: Option<Spread>,
    pub recurrent_jumpers: Option<Spread>,
    pub solved_in_generation: Option<Spread>,
    pub long_tests: u64,
    pub generalization_tests: u64,
    pub test_steps: u64,
}

impl SeedsSummary {
    pub fn of(outcomes: &[Outcome]) -> Self {
        let solved: Vec<&Outcome> = outcomes.iter().filter(|o| o.solved).collect();
        let spread = |f: &dyn Fn(&Outcome) -> Option<u64>| {
            Spread::of(&solved.iter().filter_map(|o| f(o)).collect::<Vec<_>>())
        };
        let first = outcomes.first();
        SeedsSummary {
            task: first.map_or("", |o| o.task),
            cart_friction: first.is_some_and(|o| o.cart_friction),
            bias_input: first.is_some_and(|o| o.bias_input),
            success_test: first.and_then(|o| o.success_test),
            runs: outcomes.len(),
            solved: solved.len(),
            evaluations: spread(&|o| o.evaluations),
            evaluations_neat_style: spread(&|o| o.evaluations_neat_style),
            evaluations_total: spread(&|o| Some(o.evaluations_total)),
            evaluations_to_generation_end: spread(&|o| o.evaluations_to_generation_end),
            generalization: spread(&|o| o.generalization.map(u64::from)),
            hidden_neurons: spread(&|o| Some(o.network.hidden as u64)),
            weights: spread(&|o| Some(o.network.weights as u64)),
            recurrent_jumpers: spread(&|o| Some(o.network.recurrent_jumpers as u64)),
            solved_in_generation: spread(&|o| o.solved_in_generation.map(u64::from)),
            long_tests: outcomes.iter().map(|o| o.long_tests).sum(),
            generalization_tests: outcomes.iter().map(|o| o.generalization_tests).sum(),
            test_steps: outcomes.iter().map(|o| o.test_steps).sum(),
        }
    }

    pub fn text(&self) -> String {
        let mut lines = vec![format!(
            "{}: solved {} of {} runs ({:.0} %); cart friction {}, bias input {}{}",
            self.task,
            self.solved,
            self.runs,
            100.0 * self.solved as f64 / self.runs.max(1) as f64,
            if self.cart_friction { "on" } else { "off" },
            if self.bias_input { "on" } else { "off" },
            match self.success_test {
                Some("generation") => "; success test once per generation (the spec's protocol)",
                Some(_) => "; success test every iteration (a variant, not the spec's protocol)",
                None => "",
            },
        )];
        let mut row = |name: &str, spread: &Option<Spread>| {
            if let Some(s) = spread {
                lines.push(format!("  {name:<26} {s}"));
            }
        };
        row("evaluations", &self.evaluations);
        row("evaluations (NEAT-style)", &self.evaluations_neat_style);
        row(
            "to the generation's end",
            &self.evaluations_to_generation_end,
        );
        row("generalisation (of 625)", &self.generalization);
        row("solved in generation", &self.solved_in_generation);
        row("hidden neurons", &self.hidden_neurons);
        row("weights", &self.weights);
        row("recurrent jumpers", &self.recurrent_jumpers);
        lines.push(format!(
            "  success tests              {} long, {} generalisation, {} control steps (not counted)",
            self.long_tests, self.generalization_tests, self.test_steps
        ));
        lines.join("\n")
    }
}

/// Records nothing: a seed's outcome is its summary.
struct Quiet;

impl Reporter for Quiet {
    fn start(&mut self, _config: &RunConfig) -> Result<(), ReportError> {
        Ok(())
    }

    fn generation(
        &mut self,
        _report: &GenerationReport,
        _wall_seconds: f64,
        _champion: &Individual,
    ) -> Result<(), ReportError> {
        Ok(())
    }
}

/// The configuration of every seed: the file (or the task's preset), the task override.
fn base_config(args: &SeedsArgs) -> Result<RunConfig> {
    Ok(match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            args.registry
                .config_from_toml(&text, args.task.as_deref())
                .with_context(|| format!("{}", path.display()))?
        }
        None => args.registry.config_from_toml("", args.task.as_deref())?,
    })
}

/// Runs every seed and prints each one's line, then the summary.
pub fn seeds(args: &SeedsArgs) -> Result<SeedsSummary> {
    let base = base_config(args)?;
    // The counts summarised are the pole benchmarks' (docs/pole.md, section 9).
    let (Some(kind), Some(settings)) = (PoleKind::from_name(&base.task), PoleSettings::of(&base))
    else {
        bail!(
            "seeds summarises the pole benchmarks' evaluations to a solution; task {} has none \
             (use run)",
            base.task
        );
    };
    let pole = PoleTask::new(kind, settings);
    let mut jsonl = match &args.jsonl {
        Some(path) => Some(
            std::fs::File::create(path)
                .with_context(|| format!("cannot create {}", path.display()))?,
        ),
        None => None,
    };
    if let Some(dir) = &args.solutions {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let mut outcomes = Vec::new();
    for seed in args.first..args.first + args.count {
        let config = RunConfig {
            seed,
            ..base.clone()
        };
        let task = args.registry.build(&config)?;
        let initial = initial_genome(task.as_ref(), &config)?;
        let started = std::time::Instant::now();
        let exploration = Exploration::new(config.clone(), initial)?;
        let summary = continue_in_process(task.as_ref(), exploration, args.threads, &mut Quiet)
            .with_context(|| format!("seed {seed}"))?;
        let outcome = Outcome::of(&pole, &config, &summary);
        if let (Some(dir), Some(solution)) = (&args.solutions, &summary.solution) {
            let path = dir.join(format!("{seed}.json"));
            std::fs::write(&path, solution.genome.to_json())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        tracing::info!(
            seed,
            solved = outcome.solved,
            evaluations = outcome.evaluations,
            generalization = outcome.generalization,
            seconds = started.elapsed().as_secs_f64(),
            "seed finished"
        );
        if !args.json {
            println!("{}", outcome.line());
        }
        if let (Some(file), Some(path)) = (jsonl.as_mut(), &args.jsonl) {
            let line = serde_json::to_string(&outcome).expect("an outcome serialises");
            writeln!(file, "{line}").with_context(|| format!("cannot write {}", path.display()))?;
        }
        outcomes.push(outcome);
    }
    let summary = SeedsSummary::of(&outcomes);
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("a summary serialises")
        );
    } else {
        println!("{}", summary.text());
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_are_median_mean_and_range() {
        let s = Spread::of(&[5, 1, 9, 3]).unwrap();
        assert_eq!((s.median, s.mean, s.min, s.max), (4.0, 4.5, 1, 9));
        assert_eq!(Spread::of(&[7]).unwrap().median, 7.0);
        assert!(Spread::of(&[]).is_none());
    }
}
