//! Runs that count environment steps: a Gymnasium task's runs made by
//! `experiments/novel/run.py`, which counts every env step of every evaluation and of
//! every success test. Beside `generations.jsonl` such a run has
//!
//! - `env_trace.jsonl`: the best network so far at checkpoints of env steps (1, 2, 3 and
//!   5 × 10ᵏ), one line each (`checkpoint`, `env_steps`, `heldout_return`, ...), and a last
//!   line for the run's end (`checkpoint` null): `plot --x env-steps` draws it;
//! - `env_run.json`: the run's sums (env steps, evaluations, wall time, the held-out
//!   return of its result, the env steps at which the best so far first held the task's
//!   bar): `table` lists them, one row per run.

use anyhow::{Context, Result, bail};
use eant_common::genome::Recurrence;
use eant_common::tools::{Measure, RunRecord};
use serde::Deserialize;

/// The best so far at checkpoints of env steps.
pub const TRACE_FILE: &str = "env_trace.jsonl";
/// The run's sums.
pub const RUN_FILE: &str = "env_run.json";

/// What a curve against env steps draws.
pub fn measure() -> Measure {
    Measure {
        key: "heldout_return".into(),
        what: "held-out return of the best network so far".into(),
        axis: "average held-out return".into(),
        runs: "runs with an env_trace.jsonl".into(),
        lower_is_better: false,
    }
}

#[derive(Deserialize)]
struct TracePoint {
    checkpoint: Option<u64>,
    env_steps: u64,
    heldout_return: f64,
}

/// The run's (env steps, held-out return) points, in env-step order.
pub fn curve(run: &RunRecord) -> Result<Vec<(f64, f64)>> {
    let path = run.file(TRACE_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: --x env-steps draws a run's {TRACE_FILE}, which {} lacks \
             (experiments/novel/run.py writes it)",
            path.display(),
            run.name
        )
    })?;
    let mut points: Vec<(f64, f64)> = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let point: TracePoint = serde_json::from_str(line)
            .with_context(|| format!("{} line {}", path.display(), n + 1))?;
        if !point.heldout_return.is_finite() {
            bail!(
                "{} line {}: heldout_return is not a number",
                path.display(),
                n + 1
            );
        }
        let x = point.checkpoint.unwrap_or(point.env_steps) as f64;
        if points.last().is_some_and(|&(last, _)| x < last) {
            bail!(
                "{} line {}: env steps {x} come before the line above's",
                path.display(),
                n + 1
            );
        }
        points.push((x.max(1.0), point.heldout_return));
    }
    if points.is_empty() {
        bail!("{} holds no point", path.display());
    }
    Ok(points)
}

/// A run's sums, as `env_run.json` holds them.
#[derive(Deserialize)]
pub struct EnvRun {
    /// The task's name.
    pub task: String,
    /// The run's seed.
    pub seed: u64,
    /// Env steps of every evaluation and success test.
    pub env_steps: u64,
    /// Of those, the success tests'.
    #[serde(default)]
    pub test_env_steps: u64,
    /// Evaluations.
    pub evaluations: u64,
    /// The env steps at which a success test solved the task; none: never.
    pub solved_at_env_steps: Option<u64>,
    /// The run's wall time.
    pub wall_seconds: f64,
    /// The average held-out return of the run's result.
    pub heldout_return: f64,
    /// The task's bar on it.
    pub bar: f64,
    /// The env steps at which the best so far first held the bar; none: never.
    pub env_steps_to_bar: Option<u64>,
    /// The result's optimisable weights.
    pub champion_weights: usize,
}

/// Whether every run of `runs` has an `env_run.json` (a table of env-step runs).
pub fn all_have_sums(runs: &[RunRecord]) -> bool {
    !runs.is_empty() && runs.iter().all(|r| r.file(RUN_FILE).exists())
}

/// The method, as the table names it: EANT, or CMA-ES on which fixed topology.
pub fn method(run: &RunRecord) -> String {
    let config = &run.config;
    let loops = match config.initial_recurrence {
        Recurrence::FeedForward => "feed-forward",
        Recurrence::SelfLoops => "self-loops",
        Recurrence::Full => "fully recurrent",
    };
    // Structure kept, generations are restarts: a fixed topology, not EANT.
    if config.mutation.keep_structure {
        let hidden = config.initial_hidden.unwrap_or(0);
        return format!("CMA-ES restarts, fixed, {hidden} hidden, {loops}");
    }
    match (config.initial_hidden, config.generations) {
        (Some(hidden), 1) => format!("CMA-ES, fixed, {hidden} hidden, {loops}"),
        (Some(hidden), _) => format!("EANT from {hidden} hidden"),
        (None, _) if config.initial_self_loop => "EANT from the self-loop".into(),
        (None, _) => "EANT".into(),
    }
}

fn steps(value: Option<u64>) -> String {
    value.map_or_else(|| "—".into(), |v| v.to_string())
}

/// The table: one row per run.
pub fn markdown(runs: &[RunRecord]) -> Result<String> {
    let mut text = String::from(
        "| task | run | method | seed | env steps | of them tests | evaluations | wall (s) \
         | solved at | bar | env steps to the bar | held-out return | weights |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|",
    );
    for run in runs {
        let path = run.file(RUN_FILE);
        let sums: EnvRun = serde_json::from_str(
            &std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?,
        )
        .with_context(|| format!("{}", path.display()))?;
        text.push_str(&format!(
            "\n| {} | {} | {} | {} | {} | {} | {} | {:.0} | {} | {} | {} | {:.2} | {} |",
            sums.task,
            run.name,
            method(run),
            sums.seed,
            sums.env_steps,
            sums.test_env_steps,
            sums.evaluations,
            sums.wall_seconds,
            steps(sums.solved_at_env_steps),
            sums.bar,
            steps(sums.env_steps_to_bar),
            sums.heldout_return,
            sums.champion_weights,
        ));
    }
    Ok(text)
}
