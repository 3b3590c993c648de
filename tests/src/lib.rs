//! Integration tests live in `tests/`; this library holds their shared helpers: the
//! workspace's built binaries, scratch files, (`cluster`) real master and worker
//! processes on loopback, (`http`) a plain HTTP client, (`netns`) hosts of a private network in namespaces, and
//! (`chaos`) the fault-injection driver with its binary.

pub mod chaos;
pub mod cluster;
pub mod http;
pub mod netns;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A binary of this workspace, built beside the test executables by `cargo test
/// --workspace` (`cargo test -p` of one package alone may find none, or a stale one).
pub fn binary(name: &str) -> PathBuf {
    let test_exe = std::env::current_exe().expect("the test's own path");
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let path = test_exe
        .parent()
        .and_then(Path::parent)
        .expect("tests run from target/<profile>/deps")
        .join(name);
    assert!(
        path.exists(),
        "{} is not built: run `cargo test --workspace`",
        path.display()
    );
    path
}

/// Runs `eant-master` with `args` to its end.
pub fn master(args: &[&str]) -> Output {
    Command::new(binary("eant-master"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Writes `contents` to a file in a folder of this test process's own.
pub fn scratch(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write");
    path
}

/// A run directory's `generations.jsonl`, each line without its wall-clock field (which
/// must be a time ≥ 0): what two runs of the same settings must agree on.
pub fn generations_without_time(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("generations.jsonl"))
        .expect("generations.jsonl")
        .lines()
        .map(|line| {
            let mut value: serde_json::Value =
                serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"));
            assert!(value["wall_seconds"].as_f64().unwrap() >= 0.0, "{line}");
            value.as_object_mut().unwrap().remove("wall_seconds");
            value.as_object_mut().unwrap().remove("generation_seconds");
            value
        })
        .collect()
}
