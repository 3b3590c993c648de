//! Small real pole runs for the tools' tests, made once per test process by running the
//! binary: a few seconds in all.

// Each test file that includes this module uses a part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use eant_tests::{master, scratch};

/// The runs, each of seed 1 in process.
pub struct PoleRuns {
    /// DPV with 100 evaluations a job: unsolved in generations 0 and 1, solved in 2.
    pub dpv: PathBuf,
    /// The single pole, 30 evaluations a job: solved in generation 0.
    pub sp: PathBuf,
    /// DPNV, its preset from the self-loop start (the labelled variant's, which has memory
    /// from the start): solved in generation 0 by its success test.
    pub dpnv: PathBuf,
}

fn run(name: &str, config: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-pole-runs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let config = scratch(&format!("pole-runs-{name}.toml"), config);
    let said = master(&[
        "run",
        "--config",
        config.to_str().unwrap(),
        "--seed",
        "1",
        "--generations",
        "4",
        "--in-process",
        "--threads",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        said.status.success(),
        "{}",
        String::from_utf8_lossy(&said.stderr)
    );
    dir
}

/// The runs, made by the first test that asks.
pub fn pole_runs() -> &'static PoleRuns {
    static RUNS: OnceLock<PoleRuns> = OnceLock::new();
    RUNS.get_or_init(|| PoleRuns {
        dpv: run("dpv", "task = \"dpv\"\n[cmaes]\nmax_fevals = 100\n"),
        sp: run("sp", "task = \"sp\"\n[cmaes]\nmax_fevals = 30\n"),
        dpnv: run("dpnv", "task = \"dpnv\"\ninitial_self_loop = true\n"),
    })
}

/// A run's generations.jsonl, parsed.
pub fn lines(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("generations.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A run's summary.json, parsed.
pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The directory's name, as rows and legends show it.
pub fn name(dir: &Path) -> &str {
    dir.file_name().unwrap().to_str().unwrap()
}
