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
        err.contains("`not a url` is not a URL of the form http://HOST:PORT"),
        "{err}"
    );
}

#[test]
fn the_master_flag_is_required() {
    let out = worker(&[]);
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr).unwrap().contains("--master"));
}

/// Runs the worker, which must end by itself within `limit`: what it printed.
fn ends_within(args: &[&str], limit: std::time::Duration) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_eant-worker"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let started = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > limit {
            child.kill().unwrap();
            let out = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn an_address_without_a_scheme_is_an_error_at_once() {
    let out = ends_within(
        &["--master", "127.0.0.1:50051"],
        std::time::Duration::from_secs(10),
    );
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("did you mean http://127.0.0.1:50051?"),
        "{err}"
    );
}

#[test]
fn a_refused_master_is_retried_with_its_cause_until_the_connect_timeout() {
    // A port that was just free: nothing listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://localhost:{port}");
    let out = ends_within(
        &["--master", &url, "--connect-timeout", "2"],
        std::time::Duration::from_secs(30),
    );
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    let attempts = err
        .matches("cannot connect to the master; retrying")
        .count();
    assert!(attempts >= 2, "{err}");
    assert!(
        err.to_lowercase().contains("connection refused"),
        "the cause: {err}"
    );
    assert!(
        err.contains("--connect-timeout 2 s") && err.contains("attempts in"),
        "{err}"
    );
}
