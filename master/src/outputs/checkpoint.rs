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
use eant_common::explore::{Snapshot, Solution};
use eant_common::genome::Genome;
use eant_common::optim::SearchState;
use eant_common::select::Individual;
use eant_common::task::Fingerprint;
use eant_common::task::SuccessTest;
use serde::{Deserialize, Serialize};

/// The format tag a checkpoint document carries, so that other JSON is refused.
pub const FORMAT: &str = "eant-checkpoint";
/// The checkpoint version this build writes and reads.
pub const VERSION: u32 = 1;
/// The checkpoint's file name in a run directory.
pub const FILE_NAME: &str = "checkpoint.json";

/// Why a checkpoint could not be read, written or resumed.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The checkpoint's path.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The checkpoint's path.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The JSON ends mid-document.
    #[error("{path} is truncated (it ends mid-document): {detail}")]
    Truncated {
        /// The checkpoint's path.
        path: PathBuf,
        /// The JSON parser's message.
        detail: String,
    },
    /// The file is not valid JSON.
    #[error("{path} is not JSON: {detail}")]
    NotJson {
        /// The checkpoint's path.
        path: PathBuf,
        /// The JSON parser's message.
        detail: String,
    },
    /// The document's format tag is not [`FORMAT`].
    #[error("{path} is not an eant checkpoint (format {found}, expected \"{FORMAT}\")")]
    Foreign {
        /// The checkpoint's path.
        path: PathBuf,
        /// The tag found, as JSON, or "missing".
        found: String,
    },
    /// The document's version is not [`VERSION`].
    #[error("{path} is checkpoint version {found}; this build reads version {VERSION}")]
    Version {
        /// The checkpoint's path.
        path: PathBuf,
        /// The version found, as JSON, or "missing".
        found: String,
    },
    /// The state does not hash to the checksum the document records.
    #[error("{path} is corrupt: its state hashes to {computed}, the file says {stored}")]
    Checksum {
        /// The checkpoint's path.
        path: PathBuf,
        /// The checksum the document records.
        stored: String,
        /// The checksum of the state as read.
        computed: String,
    },
    /// A part is missing or malformed, or the state is not one a run could be in.
    #[error("{path}: {reason}")]
    Invalid {
        /// The checkpoint's path.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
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
    /// The search distribution its children start from (`cmaes.inherit_search`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    search: Option<SearchState>,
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
    /// The run's id, kept across resumes.
    pub run_id: String,
    /// The fingerprint of the run's task; a resume on a task with another is refused.
    pub task_fingerprint: String,
    /// The run's effective settings.
    pub config: RunConfig,
    /// The exploration's state after the generation: population, counts, any solution.
    pub snapshot: Snapshot,
    /// Wall-clock seconds the run had spent when the checkpoint was taken.
    pub wall_seconds: f64,
    /// The lines of `generations.jsonl` so far, one per finished generation.
    pub history: Vec<serde_json::Value>,
}

/// The FNV-1a checksum of a checkpoint's state, written `fnv1a64:` and its hex digits.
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
                search: m.search.clone(),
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

    /// Writes the document to `path` with [`write_durably`].
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_durably(path, self.to_json().as_bytes()).map_err(|source| CheckpointError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads the checkpoint at `path` and checks it as [`Checkpoint::parse`] does.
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
                if let Some(search) = &m.search {
                    search.check(genome.weight_count()).map_err(|e| {
                        invalid(format!("individual {}: its search distribution: {e}", m.id))
                    })?;
                }
                Ok(Individual {
                    id: m.id,
                    generation: m.generation,
                    parent: m.parent,
                    error: m.error,
                    genome,
                    search: m.search,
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
}
