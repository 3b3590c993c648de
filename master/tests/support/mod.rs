//! Helpers shared by the tests that run the built `eant-master` binary.

pub mod cluster;

use std::path::PathBuf;
use std::process::{Command, Output};

pub fn master(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eant-master"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Writes `contents` to a file in a folder of this test process's own.
pub fn scratch(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-master-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write");
    path
}
