//! A run's outputs on disk (docs/engine.md, section 6): `config.toml`, one line of
//! `generations.jsonl` per generation with the fields its task's report adds for the
//! champion (servo: its error on both pose sets; pole: steps, fitness and success test),
//! `champion.json`, the `checkpoint.json` a resumed run continues from, and the journal
//! of the open generation's finished jobs.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use eant_common::config::RunConfig;
use eant_common::driver::{Progress, ReportError, Reporter};
use eant_common::exploit::{ExploitJob, RunResult};
use eant_common::explore::{GenerationReport, Snapshot};
use eant_common::registry::TaskReport;
use eant_common::select::Individual;

use crate::dashboard::RunView;
use crate::outputs::checkpoint::{self, Checkpoint};
use crate::outputs::journal::Journal;
use crate::outputs::progress::ProgressDisplay;
use eant_common::genome::Genome;

/// Writes a run's outputs to a directory, and its progress to the terminal and the log.
pub struct FileReporter {
    dir: PathBuf,
    generations: std::fs::File,
    progress: ProgressDisplay,
    run_id: String,
    task_fingerprint: String,
    report: Box<dyn TaskReport>,
    /// The effective configuration, once the run has started.
    config: Option<RunConfig>,
    /// Every line of `generations.jsonl`, for the checkpoint.
    history: Vec<serde_json::Value>,
    /// Seconds the run had spent before this process took it over (0 unless resumed).
    wall_offset: f64,
    wall_seconds: f64,
    /// The dashboard's view of the run, if it is served.
    view: Option<std::sync::Arc<RunView>>,
    /// The open generation's finished jobs.
    journal: Journal,
}

impl FileReporter {
    /// Refuses a directory that holds another run's results unless `overwrite`.
    pub fn create(
        dir: &Path,
        overwrite: bool,
        run_id: String,
        fingerprint: String,
        report: Box<dyn TaskReport>,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
        let log = dir.join("generations.jsonl");
        if log.exists() && !overwrite {
            bail!(
                "{} already holds a run's results; choose another --out, pass --overwrite, \
                 or continue it with --resume {}",
                dir.display(),
                dir.display()
            );
        }
        // An overwritten run's checkpoint must not be resumed as this run's.
        let old_checkpoint = dir.join(checkpoint::FILE_NAME);
        if old_checkpoint.exists() {
            std::fs::remove_file(&old_checkpoint)
                .with_context(|| format!("cannot remove {}", old_checkpoint.display()))?;
        }
        let generations = std::fs::File::create(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let trace = dir.join(TRACE_FILE);
        if trace.exists() {
            std::fs::remove_file(&trace)
                .with_context(|| format!("cannot remove {}", trace.display()))?;
        }
        let journal = Journal::fresh(dir, &run_id)?;
        Ok(FileReporter::new(
            dir,
            generations,
            run_id,
            fingerprint,
            report,
            journal,
        ))
    }

    /// Takes over a checkpointed run's directory: `generations.jsonl` and `champion.json`
    /// are put back as they were at the checkpoint (a crash may have left a generation's
    /// line past it), then the run appends to them.
    pub fn resume(dir: &Path, saved: &Checkpoint, report: Box<dyn TaskReport>) -> Result<Self> {
        let log = dir.join("generations.jsonl");
        let lines: String = saved
            .history
            .iter()
            .map(|line| format!("{line}\n"))
            .collect();
        checkpoint::write_durably(&log, lines.as_bytes())
            .with_context(|| format!("cannot rewrite {}", log.display()))?;
        if let Some(champion) = saved.snapshot.population.first() {
            let path = dir.join("champion.json");
            write_atomically(&path, &champion.genome.to_json())
                .with_context(|| format!("cannot rewrite {}", path.display()))?;
        }
        keep_traces_before(&dir.join(TRACE_FILE), saved.snapshot.generation)?;
        let journal = Journal::resume(dir, &saved.run_id, saved.snapshot.generation)?;
        let generations = std::fs::OpenOptions::new()
            .append(true)
            .open(&log)
            .with_context(|| format!("cannot open {}", log.display()))?;
        let mut reporter = FileReporter::new(
            dir,
            generations,
            saved.run_id.clone(),
            saved.task_fingerprint.clone(),
            report,
            journal,
        );
        reporter.history = saved.history.clone();
        reporter.wall_offset = saved.wall_seconds;
        reporter.wall_seconds = saved.wall_seconds;
        Ok(reporter)
    }

    fn new(
        dir: &Path,
        generations: std::fs::File,
        run_id: String,
        task_fingerprint: String,
        report: Box<dyn TaskReport>,
        journal: Journal,
    ) -> Self {
        FileReporter {
            dir: dir.to_path_buf(),
            generations,
            progress: ProgressDisplay::new(run_id.clone(), Duration::from_secs(10)),
            run_id,
            task_fingerprint,
            report,
            config: None,
            history: Vec::new(),
            wall_offset: 0.0,
            wall_seconds: 0.0,
            view: None,
            journal,
        }
    }

    /// Keeps `view` up to date from now on, starting with the generations so far (of a
    /// resumed run) and its champion.
    pub fn observe(&mut self, view: std::sync::Arc<RunView>, champion: Option<(&Genome, u64)>) {
        view.resumed(&self.history, champion);
        self.view = Some(view);
    }

    /// The task's report, for the run's end.
    pub(crate) fn task_report(&self) -> &dyn TaskReport {
        self.report.as_ref()
    }

    /// Appends the generation's traced runs to `trace.jsonl`: a line per point, with
    /// the run's objective and what the task's report adds (servo: e on both pose sets).
    fn write_traces(&self, report: &GenerationReport) -> Result<(), ReportError> {
        if report.traces.is_empty() {
            return Ok(());
        }
        let path = self.dir.join(TRACE_FILE);
        let mut text = String::new();
        for trace in &report.traces {
            for point in &trace.points {
                let genome = trace
                    .genome
                    .with_weights(&point.weights)
                    .map_err(|e| report_error(&path, e))?;
                let mut line = serde_json::json!({
                    "generation": report.generation,
                    "individual": trace.individual,
                    "run": trace.run,
                    "fevals": point.fevals,
                    "objective": point.error,
                });
                let fields = self
                    .report
                    .trace_point(&genome)
                    .map_err(|e| report_error(&path, e))?;
                for (key, value) in fields {
                    line[key] = value;
                }
                line["weights"] = serde_json::json!(point.weights);
                text.push_str(&format!("{line}\n"));
            }
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| report_error(&path, e))?;
        file.write_all(text.as_bytes())
            .and_then(|()| file.flush())
            .map_err(|e| report_error(&path, e))
    }

    /// `champion.meta.json`: what a reader of `champion.json` needs to know of it.
    fn champion_meta(
        &self,
        report: &GenerationReport,
        champion: &Individual,
        champion_fields: &serde_json::Value,
    ) -> Result<serde_json::Value, ReportError> {
        let config = self
            .config
            .as_ref()
            .ok_or_else(|| ReportError("a generation before the run started".into()))?;
        let fields = champion_fields.as_object().cloned().unwrap_or_default();
        let settings_fingerprint = eant_common::task::Fingerprint::default()
            .str(&config.to_toml())
            .hex();
        let mut meta = serde_json::json!({
            "format": "eant-champion-meta/1",
            "run_id": self.run_id,
            "task": config.task,
            "seed": config.seed,
            "generation": report.generation,
            "champion_id": champion.id,
            "found_in_generation": champion.generation,
            "objective": champion.error,
            "neurons": champion.genome.neuron_count(),
            "weights": champion.genome.weight_count(),
            "task_fingerprint": self.task_fingerprint,
            "settings_fingerprint": settings_fingerprint,
            "settings": "config.toml",
        });
        for (key, value) in self.report.champion_meta(&fields) {
            meta[key] = value;
        }
        Ok(meta)
    }

    pub(crate) fn clear_progress(&self) {
        self.progress.clear();
    }

    /// Without a bar, a progress event at most this often.
    pub fn report_progress_every(&mut self, every: Duration) {
        self.progress = ProgressDisplay::new(self.run_id.clone(), every);
    }
}

/// What is known of `champion.json`: its errors, generation, seed, run and settings.
pub const CHAMPION_META_FILE: &str = "champion.meta.json";

/// The traced runs' best so far (`trace_runs`), a line per point.
pub const TRACE_FILE: &str = "trace.jsonl";

/// Drops the lines of generation `next` and later from a resumed run's trace: a crash may
/// have written them past its checkpoint, and the resumed run writes them again.
fn keep_traces_before(path: &Path, next: u32) -> Result<()> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let mut kept = String::new();
    for (n, line) in text.lines().enumerate() {
        let generation = serde_json::from_str::<serde_json::Value>(line)
            .ok()
            .and_then(|v| v["generation"].as_u64())
            .with_context(|| format!("{}:{}: not a trace line", path.display(), n + 1))?;
        if generation < u64::from(next) {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    checkpoint::write_durably(path, kept.as_bytes())
        .with_context(|| format!("cannot rewrite {}", path.display()))
}

/// Writes `contents` to `path` through a temporary file and a rename, so that a reader
/// (or a crash) never sees half a file.
fn write_atomically(path: &Path, contents: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}

fn report_error(what: &Path, err: impl std::fmt::Display) -> ReportError {
    ReportError(format!("{}: {err}", what.display()))
}

impl Reporter for FileReporter {
    fn start(&mut self, config: &RunConfig) -> Result<(), ReportError> {
        self.progress.generation_begins();
        self.config = Some(config.clone());
        let path = self.dir.join("config.toml");
        write_atomically(&path, &config.to_toml()).map_err(|e| report_error(&path, e))
    }

    fn progress(&mut self, generation: u32, progress: &Progress) {
        let (rates, elapsed) = self.progress.update(generation, progress);
        if let Some(view) = &self.view {
            view.progress(generation, progress, &rates, elapsed);
        }
    }

    fn generation(
        &mut self,
        report: &GenerationReport,
        wall_seconds: f64,
        champion: &Individual,
    ) -> Result<(), ReportError> {
        self.clear_progress();
        self.progress.generation_begins();
        let wall_seconds = self.wall_offset + wall_seconds;
        let generation_seconds = wall_seconds - self.wall_seconds;
        self.wall_seconds = wall_seconds;
        let mut line = serde_json::to_value(report).map_err(|e| ReportError(e.to_string()))?;
        let fields = self
            .report
            .champion(&champion.genome)
            .map_err(|e| ReportError(format!("scoring the champion: {e}")))?;
        let champion_fields = serde_json::Value::Object(fields.clone());
        for (key, value) in fields {
            line[key] = value;
        }
        self.write_traces(report)?;
        // wall_seconds counts from the run's start (over resumes); generation_seconds is
        // this generation's own.
        let millis = |seconds: f64| serde_json::json!((seconds * 1000.0).round() / 1000.0);
        line["wall_seconds"] = millis(wall_seconds);
        line["generation_seconds"] = millis(generation_seconds);
        let path = self.dir.join("generations.jsonl");
        writeln!(self.generations, "{line}")
            .and_then(|()| self.generations.flush())
            .map_err(|e| report_error(&path, e))?;
        if let Some(view) = &self.view {
            view.generation(&line, &champion.genome, champion.id);
        }
        self.history.push(line);
        let champion_path = self.dir.join("champion.json");
        write_atomically(&champion_path, &champion.genome.to_json())
            .map_err(|e| report_error(&champion_path, e))?;
        let meta = self.champion_meta(report, champion, &champion_fields)?;
        let meta_path = self.dir.join(CHAMPION_META_FILE);
        write_atomically(&meta_path, &format!("{meta:#}\n"))
            .map_err(|e| report_error(&meta_path, e))?;
        tracing::info!(
            run_id = self.run_id,
            generation = report.generation,
            best_error = report.best_error,
            median_error = report.median_error,
            best_id = report.best_id,
            best_neurons = report.best_neurons,
            best_weights = report.best_weights,
            population = report.population,
            jobs = report.jobs,
            generation_fevals = report.generation_fevals,
            fevals = report.fevals,
            champion = %champion_fields,
            solved = report.solved,
            wall_seconds,
            generation_seconds,
            "generation finished"
        );
        Ok(())
    }

    fn journaled(
        &mut self,
        generation: u32,
        jobs: &[ExploitJob],
    ) -> Result<Vec<Option<Vec<RunResult>>>, ReportError> {
        let found: Vec<Option<Vec<RunResult>>> = jobs
            .iter()
            .map(|job| self.journal.take(generation, job))
            .collect();
        let reused: Vec<u64> = jobs
            .iter()
            .zip(&found)
            .filter(|(_, results)| results.is_some())
            .map(|(job, _)| job.individual)
            .collect();
        if !reused.is_empty() {
            tracing::info!(
                run_id = self.run_id,
                generation,
                reused = reused.len(),
                to_run = jobs.len() - reused.len(),
                individuals = ?reused,
                "jobs finished before the resume taken from the journal"
            );
        }
        Ok(found)
    }

    fn job_done(
        &mut self,
        generation: u32,
        job: &ExploitJob,
        results: &[RunResult],
    ) -> Result<(), ReportError> {
        self.journal
            .record(generation, job, results)
            .map_err(|e| ReportError(e.to_string()))
    }

    fn checkpoint(&mut self, snapshot: &Snapshot) -> Result<(), ReportError> {
        let config = self
            .config
            .clone()
            .ok_or_else(|| ReportError("a checkpoint before the run started".into()))?;
        let saved = Checkpoint {
            run_id: self.run_id.clone(),
            task_fingerprint: self.task_fingerprint.clone(),
            config,
            snapshot: snapshot.clone(),
            wall_seconds: self.wall_seconds,
            history: self.history.clone(),
        };
        saved
            .save(&self.dir.join(checkpoint::FILE_NAME))
            .map_err(|e| ReportError(e.to_string()))?;
        // Only once the checkpoint holds them may the journal let its entries go.
        self.journal
            .clear(snapshot.generation)
            .map_err(|e| ReportError(e.to_string()))?;
        if let Some(view) = &self.view {
            view.population(snapshot);
        }
        tracing::debug!(
            run_id = self.run_id,
            generation = snapshot.generation,
            "checkpoint written"
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_trace_keeps_the_generations_before_its_checkpoint() {
        let dir = std::env::temp_dir().join(format!("eant-trace-resume-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(TRACE_FILE);
        // No trace yet: nothing to do.
        keep_traces_before(&path, 1).unwrap();
        assert!(!path.exists());
        let line = |g: u32| format!("{{\"generation\":{g},\"fevals\":1000}}\n");
        std::fs::write(&path, [0, 0, 1, 2].map(line).concat()).unwrap();
        keep_traces_before(&path, 2).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            [0, 0, 1].map(line).concat()
        );
        std::fs::write(&path, "{\"generation\":0}\nnot json\n").unwrap();
        let err = format!("{:#}", keep_traces_before(&path, 1).unwrap_err());
        assert!(
            err.contains("trace.jsonl:2") && err.contains("not a trace line"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
