//! `eant-master table`: the results table of EXPERIMENTS.md from run directories, one
//! Markdown row per run and generation. For servo3 runs every row gives the champion's
//! error on both pose sets, whichever the run was fitted to, so that train- and
//! test-fitted runs sit in one table: e on the paper's 937 poses, e on the 2000 training
//! poses, the RMS marker error on the 937, the error per pose on the fitted and the
//! held-out set and their gap. Pole runs (sp, dpv, dpnv, in any mix) have a table of
//! their own ([`POLE_HEADER`]): the task and its switches, the seed, the generations and
//! evaluations, whether and when the run solved (with the spec's count from
//! `summary.json`), the champion's steps (dpnv: its Gruau fitness), and DPNV's success
//! tests and generalisation. A table of servo3 and pole runs together is refused.

use std::path::{Path, PathBuf};

use crate::outputs::rundir::{RunLog, RunTask, SUPPORTED_TASKS};
use anyhow::{Context, Result, bail};
use eant_common::pole::{PoleKind, PoleSettings};
use eant_common::registry::Registry;
use eant_common::servo::PoseSet;

/// One generation of one run, as its generations.jsonl line says, or a run's champion
/// at an evaluation budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The run directory's name.
    pub run: String,
    /// The generation of the log line the row comes from.
    pub generation: u32,
    /// The budget this row is the champion of (`--budget`); absent: a generation's row.
    pub budget: Option<u64>,
    /// Whether `generation` names the row (a traced run's point within its one
    /// optimisation has none of its own).
    pub from_trace: bool,
    /// The run's task: servo3, or servo6 (whose `test` and `train` sets are read as
    /// the 937 and the 2000).
    pub task: RunTask,
    /// The pose set the run was fitted to.
    pub fitted: PoseSet,
    /// The run's scoring margin while fitting, mm (0: the paper's e).
    pub margin: f64,
    /// The champion's e on the 937 test poses and on the 2000 training poses.
    pub test_error: f64,
    /// The champion's e on the 2000 training poses.
    pub train_error: f64,
    /// The champion's neuron count.
    pub neurons: u64,
    /// The champion's weight count.
    pub weights: u64,
    /// Evaluations spent, as the log line (or the trace point) records them.
    pub fevals: u64,
    /// Absent for a trace point (a trace records no times).
    pub wall_seconds: Option<f64>,
}

const TEST_POSES: f64 = 937.0;
const TRAIN_POSES: f64 = 2000.0;

impl Row {
    /// Held-out error per pose over fitted error per pose, minus 1.
    pub fn gap(&self) -> f64 {
        let (test, train) = (self.test_error / TEST_POSES, self.train_error / TRAIN_POSES);
        match self.fitted {
            PoseSet::Paper937 => train / test - 1.0,
            PoseSet::Extra2000 => test / train - 1.0,
        }
    }

    fn markdown(&self) -> String {
        let per_pose = |e: f64, n: f64| format!("{:.3}", e / n);
        let (fit, held) = match self.fitted {
            PoseSet::Paper937 => (
                per_pose(self.test_error, TEST_POSES),
                per_pose(self.train_error, TRAIN_POSES),
            ),
            PoseSet::Extra2000 => (
                per_pose(self.train_error, TRAIN_POSES),
                per_pose(self.test_error, TEST_POSES),
            ),
        };
        let set = self.task.pose_set_name(self.fitted);
        let fitted = match self.margin {
            0.0 => set.to_string(),
            m => format!("{set}, margin {m} mm"),
        };
        let at = match (self.budget, self.from_trace) {
            (None, _) => format!("generation {}", self.generation),
            (Some(b), true) => format!("budget {}", thousands(b)),
            (Some(b), false) => format!("budget {}, generation {}", thousands(b), self.generation),
        };
        let wall = self
            .wall_seconds
            .map_or_else(|| "–".to_string(), |w| format!("{w:.0} s"));
        format!(
            "| {}, {at} | {fitted} | {:.2} | {:.2} | {:.3} | {fit} / {held} | {:+.0} % | {} / {} | {} | {wall} |",
            self.run,
            self.test_error,
            self.train_error,
            (self.test_error / (4.0 * TEST_POSES)).sqrt(),
            // Rounded first, and + 0.0 turns a −0 into 0: no "−0 %".
            (100.0 * self.gap()).round() + 0.0,
            self.neurons,
            self.weights,
            thousands(self.fevals),
        )
    }
}

/// The table's Markdown header row and its alignment row.
pub const HEADER: &str = "| run | fitted on | e (937) | e (2000) | RMS mm (937) | per pose (fitted / held-out) | gap | neurons / weights | evaluations | wall |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|";

fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The rows of a servo3 `run` at `budgets` (each run's champion within that many
/// evaluations), at `generations` (each must be in its log), or at its last one.
pub fn read_rows(run: &RunLog, generations: &[u32], budgets: &[u64]) -> Result<Vec<Row>> {
    let dir = run.log_path.parent().unwrap_or(&run.log_path);
    let mut rows = Vec::new();
    for (n, value) in &run.lines {
        let at = || run.at(*n);
        let number = |key: &str| {
            value[key]
                .as_f64()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .with_context(|| format!("{}: no finite, non-negative {key}", at()))
        };
        let count = |key: &str| {
            value[key]
                .as_u64()
                .with_context(|| format!("{}: no count {key}", at()))
        };
        let (test_key, train_key) = run.error_keys(value);
        rows.push(Row {
            run: run.name.clone(),
            generation: u32::try_from(count("generation")?).with_context(at)?,
            budget: None,
            from_trace: false,
            task: run.task,
            fitted: run.servo.fitness_set,
            margin: run.servo.fitness_margin,
            test_error: number(test_key)?,
            train_error: number(train_key)?,
            neurons: count("best_neurons")?,
            weights: count("best_weights")?,
            fevals: count("fevals")?,
            wall_seconds: Some(number("wall_seconds")?),
        });
    }
    if !budgets.is_empty() {
        let points = match run.trace()? {
            Some(trace) => {
                // Every point has the structure of the run's one generation.
                let shape = rows.first().cloned().with_context(|| {
                    format!("{} has no finished generation", run.log_path.display())
                })?;
                trace
                    .iter()
                    .map(|p| Row {
                        from_trace: true,
                        test_error: p.test_error,
                        train_error: p.train_error,
                        fevals: p.fevals,
                        wall_seconds: None,
                        ..shape.clone()
                    })
                    .collect()
            }
            None => Vec::new(),
        };
        return budgets
            .iter()
            .map(|&budget| {
                // A trace point of budget B is what the run gives with max_fevals = B:
                // B evaluations after its start.
                let found = if points.is_empty() {
                    rows.iter().rev().find(|r| r.fevals <= budget)
                } else {
                    points
                        .iter()
                        .rev()
                        .find(|r| r.fevals <= budget.saturating_add(1))
                };
                found
                    .map(|r| Row {
                        budget: Some(budget),
                        ..r.clone()
                    })
                    .with_context(|| {
                        format!(
                            "{} has no champion within {budget} evaluations",
                            dir.display()
                        )
                    })
            })
            .collect();
    }
    at_generations(rows, generations, |r| r.generation, &run.log_path)
}

/// One generation of one pole run, as its generations.jsonl line says, or the run at an
/// evaluation budget.
#[derive(Clone, Debug, PartialEq)]
pub struct PoleRow {
    /// The run directory's name.
    pub run: String,
    /// The benchmark.
    pub kind: PoleKind,
    /// Its switches (cart friction, bias input).
    pub settings: PoleSettings,
    /// The run's seed.
    pub seed: u64,
    /// The generation of the log line the row comes from.
    pub generation: u32,
    /// The budget this row is the run at (`--budget`); absent: a generation's row.
    pub budget: Option<u64>,
    /// Evaluations spent to the end of this generation.
    pub fevals: u64,
    /// The first generation up to this one that solved the task.
    pub solved_in: Option<u32>,
    /// The spec's evaluations to the solution, from `summary.json` (a finished run).
    pub solution_evaluations: Option<u64>,
    /// The champion's balancing steps.
    pub steps: u64,
    /// The champion's fitness (dpnv: Gruau's).
    pub fitness: f64,
    /// DPNV: the champion's generalisation starts passed, of 625, when it was tested.
    pub generalization: Option<u64>,
    /// Long tests run to the end of this generation.
    pub long_tests: u64,
    /// Generalisation tests run to the end of this generation.
    pub generalization_tests: u64,
}

/// The pole table's Markdown header row and its alignment row.
pub const POLE_HEADER: &str = "| run | task | seed | generations | evaluations | solved | champion | success tests (long / generalisation) | generalisation |\n|---|---|---:|---:|---:|---|---:|---:|---:|";

impl PoleRow {
    fn markdown(&self) -> String {
        let at = match self.budget {
            None => format!("generation {}", self.generation),
            Some(b) => format!("budget {}, generation {}", thousands(b), self.generation),
        };
        let switches: Vec<&str> = [
            (self.settings.cart_friction, "cart friction"),
            (self.settings.bias_input, "bias input"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect();
        let task = match switches.is_empty() {
            true => self.kind.name().to_string(),
            false => format!("{} ({})", self.kind.name(), switches.join(", ")),
        };
        let solved = match (self.solved_in, self.solution_evaluations) {
            (None, _) => "no".to_string(),
            (Some(g), None) => format!("generation {g}"),
            (Some(g), Some(e)) => format!("generation {g}, after {} evaluations", thousands(e)),
        };
        let dpnv = self.kind == PoleKind::Dpnv;
        let champion = match dpnv {
            true => format!(
                "Gruau fitness {:.4}, {} steps",
                self.fitness,
                thousands(self.steps)
            ),
            false => format!("{} steps", thousands(self.steps)),
        };
        let tests = match dpnv {
            true => format!("{} / {}", self.long_tests, self.generalization_tests),
            false => "–".into(),
        };
        let generalization = self
            .generalization
            .map_or_else(|| "–".to_string(), |g| format!("{g} / 625"));
        format!(
            "| {}, {at} | {task} | {} | {} | {} | {solved} | {champion} | {tests} | {generalization} |",
            self.run,
            self.seed,
            self.generation + 1,
            thousands(self.fevals),
        )
    }
}

/// The spec's evaluations to the solution, from a finished pole run's `summary.json`.
fn solution_evaluations(run: &RunLog) -> Result<Option<u64>> {
    let path = run.log_path.with_file_name("summary.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let summary: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    Ok(summary["evaluations"].as_u64())
}

/// The rows of a pole `run` at `budgets` (the last generation within each), at
/// `generations` (each must be in its log), or at its last one.
pub fn pole_rows(run: &RunLog, generations: &[u32], budgets: &[u64]) -> Result<Vec<PoleRow>> {
    let RunTask::Pole(kind, settings) = run.task else {
        bail!("{} is not a pole run", run.name);
    };
    let solution = solution_evaluations(run)?;
    let mut rows: Vec<PoleRow> = Vec::new();
    for (n, value) in &run.lines {
        let at = || run.at(*n);
        let count = |key: &str| {
            value[key]
                .as_u64()
                .with_context(|| format!("{}: no count {key}", at()))
        };
        let fitness = value["champion_fitness"]
            .as_f64()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .with_context(|| format!("{}: no finite, non-negative champion_fitness", at()))?;
        let generation = u32::try_from(count("generation")?).with_context(at)?;
        let tests = |key: &str| value["tests"][key].as_u64().unwrap_or(0);
        let before = rows.last();
        let solved_in = before
            .and_then(|r| r.solved_in)
            .or_else(|| (value["solved"].as_bool() == Some(true)).then_some(generation));
        rows.push(PoleRow {
            run: run.name.clone(),
            kind,
            settings,
            seed: run.config.seed,
            generation,
            budget: None,
            fevals: count("fevals")?,
            solved_in,
            solution_evaluations: solved_in.and(solution),
            steps: count("champion_steps")?,
            fitness,
            generalization: value["champion_generalization"].as_u64(),
            long_tests: before.map_or(0, |r| r.long_tests) + tests("long"),
            generalization_tests: before.map_or(0, |r| r.generalization_tests)
                + tests("generalization"),
        });
    }
    if !budgets.is_empty() {
        return budgets
            .iter()
            .map(|&budget| {
                rows.iter()
                    .rev()
                    .find(|r| r.fevals <= budget)
                    .map(|r| PoleRow {
                        budget: Some(budget),
                        ..r.clone()
                    })
                    .with_context(|| {
                        format!(
                            "{} has no generation within {budget} evaluations",
                            run.log_path.display()
                        )
                    })
            })
            .collect();
    }
    at_generations(rows, generations, |r| r.generation, &run.log_path)
}

/// Prints the header and every run's rows: a servo3 table, or a pole one.
pub fn table(
    registry: &Registry,
    runs: &[PathBuf],
    generations: &[u32],
    budgets: &[u64],
) -> Result<()> {
    if !generations.is_empty() && !budgets.is_empty() {
        bail!("rows are at generations (--at) or at budgets (--budget), not both");
    }
    let logs = runs
        .iter()
        .map(|dir| RunLog::read(registry, dir))
        .collect::<Result<Vec<_>>>()?;
    if let Some(other) = logs.iter().find(|r| r.task == RunTask::Other) {
        bail!(
            "{}: a run of task {:?}: table reads runs of {SUPPORTED_TASKS}",
            other.name,
            other.config.task
        );
    }
    let first = logs.first().context("no run directory to tabulate")?;
    let is_pole = |run: &RunLog| matches!(run.task, RunTask::Pole(..));
    // Pole runs of any benchmark share a table; a servo table holds one servo task.
    let kind = |run: &RunLog| if is_pole(run) { None } else { Some(run.task) };
    if let Some(other) = logs.iter().find(|r| kind(r) != kind(first)) {
        bail!(
            "{} is a {} run and {} a {} run: a table holds servo3 runs, servo6 runs or pole \
             runs (sp, dpv and dpnv), one kind (table reads runs of {SUPPORTED_TASKS})",
            first.name,
            first.config.task,
            other.name,
            other.config.task
        );
    }
    let mut text = match is_pole(first) {
        true => POLE_HEADER.to_string(),
        false => HEADER.to_string(),
    };
    for run in &logs {
        let rows = match is_pole(run) {
            true => pole_rows(run, generations, budgets)?
                .iter()
                .map(PoleRow::markdown)
                .collect(),
            false => read_rows(run, generations, budgets)?
                .iter()
                .map(Row::markdown)
                .collect::<Vec<_>>(),
        };
        for row in rows {
            text.push('\n');
            text.push_str(&row);
        }
    }
    println!("{text}");
    Ok(())
}

/// The rows of the `--at` generations, or the last one without any; an error names a
/// generation the log lacks.
fn at_generations<R: Clone>(
    mut rows: Vec<R>,
    generations: &[u32],
    generation_of: impl Fn(&R) -> u32,
    log: &Path,
) -> Result<Vec<R>> {
    if generations.is_empty() {
        return match rows.pop() {
            Some(last) => Ok(vec![last]),
            None => bail!("{} has no finished generation", log.display()),
        };
    }
    generations
        .iter()
        .map(|&g| {
            rows.iter()
                .find(|r| generation_of(r) == g)
                .cloned()
                .with_context(|| format!("{} has no generation {g}", log.display()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gap_compares_errors_per_pose_in_the_fitted_direction() {
        let row = Row {
            run: "r".into(),
            generation: 9,
            budget: None,
            from_trace: false,
            task: RunTask::Servo,
            fitted: PoseSet::Paper937,
            margin: 0.0,
            test_error: 191.31,
            train_error: 563.94,
            neurons: 11,
            weights: 80,
            fevals: 4_378_212,
            wall_seconds: Some(504.6),
        };
        // 563.94 / 2000 against 191.31 / 937: the published 38 %.
        assert!((row.gap() - 0.381).abs() < 1e-3, "{}", row.gap());
        let swapped = Row {
            fitted: PoseSet::Extra2000,
            ..row.clone()
        };
        assert!((swapped.gap() - (1.0 / 1.381 - 1.0)).abs() < 1e-3);
        assert_eq!(
            row.markdown(),
            "| r, generation 9 | paper937 | 191.31 | 563.94 | 0.226 | 0.204 / 0.282 | +38 % | 11 / 80 | 4,378,212 | 505 s |"
        );
        let margined = Row {
            fitted: PoseSet::Extra2000,
            margin: 0.03,
            ..row.clone()
        };
        assert!(
            margined
                .markdown()
                .contains("| extra2000, margin 0.03 mm | 191.31 | 563.94 |"),
            "{}",
            margined.markdown()
        );
        let even = Row {
            test_error: 93.7,
            train_error: 199.9,
            ..row.clone()
        };
        assert!(even.markdown().contains("| +0 % |"), "{}", even.markdown());
        let at_a_budget = Row {
            budget: Some(1_000_000),
            ..row.clone()
        };
        assert!(
            at_a_budget
                .markdown()
                .starts_with("| r, budget 1,000,000, generation 9 |")
        );
        let traced = Row {
            from_trace: true,
            wall_seconds: None,
            ..at_a_budget
        };
        let text = traced.markdown();
        assert!(
            text.starts_with("| r, budget 1,000,000 |") && text.ends_with("| – |"),
            "{text}"
        );
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1_000), "1,000");
    }

    #[test]
    fn a_pole_row_names_its_switches_and_its_measure() {
        let row = PoleRow {
            run: "p".into(),
            kind: PoleKind::Dpnv,
            settings: PoleSettings {
                cart_friction: true,
                ..PoleSettings::default()
            },
            seed: 7,
            generation: 4,
            budget: None,
            fevals: 12_345,
            solved_in: Some(3),
            solution_evaluations: None,
            steps: 1_000,
            fitness: 0.109_48,
            generalization: Some(351),
            long_tests: 4,
            generalization_tests: 2,
        };
        assert_eq!(
            row.markdown(),
            "| p, generation 4 | dpnv (cart friction) | 7 | 5 | 12,345 | generation 3 | Gruau fitness 0.1095, 1,000 steps | 4 / 2 | 351 / 625 |"
        );
        let dpv = PoleRow {
            kind: PoleKind::Dpv,
            settings: PoleSettings::default(),
            budget: Some(20_000),
            solved_in: None,
            steps: 207,
            generalization: None,
            ..row
        };
        assert_eq!(
            dpv.markdown(),
            "| p, budget 20,000, generation 4 | dpv | 7 | 5 | 12,345 | no | 207 steps | – | – |"
        );
    }
}
