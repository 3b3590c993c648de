//! `eant-master table`: the results table of EXPERIMENTS.md from run directories, one
//! Markdown row per run and generation (or per evaluation budget). What a row says is
//! its task's (`TaskTools::table_rows`): servo runs give the champion's error on both
//! pose sets, pole runs when and how they solved. Runs of one kind share a table (the
//! pole benchmarks share one; each servo task has its own); a mix is refused, naming both.
//! Runs that counted env steps (each with an `env_run.json`, see `env_runs`) share a
//! table of their own, whatever their task.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use eant_common::registry::Registry;

use crate::outputs::rundir::read_run;

/// The header and every run's rows, as `table` prints them.
pub fn markdown(
    registry: &Registry,
    runs: &[PathBuf],
    generations: &[u32],
    budgets: &[u64],
) -> Result<String> {
    if !generations.is_empty() && !budgets.is_empty() {
        bail!("rows are at generations (--at) or at budgets (--budget), not both");
    }
    let logs = runs
        .iter()
        .map(|dir| read_run(registry, dir))
        .collect::<Result<Vec<_>>>()?;
    let first = logs.first().context("no run directory to tabulate")?;
    if super::env_runs::all_have_sums(&logs) {
        if !generations.is_empty() || !budgets.is_empty() {
            bail!("a table of env-step runs has one row per run: no --at, no --budget");
        }
        return super::env_runs::markdown(&logs);
    }
    let mut kinds = Vec::new();
    for run in &logs {
        let kind = registry.tools(&run.config.task)?.table_kind(&run.config);
        let Some(kind) = kind else {
            bail!(
                "{}: a run of task {:?}, which has no results table (table reads runs of {})",
                run.name,
                run.config.task,
                crate::tools::tasks_offering(registry, |tools, preset| tools
                    .table_kind(preset)
                    .is_some())
            );
        };
        kinds.push(kind);
    }
    if let Some(at) = kinds.iter().position(|k| k.0 != kinds[0].0) {
        let other = &logs[at];
        bail!(
            "{} is a {} run and {} a {} run: a table holds runs of one kind ({} or {}, not both)",
            first.name,
            first.config.task,
            other.name,
            other.config.task,
            kinds[0].1,
            kinds[at].1
        );
    }
    let tools = registry.tools(&first.config.task)?;
    let mut text = tools.table_header();
    for run in &logs {
        let tools = registry.tools(&run.config.task)?;
        for row in tools.table_rows(run, generations, budgets)? {
            text.push('\n');
            text.push_str(&row);
        }
    }
    Ok(text)
}

/// Prints the header and every run's rows.
pub fn table(
    registry: &Registry,
    runs: &[PathBuf],
    generations: &[u32],
    budgets: &[u64],
) -> Result<()> {
    println!("{}", markdown(registry, runs, generations, budgets)?);
    Ok(())
}
