//! The cluster as real processes on loopback: one `eant-master --workers 0` and
//! `eant-worker` processes. The champion must be byte-identical to the in-process run's,
//! with two workers, and when a worker is killed in the middle of a job.

use std::process::Command;

use eant_common::simd::Kernel;
use eant_tests::cluster::{Master, in_process_champion, out_dir, start_worker};
use eant_tests::scratch;

const SMALL: &str = "generations = 3\nmax_population = 3\n[cmaes]\nmax_fevals = 300\n";

#[test]
fn two_worker_processes_give_the_in_process_champion() {
    let config = scratch("cluster-two.toml", SMALL);
    let reference = in_process_champion(&config, "reference-two");
    let champion = cluster_champion(&config, "two-workers", [("w1", &[]), ("w2", &[])]);
    assert_eq!(champion, reference);
}

/// The champion of a run on a master and two worker processes, each started with its
/// name and extra arguments.
fn cluster_champion(config: &std::path::Path, name: &str, workers: [(&str, &[&str]); 2]) -> String {
    let out = out_dir(name);
    let master = Master::start(config, &out, &[]);
    let address = master.address();
    let mut workers = workers.map(|(name, extra)| start_worker(&address, name, extra));
    master.finish();
    for worker in &mut workers {
        assert!(worker.wait().unwrap().success(), "a worker failed");
    }
    std::fs::read_to_string(out.join("champion.json")).unwrap()
}

/// The 6-DOF task on the cluster: worker processes build it from the master's words
/// (its fingerprint checked at registration) and give the in-process champion, on a
/// portable and an automatic kernel; generation 1's children start from their parent's
/// search distribution, which travels to the workers and back.
#[test]
fn servo6_on_two_worker_processes_gives_the_in_process_champion() {
    let config = scratch(
        "cluster-servo6.toml",
        "task = \"servo6\"\ngenerations = 2\nmax_population = 2\nruns_per_individual = 2\n\
         [cmaes]\nsigma0 = 0.01\nmax_fevals = 300\ninherit_search = true\n\
         [servo6]\nfitness_set = \"test\"\n",
    );
    let reference = in_process_champion(&config, "reference-servo6");
    let genome = eant_common::genome::Genome::from_json(&reference).unwrap();
    assert_eq!((genome.inputs(), genome.outputs()), (10, 6));
    assert!(
        genome.weights().iter().any(|&w| w != 0.0),
        "the search moved off the no-move start: {reference}"
    );
    let champion = cluster_champion(
        &config,
        "servo6-workers",
        [("portable", &["--kernel", "portable"]), ("auto", &[])],
    );
    assert_eq!(champion, reference);
}

/// Workers computing on different SIMD kernels (and the in-process run on the widest this
/// CPU has) give one champion: every kernel rounds alike, grown tanh neurons included.
#[test]
fn workers_on_different_kernels_give_the_in_process_champion() {
    let config = scratch("cluster-kernels.toml", SMALL);
    let reference = in_process_champion(&config, "reference-kernels");
    assert!(
        reference.contains("\"tanh\""),
        "the run grows tanh neurons: {reference}"
    );
    let second = if Kernel::Avx2.is_supported() {
        "avx2"
    } else {
        "portable"
    };
    let champion = cluster_champion(
        &config,
        "kernel-workers",
        [
            ("portable", &["--kernel", "portable"]),
            (second, &["--kernel", second]),
        ],
    );
    assert_eq!(champion, reference);
}

#[test]
fn a_kernel_that_is_not_one_or_that_the_cpu_lacks_is_refused() {
    let out = Command::new(eant_tests::cluster::worker_binary())
        .args(["--master", "http://127.0.0.1:1", "--kernel", "sse9"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("no kernel is named \"sse9\""), "{said}");
    if let Some(missing) = Kernel::CONCRETE.into_iter().find(|k| !k.is_supported()) {
        let out = Command::new(eant_tests::cluster::worker_binary())
            .args(["--master", "http://127.0.0.1:1", "--kernel", missing.name()])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let said = String::from_utf8_lossy(&out.stderr);
        assert!(said.contains("this CPU cannot run"), "{said}");
    }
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
    let stopped = master.wait_for("run stopped", None);
    assert!(
        stopped["fields"]["next"]
            .as_str()
            .is_some_and(|n| n.contains("no generation had finished")),
        "{stopped}"
    );
    let status = master.exit_status();
    // 128 + 15: a requested stop, neither a finished run (0) nor an error (1).
    assert_eq!(status.code(), Some(143), "{status}");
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
fn a_paused_worker_dropped_as_lost_stops_its_stale_job_and_joins_again() {
    let config = scratch(
        "cluster-pause.toml",
        "generations = 2\nmax_population = 2\n[cmaes]\nmax_fevals = 1000\n",
    );
    let reference = in_process_champion(&config, "reference-pause");
    let out = out_dir("paused-worker");
    let master = Master::start(&config, &out, &["--lease-ttl-ms", "1000"]);
    let address = master.address();
    let worker_log =
        std::env::temp_dir().join(format!("eant-cluster-{}-sleeper.log", std::process::id()));
    let mut command = std::process::Command::new(eant_tests::cluster::worker_binary());
    command
        .args(["--master", &address, "--threads", "1", "--name", "sleeper"])
        .stderr(std::fs::File::create(&worker_log).unwrap());
    let mut worker = eant_tests::cluster::Worker::from(command.spawn().unwrap());
    master.wait_for("job dispatched", None);
    signal(&worker, "-STOP");
    master.wait_for("worker lost", Some(("name", "sleeper")));
    signal(&worker, "-CONT");
    // It joins again, under a new id.
    let mut ignored = false;
    loop {
        let event = master.wait_until("the new registration", |f| {
            f["message"] == "completion ignored" || f["message"] == "worker joined"
        });
        let fields = &event["fields"];
        ignored |=
            fields["message"] == "completion ignored" && fields["outcome"] == "UnknownWorker";
        if fields["message"] == "worker joined" && fields["name"] == "sleeper" {
            break;
        }
    }
    master.finish();
    assert!(worker.wait().unwrap().success());
    // The job it held was re-queued when it was dropped: its first heartbeat after the
    // pause is answered NOT_FOUND and the worker stops that job within an iteration.
    // Only a result already on its way when the pause came could reach the master, and
    // that one is refused as the result of a worker the master no longer knows.
    let log = std::fs::read_to_string(&worker_log).unwrap();
    let cancelled = log.contains("jobs cancelled by the master");
    assert!(
        cancelled || ignored,
        "the stale job neither stopped nor had its result refused: {log}"
    );
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

#[test]
fn a_killed_master_resumed_on_its_address_gets_its_workers_back() {
    let config = scratch(
        "cluster-master-loss.toml",
        "generations = 3\nmax_population = 2\n[cmaes]\nmax_fevals = 8000\n",
    );
    let reference = in_process_champion(&config, "reference-master-loss");
    let out = out_dir("master-loss");
    let address = format!("127.0.0.1:{}", eant_tests::chaos::free_port());
    let url = format!("http://{address}");
    let config = config.to_str().unwrap();
    let out_str = out.to_str().unwrap();
    let mut first = Master::spawn(&[
        "run",
        "--listen",
        &address,
        "--workers",
        "0",
        "--config",
        config,
        "--out",
        out_str,
    ]);
    let mut workers = [start_worker(&url, "w1", &[]), start_worker(&url, "w2", &[])];
    first.wait_for_checkpoint(1);
    first.wait_for("job dispatched", None);
    first.kill();
    // The workers hold on, retrying, while no master answers.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    for worker in &mut workers {
        assert!(worker.try_wait().unwrap().is_none(), "a worker gave up");
    }
    let resumed = Master::spawn(&[
        "run",
        "--resume",
        out_str,
        "--listen",
        &address,
        "--workers",
        "0",
    ]);
    let started = resumed.wait_for("run started", None);
    assert_eq!(started["fields"]["resumed_at"], 1);
    // The same worker processes join the new master.
    let mut joined = std::collections::BTreeSet::new();
    while joined.len() < 2 {
        let event = resumed.wait_until("both workers joined", |f| f["message"] == "worker joined");
        joined.insert(event["fields"]["name"].as_str().unwrap().to_string());
    }
    assert_eq!(joined, ["w1", "w2"].map(String::from).into());
    resumed.finish();
    for worker in &mut workers {
        assert!(worker.wait().unwrap().success(), "a worker failed");
    }
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

/// What a service unit or a container sets: the worker's settings from its environment.
#[test]
fn a_worker_configured_by_its_environment_joins_and_bad_counts_are_refused() {
    let config = scratch(
        "cluster-env.toml",
        "generations = 1\nmax_population = 2\n[cmaes]\nmax_fevals = 60\n",
    );
    let out = out_dir("env-worker");
    let master = Master::start(&config, &out, &[]);
    let mut worker = eant_tests::cluster::Worker::from(
        std::process::Command::new(eant_tests::cluster::worker_binary())
            .env("EANT_MASTER", master.address())
            .env("EANT_WORKER_NAME", "from-env")
            .env("EANT_SLOTS", "2")
            .env("EANT_THREADS", "1")
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("the worker starts"),
    );
    let joined = master.wait_for("worker joined", Some(("name", "from-env")));
    assert_eq!(joined["fields"]["slots"], 2, "{joined}");
    master.finish();
    assert!(worker.wait().unwrap().success());

    for (variable, value) in [("EANT_SLOTS", "0"), ("EANT_THREADS", "0")] {
        let refused = std::process::Command::new(eant_tests::cluster::worker_binary())
            .env("EANT_MASTER", "http://127.0.0.1:9")
            .env(variable, value)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert!(!refused.status.success(), "{variable}={value} accepted");
        assert!(stderr.contains("0 is not in 1.."), "{variable}: {stderr}");
    }
}

/// Every event a worker logs once registered names the run, as its master's do: the
/// logs of many machines can be read together.
#[test]
fn a_workers_log_events_carry_the_run_id() {
    let config = scratch(
        "worker-run-id.toml",
        "generations = 1\nmax_population = 2\n",
    );
    let out = out_dir("worker-run-id");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let worker = Command::new(eant_tests::cluster::worker_binary())
        .args([
            "--master",
            &address,
            "--threads",
            "1",
            "--log-format",
            "json",
        ])
        .env("RUST_LOG", "debug")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the worker starts");
    let started = master.wait_for("run started", None);
    let run_id = started["fields"]["run_id"].as_str().unwrap().to_string();
    master.finish();
    let said = worker.wait_with_output().unwrap();
    assert!(said.status.success());
    let events: Vec<serde_json::Value> = String::from_utf8_lossy(&said.stderr)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|e: &serde_json::Value| e["target"] == "eant_worker")
        .collect();
    let registered = events
        .iter()
        .position(|e| e["fields"]["message"] == "registered")
        .expect("a registered event");
    let after = &events[registered..];
    assert!(after.len() >= 3, "{after:?}");
    for event in after {
        assert_eq!(event["fields"]["run_id"], run_id.as_str(), "{event}");
    }
    assert!(
        after
            .iter()
            .any(|e| e["fields"]["message"] == "job completed"),
        "{after:?}"
    );
}
