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
        "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 6000\n",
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
        &[
            "--workers",
            "1",
            "--tls-cert",
            &cert,
            "--tls-key",
            &key,
            "--health-listen",
            "127.0.0.1:0",
        ],
    );
    // Probes that cannot speak TLS get health, and nothing else, in plaintext (logged
    // before the main listener is).
    let health = master.wait_for("plaintext health listening", None)["fields"]["address"]
        .as_str()
        .unwrap()
        .to_string();
    let address = master.socket_address();
    let (serving, coordinator) = plaintext_health(&format!("http://{health}"));
    assert_eq!(
        serving,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
    assert!(
        coordinator.contains("Unimplemented") || coordinator.contains("not implemented"),
        "the health port serves the coordinator too: {coordinator}"
    );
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

/// The overall health status over plaintext, and what a Coordinator call there gets.
fn plaintext_health(url: &str) -> (i32, String) {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let channel = tonic::transport::Channel::from_shared(url.to_string())
            .unwrap()
            .connect()
            .await
            .unwrap();
        let status = tonic_health::pb::health_client::HealthClient::new(channel.clone())
            .check(tonic_health::pb::HealthCheckRequest {
                service: String::new(),
            })
            .await
            .unwrap()
            .into_inner()
            .status;
        let refused = eant_proto::v1::coordinator_client::CoordinatorClient::new(channel)
            .status(eant_proto::v1::StatusRequest::default())
            .await
            .map(|_| "answered".to_string())
            .unwrap_or_else(|e| format!("{:?}: {}", e.code(), e.message()));
        (status, refused)
    })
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
