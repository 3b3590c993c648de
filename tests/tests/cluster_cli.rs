//! The cluster as real processes on loopback: one `eant-master --workers 0` and
//! `eant-worker` processes. The champion must be byte-identical to the in-process run's,
//! with two workers, and when a worker is killed in the middle of a job.

use eant_tests::cluster::{Master, in_process_champion, out_dir, start_worker};
use eant_tests::scratch;

const SMALL: &str = "generations = 3\nmax_population = 3\n[cmaes]\nmax_fevals = 300\n";

#[test]
fn two_worker_processes_give_the_in_process_champion() {
    let config = scratch("cluster-two.toml", SMALL);
    let reference = in_process_champion(&config, "reference-two");
    let out = out_dir("two-workers");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let mut workers = [
        start_worker(&address, "w1", &[]),
        start_worker(&address, "w2", &[]),
    ];
    master.finish();
    for worker in &mut workers {
        assert!(worker.wait().unwrap().success(), "a worker failed");
    }
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

#[test]
fn a_worker_killed_mid_job_loses_nothing() {
    // Long enough jobs (3 × 1000 evaluations) that the kill lands inside the first one.
    let config = scratch(
        "cluster-kill.toml",
        "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 1000\n",
    );
    let reference = in_process_champion(&config, "reference-kill");
    let out = out_dir("killed-worker");
    let master = Master::start(&config, &out, &["--lease-ttl-ms", "1500"]);
    let address = master.address();
    let mut victim = start_worker(&address, "victim", &[]);
    master.wait_for("worker joined", Some(("name", "victim")));
    master.wait_for("job dispatched", None);
    victim.kill().expect("SIGKILL");
    victim.wait().unwrap();
    let mut survivor = start_worker(&address, "survivor", &[]);
    master.wait_for("job re-queued", None);
    master.finish();
    assert!(survivor.wait().unwrap().success());
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

#[test]
fn a_terminated_master_ends_the_run_cleanly() {
    let config = scratch(
        "cluster-term.toml",
        "generations = 3\nmax_population = 2\n[cmaes]\nmax_fevals = 600\n",
    );
    let out = out_dir("terminated");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let mut worker = start_worker(&address, "w", &[]);
    master.wait_for("job dispatched", None);
    master.terminate();
    master.wait_for(
        "stop requested: ending the run after the last finished generation",
        None,
    );
    let status = master.exit_status();
    assert!(!status.success(), "an interrupted run is not a success");
    assert!(
        worker.wait().unwrap().success(),
        "the worker leaves cleanly"
    );
    assert!(out.join("config.toml").exists());
    let generations = std::fs::read_to_string(out.join("generations.jsonl")).unwrap();
    assert!(
        generations.is_empty(),
        "no generation had finished: {generations}"
    );
}

fn signal(child: &std::process::Child, signal: &str) {
    let status = std::process::Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
}

#[test]
fn a_paused_worker_dropped_as_lost_joins_again() {
    let config = scratch(
        "cluster-pause.toml",
        "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 1000\n",
    );
    let reference = in_process_champion(&config, "reference-pause");
    let out = out_dir("paused-worker");
    let master = Master::start(&config, &out, &["--lease-ttl-ms", "1000"]);
    let address = master.address();
    let mut worker = start_worker(&address, "sleeper", &[]);
    master.wait_for("job dispatched", None);
    signal(&worker, "-STOP");
    master.wait_for("worker lost", Some(("name", "sleeper")));
    signal(&worker, "-CONT");
    master.wait_for("worker joined", Some(("name", "sleeper")));
    master.finish();
    assert!(worker.wait().unwrap().success());
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}
