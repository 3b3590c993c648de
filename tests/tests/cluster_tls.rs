//! TLS between master and workers, with the committed test certificates in
//! `tests/fixtures/tls` (see `generate.sh` there): a worker that trusts the master's CA
//! does the work, and the champion is still the in-process one; a worker that trusts
//! another CA, or speaks plaintext, is refused with an error saying so.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use eant_tests::cluster::{Master, in_process_champion, out_dir, start_worker, worker_binary};
use eant_tests::{master, scratch};

fn fixture(name: &str) -> String {
    let path: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "..",
        "tests",
        "fixtures",
        "tls",
        name,
    ]
    .iter()
    .collect();
    path.to_str().unwrap().to_string()
}

/// Runs a worker to its end and returns whether it succeeded and what it said.
fn worker_outcome(master: &str, extra: &[&str]) -> (bool, String) {
    let mut child = Command::new(worker_binary())
        .args(["--master", master, "--threads", "1", "--name", "outsider"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the worker runs");
    let deadline = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            panic!("the worker kept trying instead of giving up");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = child.wait_with_output().unwrap();
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn workers_over_tls_give_the_in_process_champion_and_strangers_are_refused() {
    let config = scratch(
        "cluster-tls.toml",
        "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 300\n",
    );
    let reference = in_process_champion(&config, "reference-tls");
    let out = out_dir("tls");
    let (cert, key, ca) = (
        fixture("server.pem"),
        fixture("server.key"),
        fixture("ca.pem"),
    );
    // One embedded worker (over the internal loopback listener) and one external worker.
    let master = Master::start(
        &config,
        &out,
        &["--workers", "1", "--tls-cert", &cert, "--tls-key", &key],
    );
    let address = master.socket_address();
    let https = format!("https://{address}");
    master.wait_for("worker joined", Some(("name", "embedded-0")));

    let (ok, said) = worker_outcome(&https, &["--tls-ca", &fixture("other-ca.pem")]);
    assert!(!ok, "a worker trusting another CA must not join");
    assert!(said.contains("TLS handshake"), "{said}");
    let (ok, said) = worker_outcome(&https, &[]);
    assert!(!ok && said.contains("--tls-ca"), "{said}");
    let (ok, said) = worker_outcome(&format!("http://{address}"), &[]);
    assert!(
        !ok && said.contains("https://"),
        "a plaintext worker must not join: {said}"
    );

    let status = master_status(&https, &ca);
    assert!(status.contains("embedded-0"), "{status}");

    let mut worker = start_worker(&https, "tls-worker", &["--tls-ca", &ca]);
    master.wait_for("worker joined", Some(("name", "tls-worker")));
    master.finish();
    assert!(worker.wait().unwrap().success(), "the TLS worker failed");
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

fn master_status(url: &str, ca: &str) -> String {
    let output = master(&["status", "--master", url, "--tls-ca", ca, "--json"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn half_a_tls_identity_or_a_wrong_file_is_refused_at_start() {
    let out = out_dir("tls-bad");
    let output = master(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--tls-cert",
        &fixture("server.pem"),
    ]);
    let said = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && said.contains("--tls-key"),
        "{said}"
    );
    let output = master(&[
        "run",
        "--out",
        out.to_str().unwrap(),
        "--tls-cert",
        &fixture("server.key"),
        "--tls-key",
        &fixture("server.key"),
    ]);
    let said = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && said.contains("TLS certificate") && said.contains("server.key"),
        "{said}"
    );
    assert!(!out.join("config.toml").exists(), "nothing is written");
}
