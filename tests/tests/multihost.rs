//! The cluster across hosts: a master and two workers, each in a network namespace of its
//! own on a private bridge, the workers reaching the master by its address on that
//! network (there is no loopback path between namespaces). A full small run must give
//! the in-process run's champion, byte for byte, and `eant-master status` must answer
//! from another host. Namespaces need root and `ip`; elsewhere the test reports itself
//! as skipped, with the reason, in the harness's own words ("... skipped", "1 skipped"),
//! never as passed: this file has its own `main` (`harness = false`) for that, since the
//! standard harness knows no skip decided at run time.
//!
//! To rerun it alone: `cargo build -p eant-master -p eant-worker && cargo test -p
//! eant-tests --test multihost -- --nocapture` (as root).

use std::io::Write;

use eant_tests::cluster::{Master, Worker, in_process_champion, out_dir, worker_binary};
use eant_tests::{binary, netns, scratch};

const SMALL: &str = "generations = 3\nmax_population = 3\n[cmaes]\nmax_fevals = 300\n";
const TOKEN: &str = "multihost-test-token";

const NAME: &str = "a_master_and_two_workers_on_three_hosts_give_the_in_process_champion";

/// The one test, as the standard harness would report it, or skipped with its reason.
/// Takes the harness's `--list` and a name filter; other flags change nothing here.
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        if !args.iter().any(|a| a == "--ignored") {
            println!("{NAME}: test");
        }
        return;
    }
    let filter = args.iter().find(|a| !a.starts_with('-'));
    if filter.is_some_and(|f| !NAME.contains(f.as_str())) {
        println!("\nrunning 0 tests\n\ntest result: ok. 0 passed; 0 failed; 1 filtered out\n");
        return;
    }
    println!("\nrunning 1 test");
    if let Some(reason) = netns::unavailable() {
        println!("test {NAME} ... skipped: {reason}");
        println!("\ntest result: skipped. 0 passed; 0 failed; 1 skipped\n");
        let _ = std::io::stdout().flush();
        return;
    }
    // A failed assertion panics, and the process then ends non-zero as a failed test.
    a_master_and_two_workers_on_three_hosts_give_the_in_process_champion();
    println!("test {NAME} ... ok");
    println!("\ntest result: ok. 1 passed; 0 failed; 0 skipped\n");
}

fn a_master_and_two_workers_on_three_hosts_give_the_in_process_champion() {
    let config = scratch("multihost.toml", SMALL);
    let token = scratch("multihost.token", &format!("{TOKEN}\n"));
    let reference = in_process_champion(&config, "multihost-reference");

    let network = netns::Network::create(&["master", "worker1", "worker2"]);
    let master_ip = network.address(0);
    for host in 1..3 {
        let seen = network.addresses_seen_by(host);
        assert!(
            !seen.contains(&master_ip),
            "a worker host has the master's address: {seen}"
        );
    }
    let out = out_dir("multihost");
    let mut command = network.command(0, &binary("eant-master"));
    command.args([
        "run",
        "--workers",
        "0",
        "--listen",
        &format!("{master_ip}:0"),
    ]);
    command.args(["--token-file", token.to_str().unwrap()]);
    command.args(["--config", config.to_str().unwrap()]);
    command.args(["--out", out.to_str().unwrap()]);
    let master = Master::follow(command);
    let address = master.address();
    assert!(
        address.starts_with(&format!("http://{master_ip}:")),
        "{address}"
    );

    let mut workers: Vec<Worker> = (1..3)
        .map(|host| {
            let mut command = network.command(host, &worker_binary());
            command.args(["--token-file", token.to_str().unwrap()]);
            Worker::start(command, &address, &format!("worker{host}"))
        })
        .collect();
    // Each worker reached the master from its own host's address, in whichever order.
    let mut peers = std::collections::BTreeMap::new();
    while peers.len() < 2 {
        let joined = master.wait_for("worker joined", None);
        let fields = &joined["fields"];
        let name = fields["name"].as_str().unwrap_or_default().to_string();
        peers.insert(
            name,
            fields["peer"].as_str().unwrap_or_default().to_string(),
        );
    }
    for host in 1..3 {
        let name = format!("worker{host}");
        let peer = &peers[&name];
        assert!(
            peer.starts_with(&format!("{}:", network.address(host))),
            "{name} joined from {peer}"
        );
    }

    // Progress, asked from a worker's host as an operator would.
    master.wait_for("job dispatched", None);
    let status = network
        .command(1, &binary("eant-master"))
        .args(["status", "--master", &address, "--json"])
        .args(["--token-file", token.to_str().unwrap()])
        .output()
        .expect("status runs");
    let status_text = String::from_utf8_lossy(&status.stdout);
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let state: serde_json::Value = serde_json::from_str(&status_text).expect("status JSON");
    assert_eq!(
        state["workers"].as_array().map(Vec::len),
        Some(2),
        "{state}"
    );

    master.finish();
    for worker in &mut workers {
        assert!(worker.wait().unwrap().success(), "a worker failed");
    }
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference, "the champion across hosts");
}
