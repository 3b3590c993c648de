//! `jobs.journal.jsonl`: the open generation's finished jobs, a line each as it comes
//! in, so that a master killed or stopped mid-generation and resumed runs only the jobs
//! that had not finished. A job's results depend on the job alone (its seed, generation,
//! individual, genome and settings), so reusing them is bit for bit what a rerun gives.
//!
//! Each line carries the run's id, the generation, the job's key (a hash of everything
//! its results depend on), the results and a checksum of the line. The journal is
//! removed once the generation's checkpoint is written. On resume, lines of another
//! generation or run are stale and dropped; a last line without its newline is a write
//! the kill cut short and is dropped too; any other line that does not read is an error
//! naming the line, never silently ignored.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use eant_common::exploit::{ExploitJob, RunResult};
use eant_common::task::Fingerprint;

use crate::outputs::checkpoint::{checksum, write_durably};

/// The journal's file name in a run directory.
pub const FILE_NAME: &str = "jobs.journal.jsonl";

/// Why the journal could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// Reading, writing or emptying the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The journal's path.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A complete line that does not read as a journal entry.
    #[error(
        "{path}:{line}: {reason}; the journal is corrupt (delete it to run its generation's jobs again)"
    )]
    Corrupt {
        /// The journal's path.
        path: PathBuf,
        /// The line's number, from 1.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
}

/// The key of a job: a hash of everything its results depend on, so that an entry is
/// only ever reused for the very job it was made by.
pub fn job_key(job: &ExploitJob) -> String {
    let settings = serde_json::to_string(&job.settings).expect("job settings serialise");
    let mut key = Fingerprint::default();
    key.u64(u64::from(job.generation))
        .u64(job.individual)
        .u64(job.parent.map_or(u64::MAX, |p| p))
        .u64(job.run_seed)
        .str(&job.genome.to_json())
        .str(&settings);
    if let Some(start) = &job.start {
        key.str(&serde_json::to_string(start).expect("a search distribution serialises"));
    }
    key.hex()
}

/// The open generation's journal: the entries read on resume, and the file new ones
/// are appended to.
pub struct Journal {
    path: PathBuf,
    run_id: String,
    file: Option<std::fs::File>,
    /// Entries of the open generation, by individual: (job key, results).
    recorded: BTreeMap<u64, (String, Vec<RunResult>)>,
    /// The generation `recorded` belongs to.
    generation: u32,
}

impl Journal {
    /// A new run's journal: any file left in `dir` belongs to the run it replaces.
    pub fn fresh(dir: &Path, run_id: &str) -> Result<Journal, JournalError> {
        let path = dir.join(FILE_NAME);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(JournalError::Io { path, source }),
        }
        Ok(Journal {
            path,
            run_id: run_id.into(),
            file: None,
            recorded: BTreeMap::new(),
            generation: 0,
        })
    }

    /// The journal of a run resumed at `generation` (its checkpoint's next): its entries
    /// of that generation are kept, and the file is rewritten with them alone, so that a
    /// line the kill cut short is not followed by new ones.
    pub fn resume(dir: &Path, run_id: &str, generation: u32) -> Result<Journal, JournalError> {
        let path = dir.join(FILE_NAME);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(source) => return Err(JournalError::Io { path, source }),
        };
        let mut recorded = BTreeMap::new();
        let mut kept = String::new();
        let lines: Vec<&str> = text.split_inclusive('\n').collect();
        for (n, line) in lines.iter().enumerate() {
            let complete = line.ends_with('\n');
            let entry = match parse_line(line.trim_end_matches('\n')) {
                Ok(entry) => entry,
                // The kill came mid-write: the job runs again.
                Err(_) if !complete && n + 1 == lines.len() => {
                    tracing::warn!(path = %path.display(), line = n + 1,
                        "the journal's last line was cut short; its job runs again");
                    continue;
                }
                Err(reason) => {
                    return Err(JournalError::Corrupt {
                        path,
                        line: n + 1,
                        reason,
                    });
                }
            };
            if entry.run_id != run_id || entry.generation != generation {
                continue;
            }
            kept.push_str(line);
            recorded.insert(entry.individual, (entry.job, entry.results));
        }
        write_durably(&path, kept.as_bytes()).map_err(|source| JournalError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(Journal {
            path,
            run_id: run_id.into(),
            file: None,
            recorded,
            generation,
        })
    }

    /// The results journaled for `job` of `generation`, if its entry is this job's.
    pub fn take(&mut self, generation: u32, job: &ExploitJob) -> Option<Vec<RunResult>> {
        if generation != self.generation {
            return None;
        }
        let (key, results) = self.recorded.remove(&job.individual)?;
        let fits = key == job_key(job)
            && results.len() == job.settings.runs
            && results
                .iter()
                .enumerate()
                .all(|(i, r)| r.run as usize == i && r.weights.len() == job.genome.weight_count());
        if !fits {
            tracing::warn!(path = %self.path.display(), generation, individual = job.individual,
                "a journal entry does not match its job; the job runs again");
            return None;
        }
        Some(results)
    }

    /// Appends `job`'s results, flushed to the operating system at once: a killed
    /// process loses nothing it wrote (a power cut may lose the last lines, and their
    /// jobs then run again).
    pub fn record(
        &mut self,
        generation: u32,
        job: &ExploitJob,
        results: &[RunResult],
    ) -> Result<(), JournalError> {
        let io = |source| JournalError::Io {
            path: self.path.clone(),
            source,
        };
        let mut line = serde_json::json!({
            "run_id": self.run_id,
            "generation": generation,
            "individual": job.individual,
            "job": job_key(job),
            "results": results,
        });
        line["checksum"] = serde_json::Value::String(checksum(&line));
        let file = match &mut self.file {
            Some(file) => file,
            None => {
                let file = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(&self.path)
                    .map_err(io)?;
                self.file.insert(file)
            }
        };
        // One write of the whole line, so that a kill leaves at most one line short.
        file.write_all(format!("{line}\n").as_bytes())
            .and_then(|()| file.flush())
            .map_err(io)
    }

    /// Removes the journal once the checkpoint before generation `next` is written: the
    /// entries are in the checkpoint now (a finished run leaves no journal behind).
    pub fn clear(&mut self, next: u32) -> Result<(), JournalError> {
        self.recorded.clear();
        self.generation = next;
        self.file = None;
        match std::fs::remove_file(&self.path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(JournalError::Io {
                path: self.path.clone(),
                source,
            }),
        }
    }
}

struct Entry {
    run_id: String,
    generation: u32,
    individual: u64,
    job: String,
    results: Vec<RunResult>,
}

fn parse_line(line: &str) -> Result<Entry, String> {
    let mut value: serde_json::Value =
        serde_json::from_str(line).map_err(|e| format!("not JSON: {e}"))?;
    let object = value
        .as_object_mut()
        .ok_or_else(|| "not a JSON object".to_string())?;
    let stored = match object.remove("checksum") {
        Some(serde_json::Value::String(stored)) => stored,
        _ => return Err("no checksum".into()),
    };
    let computed = checksum(&value);
    if stored != computed {
        return Err(format!(
            "the line hashes to {computed}, its checksum says {stored}"
        ));
    }
    let field = |key: &str| value.get(key).ok_or_else(|| format!("no {key}"));
    let text = |key: &str| -> Result<String, String> {
        field(key)?
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| format!("{key} is not a string"))
    };
    let number = |key: &str| -> Result<u64, String> {
        field(key)?
            .as_u64()
            .ok_or_else(|| format!("{key} is not a whole number"))
    };
    let generation = u32::try_from(number("generation")?)
        .map_err(|_| "generation is out of range".to_string())?;
    let results: Vec<RunResult> =
        serde_json::from_value(field("results")?.clone()).map_err(|e| format!("results: {e}"))?;
    if let Some(bad) = results.iter().find(|r| !r.error.is_finite()) {
        return Err(format!("run {} has error {}", bad.run, bad.error));
    }
    Ok(Entry {
        run_id: text("run_id")?,
        generation,
        individual: number("individual")?,
        job: text("job")?,
        results,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use eant_common::config::RunConfig;
    use eant_common::exploit::ExploitSettings;
    use eant_common::genome::Genome;
    use eant_common::task::QuadraticTask;

    fn job(individual: u64) -> ExploitJob {
        ExploitJob {
            generation: 1,
            individual,
            parent: Some(0),
            genome: Genome::minimal(2, 1).unwrap(),
            settings: ExploitSettings::from_config(&RunConfig {
                runs_per_individual: 2,
                ..RunConfig::default()
            }),
            run_seed: 5,
            start: None,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("eant-journal-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn results(job: &ExploitJob) -> Vec<RunResult> {
        let task = QuadraticTask {
            inputs: 2,
            outputs: 1,
        };
        job.run_all(&task, 1).unwrap()
    }

    #[test]
    fn entries_come_back_bit_for_bit_for_their_own_job_only() {
        let dir = scratch("roundtrip");
        let mut journal = Journal::fresh(&dir, "run-a").unwrap();
        let (a, b) = (job(3), job(4));
        let (ra, rb) = (results(&a), results(&b));
        journal.record(1, &a, &ra).unwrap();
        journal.record(1, &b, &rb).unwrap();
        let mut resumed = Journal::resume(&dir, "run-a", 1).unwrap();
        assert_eq!(resumed.take(1, &a).unwrap(), ra, "the results, bit for bit");
        // Another job under the same individual's id (other settings) is not matched.
        let other = ExploitJob {
            run_seed: 6,
            ..b.clone()
        };
        assert_eq!(resumed.take(1, &other), None);
        // Another run's journal, or another generation's, gives nothing.
        assert!(
            Journal::resume(&dir, "run-b", 1)
                .unwrap()
                .take(1, &a)
                .is_none()
        );
        let text = std::fs::read_to_string(dir.join(FILE_NAME)).unwrap();
        assert_eq!(text, "", "stale entries are dropped from the file");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_cut_last_line_is_dropped_and_a_corrupt_line_is_an_error_naming_it() {
        let dir = scratch("damage");
        let path = dir.join(FILE_NAME);
        let mut journal = Journal::fresh(&dir, "run").unwrap();
        let (a, b) = (job(3), job(4));
        journal.record(1, &a, &results(&a)).unwrap();
        journal.record(1, &b, &results(&b)).unwrap();
        let good = std::fs::read_to_string(&path).unwrap();
        let first_line = good.lines().next().unwrap().len() + 1;

        // The kill cut the second line short: the first stays, the second job reruns,
        // and the file no longer holds the fragment.
        std::fs::write(&path, &good[..good.len() - 40]).unwrap();
        let mut resumed = Journal::resume(&dir, "run", 1).unwrap();
        assert!(resumed.take(1, &a).is_some());
        assert!(resumed.take(1, &b).is_none());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), good[..first_line]);

        // A changed digit in a complete line is corruption, named with its line.
        let flipped = good.replacen("\"error\":", "\"error\":1", 1);
        std::fs::write(&path, &flipped).unwrap();
        let err = Journal::resume(&dir, "run", 1).err().unwrap().to_string();
        assert!(
            err.contains("jobs.journal.jsonl:1") && err.contains("checksum"),
            "{err}"
        );
        std::fs::write(&path, format!("not json\n{good}")).unwrap();
        let err = Journal::resume(&dir, "run", 1).err().unwrap().to_string();
        assert!(
            err.contains(":1: not JSON") && err.contains("delete it"),
            "{err}"
        );
        // The error changed nothing.
        assert!(
            std::fs::read_to_string(&path)
                .unwrap()
                .starts_with("not json")
        );

        // Cleared at the checkpoint: gone, and the next generation starts afresh.
        std::fs::write(&path, &good).unwrap();
        let mut resumed = Journal::resume(&dir, "run", 1).unwrap();
        resumed.clear(2).unwrap();
        assert!(!path.exists());
        assert!(resumed.take(1, &a).is_none());
        resumed.record(2, &a, &results(&a)).unwrap();
        assert_eq!(
            Journal::resume(&dir, "run", 2).unwrap().take(2, &a),
            Some(results(&a))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
