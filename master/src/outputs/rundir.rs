//! What a run folder is, as every tool sees it ([`RunFolder`]: `run` starting anew or
//! resuming, `plot`, `table`), and a finished or running run folder as the offline tools
//! read it ([`RunLog`]): its effective settings, its name, what its task's lines hold,
//! and each line of `generations.jsonl`. A run of a task this build does not know is
//! refused here, naming the tasks the tools read.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use eant_common::config::RunConfig;
use eant_common::pole::{PoleKind, PoleSettings};
use eant_common::registry::Registry;
use eant_common::servo::{PoseSet, ServoSettings};
use eant_common::servo6::PoseSet as Servo6Set;

/// A folder as a run would find it: the one notion of "run folder" behind every tool's
/// words. A run folder is what `eant-master run --out DIR` writes: `config.toml` first,
/// then a line of `generations.jsonl` and a `checkpoint.json` per finished generation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunFolder {
    /// Nothing there, or an empty folder: a run may start in it.
    Free,
    /// Files, but no `config.toml`: not a run's folder, and never written over.
    Foreign,
    /// A run started here, but no generation finished (it was stopped, or it crashed,
    /// before generation 0 ended): nothing to resume, nothing lost by starting anew.
    Unfinished,
    /// A run with this many finished generations and a checkpoint to resume from.
    Resumable {
        /// Lines of `generations.jsonl`.
        generations: usize,
    },
    /// Finished generations but no checkpoint (a run with checkpoints off, or a folder
    /// copied without it): it can be read, never resumed.
    NoCheckpoint {
        /// Lines of `generations.jsonl`.
        generations: usize,
    },
}

impl RunFolder {
    /// Looks at `dir` without changing it.
    pub fn inspect(dir: &Path) -> Result<RunFolder> {
        let mut entries = match std::fs::read_dir(dir) {
            Ok(entries) => entries,
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => return Ok(RunFolder::Free),
            Err(err) => return Err(err).with_context(|| format!("cannot read {}", dir.display())),
        };
        if entries.next().is_none() {
            return Ok(RunFolder::Free);
        }
        if !dir.join("config.toml").is_file() {
            return Ok(RunFolder::Foreign);
        }
        let generations = match std::fs::read_to_string(dir.join("generations.jsonl")) {
            Ok(text) => text.lines().filter(|l| !l.trim().is_empty()).count(),
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => 0,
            Err(err) => {
                return Err(err).with_context(|| format!("cannot read {}", dir.display()));
            }
        };
        Ok(match generations {
            0 => RunFolder::Unfinished,
            generations if dir.join(crate::outputs::checkpoint::FILE_NAME).is_file() => {
                RunFolder::Resumable { generations }
            }
            generations => RunFolder::NoCheckpoint { generations },
        })
    }

    /// What the folder holds, in the words every tool uses: "DIR is …".
    pub fn describe(&self, dir: &Path) -> String {
        let dir = dir.display();
        match self {
            RunFolder::Free => format!("{dir} is not a run folder: it does not exist or is empty"),
            RunFolder::Foreign => format!(
                "{dir} is not a run folder: it has no config.toml (a run folder is what \
                 `eant-master run --out {dir}` writes)"
            ),
            RunFolder::Unfinished => format!(
                "{dir} is a run folder with no finished generation: its run stopped before \
                 generation 0 ended"
            ),
            RunFolder::Resumable { generations } => format!(
                "{dir} is a run folder with {generations} finished generation{} and a checkpoint",
                if *generations == 1 { "" } else { "s" }
            ),
            RunFolder::NoCheckpoint { generations } => format!(
                "{dir} is a run folder with {generations} finished generation{} but no checkpoint",
                if *generations == 1 { "" } else { "s" }
            ),
        }
    }

    /// Whether a new run may start here without `--overwrite`: nothing would be lost.
    pub fn may_start_anew(&self) -> bool {
        matches!(self, RunFolder::Free | RunFolder::Unfinished)
    }
}

/// The tasks whose runs `plot` and `table` read in full, for the messages that refuse
/// others.
pub const SUPPORTED_TASKS: &str = "servo3, servo6 and the pole tasks sp, dpv and dpnv";

/// What a run's lines hold, by its task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunTask {
    /// servo3: each champion's e on both pose sets.
    Servo,
    /// servo6: the same lines, on its `test` (937) and `train` (2000) poses.
    Servo6,
    /// A pole benchmark: each champion's steps, fitness and success test.
    Pole(PoleKind, PoleSettings),
    /// Another task of this build (e.g. the mountain-car example's): the engine's own
    /// fields alone, its objective best_error among them.
    Other,
}

impl RunTask {
    /// The kind of a run of `config`'s task.
    pub fn of(config: &RunConfig) -> Self {
        if config.task == eant_common::servo::TASK_NAME {
            return RunTask::Servo;
        }
        if config.task == eant_common::servo6::TASK_NAME {
            return RunTask::Servo6;
        }
        match PoleKind::from_name(&config.task) {
            // The registry has checked the section already.
            Some(kind) => RunTask::Pole(kind, PoleSettings::of(config).unwrap_or_default()),
            None => RunTask::Other,
        }
    }
}

impl RunTask {
    /// Whether the run's lines hold a servo task's errors on its two pose sets.
    pub fn is_servo(self) -> bool {
        matches!(self, RunTask::Servo | RunTask::Servo6)
    }

    /// The name of the pose set a servo run of this task was fitted to.
    pub fn pose_set_name(self, fitted: PoseSet) -> &'static str {
        match (self, fitted) {
            (RunTask::Servo6, PoseSet::Paper937) => "servo6 test",
            (RunTask::Servo6, PoseSet::Extra2000) => "servo6 train",
            (_, set) => set.name(),
        }
    }
}

/// The pose set a servo6 run fits to (the registry has checked its section).
fn servo6_fitness_set(config: &RunConfig) -> Servo6Set {
    let section = config.sections.get("servo6").cloned().unwrap_or_default();
    section
        .try_into::<eant_common::servo6::Servo6Settings>()
        .map(|s| s.fitness_set)
        .unwrap_or_default()
}

/// One point of a traced run: its evaluations, and e on the 937 test poses and on the
/// 2000 training poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceLine {
    /// The evaluations the run had made at this point.
    pub fevals: u64,
    /// e on the 937 test poses at this point.
    pub test_error: f64,
    /// e on the 2000 training poses at this point.
    pub train_error: f64,
}

/// A run directory as read: its name, settings and the lines of `generations.jsonl`.
pub struct RunLog {
    /// The directory's name, for legends and table rows.
    pub name: String,
    /// The run's effective settings, from its `config.toml`.
    pub config: RunConfig,
    /// What the run's lines hold, by its task.
    pub task: RunTask,
    /// The servo task's settings (its defaults for a run on another task): which pose
    /// set the run was fitted to. A servo6 run's `test` set is read as the 937 and its
    /// `train` set as the 2000, which they are in size and role.
    pub servo: ServoSettings,
    /// The path of the directory's `generations.jsonl`.
    pub log_path: PathBuf,
    /// (line number from 1, the parsed line), blank lines skipped.
    pub lines: Vec<(usize, serde_json::Value)>,
}

impl RunLog {
    /// Reads `dir`, whose settings name a task of `registry`.
    pub fn read(registry: &Registry, dir: &Path) -> Result<Self> {
        match RunFolder::inspect(dir)? {
            RunFolder::Resumable { .. } | RunFolder::NoCheckpoint { .. } => {}
            other => bail!("{}", other.describe(dir)),
        }
        let config_path = dir.join("config.toml");
        let config_text = std::fs::read_to_string(&config_path)
            .with_context(|| format!("cannot read {}", config_path.display()))?;
        // A run of a task this build does not know (another build's): say what the
        // tools read, rather than only that the config's task is unknown.
        let named = toml::from_str::<toml::Table>(&config_text)
            .ok()
            .and_then(|t| t.get("task")?.as_str().map(String::from));
        if let Some(task) = named.filter(|t| registry.get(t).is_err()) {
            bail!(
                "{}: a run of task {task:?}, which this build does not know: plot and \
                 table read runs of {SUPPORTED_TASKS}",
                dir.display()
            );
        }
        let config = registry
            .config_from_toml(&config_text, None)
            .with_context(|| format!("{}", config_path.display()))?;
        let task = RunTask::of(&config);
        let servo = match task {
            RunTask::Servo6 => ServoSettings {
                fitness_set: match servo6_fitness_set(&config) {
                    Servo6Set::Test => PoseSet::Paper937,
                    Servo6Set::Train => PoseSet::Extra2000,
                },
                ..ServoSettings::default()
            },
            _ => ServoSettings::of(&config).unwrap_or_default(),
        };
        let log_path = dir.join("generations.jsonl");
        let lines = read_jsonl(&log_path)?;
        let name = dir.file_name().map_or_else(
            || dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        Ok(RunLog {
            name,
            config,
            task,
            servo,
            log_path,
            lines,
        })
    }

    /// A traced run of one optimisation (one generation of one run, so the trace's
    /// evaluations are the run's): its `trace.jsonl` points in file order. None for any
    /// other run, or one without a trace.
    pub fn trace(&self) -> Result<Option<Vec<TraceLine>>> {
        let path = self
            .log_path
            .with_file_name(crate::outputs::reporter::TRACE_FILE);
        let one_optimisation = self.config.generations == 1 && self.config.runs_per_individual == 1;
        // Only servo traces carry errors on the pose sets.
        if !one_optimisation || !path.exists() || !self.task.is_servo() {
            return Ok(None);
        }
        let mut points = Vec::new();
        for (n, value) in read_jsonl(&path)? {
            let at = || format!("{} line {n}", path.display());
            let number = |key: &str| {
                value[key]
                    .as_f64()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .with_context(|| format!("{}: no finite, non-negative {key}", at()))
            };
            let (fitted, heldout) = (number("error")?, number("heldout_error")?);
            let (test_error, train_error) = match self.servo.fitness_set {
                PoseSet::Paper937 => (fitted, heldout),
                PoseSet::Extra2000 => (heldout, fitted),
            };
            let fevals = value["fevals"]
                .as_u64()
                .with_context(|| format!("{}: no count fevals", at()))?;
            points.push(TraceLine {
                fevals,
                test_error,
                train_error,
            });
        }
        Ok(Some(points))
    }

    /// "PATH line N", for errors about one line.
    pub fn at(&self, line: usize) -> String {
        format!("{} line {line}", self.log_path.display())
    }

    /// The keys of a line that hold the champion's e on the 937 test poses and on the
    /// 2000 training poses. e on the fitted set is champion_error (best_error is the
    /// objective, which a margin makes stricter); logs from before champion_error
    /// existed have best_error alone.
    pub fn error_keys(&self, line: &serde_json::Value) -> (&'static str, &'static str) {
        let fitted = if line.get("champion_error").is_some() {
            "champion_error"
        } else {
            "best_error"
        };
        match self.servo.fitness_set {
            PoseSet::Paper937 => (fitted, "champion_heldout_error"),
            PoseSet::Extra2000 => ("champion_heldout_error", fitted),
        }
    }
}

/// The JSON lines of `path` as (line number from 1, the parsed line), blank lines
/// skipped; an error names the file and the line.
fn read_jsonl(path: &Path) -> Result<Vec<(usize, serde_json::Value)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, line)| {
            let value = serde_json::from_str(line)
                .with_context(|| format!("{} line {}", path.display(), n + 1))?;
            Ok((n + 1, value))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_told_apart_by_what_it_holds() {
        let dir = std::env::temp_dir().join(format!("eant-runfolder-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(RunFolder::inspect(&dir).unwrap(), RunFolder::Free);
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(RunFolder::inspect(&dir).unwrap(), RunFolder::Free);
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        assert_eq!(RunFolder::inspect(&dir).unwrap(), RunFolder::Foreign);
        std::fs::write(dir.join("config.toml"), "seed = 1\n").unwrap();
        std::fs::write(dir.join("generations.jsonl"), "").unwrap();
        let unfinished = RunFolder::inspect(&dir).unwrap();
        assert_eq!(unfinished, RunFolder::Unfinished);
        assert!(unfinished.may_start_anew());
        std::fs::write(dir.join("generations.jsonl"), "{}\n{}\n").unwrap();
        let copied = RunFolder::inspect(&dir).unwrap();
        assert_eq!(copied, RunFolder::NoCheckpoint { generations: 2 });
        assert!(!copied.may_start_anew());
        std::fs::write(dir.join("checkpoint.json"), "{}").unwrap();
        let run = RunFolder::inspect(&dir).unwrap();
        assert_eq!(run, RunFolder::Resumable { generations: 2 });
        assert!(
            run.describe(&dir)
                .contains("2 finished generations and a checkpoint")
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_runs_task_says_what_its_lines_hold() {
        let config = |task: &str| RunConfig {
            task: task.into(),
            ..RunConfig::default()
        };
        assert!(matches!(
            RunTask::of(&config("dpnv")),
            RunTask::Pole(PoleKind::Dpnv, _)
        ));
        assert_eq!(RunTask::of(&config("servo3")), RunTask::Servo);
        assert_eq!(RunTask::of(&config("servo6")), RunTask::Servo6);
        assert_eq!(RunTask::of(&config("mountain_car")), RunTask::Other);
    }
}
