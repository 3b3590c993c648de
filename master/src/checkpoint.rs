//! `checkpoint.json` (docs/engine.md, section 6): the run's whole state after a generation, so
//! that `run --resume` continues bit for bit. The document carries a format tag, a
//! version and an FNV-1a checksum of its state; it is written through a temporary file,
//! fsynced, renamed over the old one and the directory fsynced, so a crash leaves either
//! the old checkpoint or the new one, never half of one.

use std::io::Write;
use std::path::{Path, PathBuf};

use eant_common::config::RunConfig;
use eant_common::count::SolutionCounts;
use eant_common::exploit::TestCounts;
use eant_common::explore::{Exploration, Snapshot, Solution};
use eant_common::genome::Genome;
use eant_common::select::Individual;
use eant_common::task::Fingerprint;
use eant_common::task::SuccessTest;
use serde::{Deserialize, Serialize};

pub const FORMAT: &str = "eant-checkpoint";
pub const VERSION: u32 = 1;
pub const FILE_NAME: &str = "checkpoint.json";

/// Why a checkpoint could not be read, written or resumed.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is truncated (it ends mid-document): {detail}")]
    Truncated { path: PathBuf, detail: String },
    #[error("{path} is not JSON: {detail}")]
    NotJson { path: PathBuf, detail: String },
    #[error("{path} is not an eant checkpoint (format {found}, expected \"{FORMAT}\")")]
    Foreign { path: PathBuf, found: String },
    #[error("{path} is checkpoint version {found}; this build reads version {VERSION}")]
    Version { path: PathBuf, found: String },
    #[error("{path} is corrupt: its state hashes to {computed}, the file says {stored}")]
    Checksum {
        path: PathBuf,
        stored: String,
        computed: String,
    },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
}

/// A population member as saved: its genome is a genome document of its own.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedIndividual {
    id: u64,
    generation: u32,
    parent: Option<u64>,
    error: f64,
    genome: serde_json::Value,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedState {
    run_id: String,
    task_fingerprint: String,
    config: RunConfig,
    generation: u32,
    next_id: u64,
    fevals: u64,
    wall_seconds: f64,
    population: Vec<SavedIndividual>,
    history: Vec<serde_json::Value>,
    /// Only for a run whose task has a success rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    solution: Option<SavedSolution>,
    #[serde(default, skip_serializing_if = "TestCounts::is_empty")]
    tests: TestCounts,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedSolution {
    generation: u32,
    individual: u64,
    run: u32,
    error: f64,
    test: Option<SuccessTest>,
    counts: SolutionCounts,
    fevals_to_generation_end: u64,
    genome: serde_json::Value,
}

/// A run's state after a finished generation.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    pub run_id: String,
    pub task_fingerprint: String,
    pub config: RunConfig,
    pub snapshot: Snapshot,
    /// Wall-clock seconds the run had spent when the checkpoint was taken.
    pub wall_seconds: f64,
    /// The lines of `generations.jsonl` so far, one per finished generation.
    pub history: Vec<serde_json::Value>,
}

pub fn checksum(state: &serde_json::Value) -> String {
    // `Value` writes its maps in one fixed order, so reader and writer hash the same text.
    format!(
        "fnv1a64:{}",
        Fingerprint::default().str(&state.to_string()).hex()
    )
}

/// Writes `contents` so that a crash at any point leaves the old file or the new one.
pub fn write_durably(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("json.tmp");
    let mut file = std::fs::File::create(&tmp)?;
    file.write_all(contents)?;
    file.sync_all()?;
    drop(file);
    std::fs::rename(&tmp, path)?;
    // The rename is durable only once the directory entry is.
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    std::fs::File::open(dir.unwrap_or(Path::new(".")))?.sync_all()
}

impl Checkpoint {
    /// The document, as `load` reads it.
    pub fn to_json(&self) -> String {
        let population = self
            .snapshot
            .population
            .iter()
            .map(|m| SavedIndividual {
                id: m.id,
                generation: m.generation,
                parent: m.parent,
                error: m.error,
                genome: serde_json::from_str(&m.genome.to_json())
                    .expect("a genome document is JSON"),
            })
            .collect();
        let state = SavedState {
            run_id: self.run_id.clone(),
            task_fingerprint: self.task_fingerprint.clone(),
            config: self.config.clone(),
            generation: self.snapshot.generation,
            next_id: self.snapshot.next_id,
            fevals: self.snapshot.fevals,
            wall_seconds: self.wall_seconds,
            population,
            history: self.history.clone(),
            solution: self.snapshot.solution.as_ref().map(|s| SavedSolution {
                generation: s.generation,
                individual: s.individual,
                run: s.run,
                error: s.error,
                test: s.test,
                counts: s.counts,
                fevals_to_generation_end: s.fevals_to_generation_end,
                genome: serde_json::from_str(&s.genome.to_json())
                    .expect("a genome document is JSON"),
            }),
            tests: self.snapshot.tests,
        };
        let state = serde_json::to_value(state).expect("a checkpoint's state serialises");
        let document = serde_json::json!({
            "format": FORMAT,
            "version": VERSION,
            "checksum": checksum(&state),
            "state": state,
        });
        serde_json::to_string_pretty(&document).expect("a JSON value serialises") + "\n"
    }

    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_durably(path, self.to_json().as_bytes()).map_err(|source| CheckpointError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    pub fn load(path: &Path) -> Result<Checkpoint, CheckpointError> {
        let text = std::fs::read_to_string(path).map_err(|source| CheckpointError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Checkpoint::parse(path, &text)
    }

    /// Reads a checkpoint document; `path` only names it in errors. Every check runs
    /// before anything is returned: the tag, the version, the checksum, every field,
    /// every genome's encoding, the history's order.
    pub fn parse(path: &Path, text: &str) -> Result<Checkpoint, CheckpointError> {
        let path = path.to_path_buf();
        let invalid = |reason: String| CheckpointError::Invalid {
            path: path.clone(),
            reason,
        };
        let document: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            let detail = e.to_string();
            if e.is_eof() {
                CheckpointError::Truncated {
                    path: path.clone(),
                    detail,
                }
            } else {
                CheckpointError::NotJson {
                    path: path.clone(),
                    detail,
                }
            }
        })?;
        match document.get("format") {
            Some(serde_json::Value::String(tag)) if tag == FORMAT => {}
            other => {
                return Err(CheckpointError::Foreign {
                    path,
                    found: other.map_or("missing".into(), |v| v.to_string()),
                });
            }
        }
        match document.get("version") {
            Some(v) if v.as_u64() == Some(VERSION.into()) => {}
            other => {
                return Err(CheckpointError::Version {
                    path,
                    found: other.map_or("missing".into(), |v| v.to_string()),
                });
            }
        }
        let state = document
            .get("state")
            .ok_or_else(|| invalid("no state".into()))?;
        let stored = document
            .get("checksum")
            .and_then(|c| c.as_str())
            .ok_or_else(|| invalid("no checksum".into()))?;
        let computed = checksum(state);
        if stored != computed {
            return Err(CheckpointError::Checksum {
                path,
                stored: stored.into(),
                computed,
            });
        }
        let state: SavedState =
            serde_json::from_value(state.clone()).map_err(|e| invalid(format!("state: {e}")))?;
        state
            .config
            .validate()
            .map_err(|e| invalid(format!("config: {e}")))?;
        let population = state
            .population
            .into_iter()
            .map(|m| {
                let genome = Genome::from_json(&m.genome.to_string())
                    .map_err(|e| invalid(format!("individual {}: {e}", m.id)))?;
                Ok(Individual {
                    id: m.id,
                    generation: m.generation,
                    parent: m.parent,
                    error: m.error,
                    genome,
                })
            })
            .collect::<Result<Vec<_>, CheckpointError>>()?;
        if state.history.len() != state.generation as usize {
            return Err(invalid(format!(
                "{} history lines for {} finished generations",
                state.history.len(),
                state.generation
            )));
        }
        for (i, line) in state.history.iter().enumerate() {
            if line.get("generation").and_then(|g| g.as_u64()) != Some(i as u64) {
                return Err(invalid(format!("history line {i} is not generation {i}")));
            }
        }
        if !(state.wall_seconds.is_finite() && state.wall_seconds >= 0.0) {
            return Err(invalid(format!(
                "wall_seconds {} is not a finite time",
                state.wall_seconds
            )));
        }
        let solution = match state.solution {
            Some(s) => Some(Solution {
                genome: Genome::from_json(&s.genome.to_string())
                    .map_err(|e| invalid(format!("solution: {e}")))?,
                generation: s.generation,
                individual: s.individual,
                run: s.run,
                error: s.error,
                test: s.test,
                counts: s.counts,
                fevals_to_generation_end: s.fevals_to_generation_end,
            }),
            None => None,
        };
        Ok(Checkpoint {
            run_id: state.run_id,
            task_fingerprint: state.task_fingerprint,
            config: state.config,
            snapshot: Snapshot {
                generation: state.generation,
                population,
                next_id: state.next_id,
                fevals: state.fevals,
                solution,
                tests: state.tests,
            },
            wall_seconds: state.wall_seconds,
            history: state.history,
        })
    }

    /// The exploration this checkpoint continues, on a task with networks shaped like
    /// `initial`; refused if the saved state is not one such a run could be in.
    pub fn exploration(
        &self,
        initial: Genome,
        path: &Path,
    ) -> Result<Exploration, CheckpointError> {
        Exploration::resume(self.config.clone(), initial, self.snapshot.clone()).map_err(|e| {
            CheckpointError::Invalid {
                path: path.to_path_buf(),
                reason: e.to_string(),
            }
        })
    }
}
