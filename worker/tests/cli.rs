//! `eant-worker` as the built binary: bad flags fail with one clear line.

use std::process::Command;

fn worker(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_eant-worker"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn a_malformed_master_url_is_refused_clearly() {
    let out = worker(&["--master", "not a url"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("not a url") && err.contains("not a valid URL"),
        "{err}"
    );
}

#[test]
fn the_master_flag_is_required() {
    let out = worker(&[]);
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("--master"));
}
