//! The cluster as real processes on loopback: one `eant-master --workers 0` and
//! `eant-worker` processes. The champion must be byte-identical to the in-process run's,
//! with two workers, and when a worker is killed in the middle of a job.

mod support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use support::{master, scratch};

const SMALL: &str = "generations = 3\nmax_population = 3\n[cmaes]\nmax_fevals = 300\n";

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-cluster-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn worker_binary() -> PathBuf {
    // Built beside the master by `cargo test --workspace` (the worker has its own tests).
    Path::new(env!("CARGO_BIN_EXE_eant-master")).with_file_name("eant-worker")
}

/// The master's JSON log events, line by line, as they come.
struct Master {
    child: Child,
    events: mpsc::Receiver<serde_json::Value>,
}

impl Master {
    fn start(config: &Path, out: &Path, extra: &[&str]) -> Master {
        let mut child = Command::new(env!("CARGO_BIN_EXE_eant-master"))
            .args([
                "run",
                "--workers",
                "0",
                "--listen",
                "127.0.0.1:0",
                "--log-format",
                "json",
            ])
            .args([
                "--config",
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .expect("the master starts");
        let stderr = child.stderr.take().unwrap();
        let (sender, events) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Ok(event) = serde_json::from_str::<serde_json::Value>(&line)
                    && sender.send(event).is_err()
                {
                    break;
                }
            }
        });
        Master { child, events }
    }

    /// Waits for an event with this message (and, if given, this field value).
    fn wait_for(&self, message: &str, field: Option<(&str, &str)>) -> serde_json::Value {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let event = self
                .events
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no {message:?} event from the master"));
            let fields = &event["fields"];
            let matches = fields["message"] == message && field.is_none_or(|(k, v)| fields[k] == v);
            if matches {
                return event;
            }
        }
    }

    fn address(&self) -> String {
        let event = self.wait_for("master listening", None);
        format!("http://{}", event["fields"]["address"].as_str().unwrap())
    }

    fn finish(mut self) {
        let deadline = Instant::now() + Duration::from_secs(180);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                assert!(status.success(), "the master failed: {status}");
                return;
            }
            assert!(Instant::now() < deadline, "the master did not finish");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

fn start_worker(address: &str, name: &str) -> Child {
    Command::new(worker_binary())
        .args(["--master", address, "--threads", "1", "--name", name])
        .stderr(Stdio::null())
        .spawn()
        .expect("the worker starts")
}

fn in_process_champion(config: &Path, name: &str) -> String {
    let out = out_dir(name);
    let result = master(&[
        "run",
        "--in-process",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    std::fs::read_to_string(out.join("champion.json")).unwrap()
}

#[test]
fn two_worker_processes_give_the_in_process_champion() {
    let config = scratch("cluster-two.toml", SMALL);
    let reference = in_process_champion(&config, "reference-two");
    let out = out_dir("two-workers");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let mut workers = [start_worker(&address, "w1"), start_worker(&address, "w2")];
    master.finish();
    for worker in &mut workers {
        assert!(worker.wait().unwrap().success(), "a worker failed");
    }
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}

#[test]
fn a_worker_killed_mid_job_loses_nothing() {
    let config = scratch("cluster-kill.toml", SMALL);
    let reference = in_process_champion(&config, "reference-kill");
    let out = out_dir("killed-worker");
    let master = Master::start(&config, &out, &["--lease-ttl-ms", "1500"]);
    let address = master.address();
    let mut victim = start_worker(&address, "victim");
    master.wait_for("worker joined", Some(("name", "victim")));
    master.wait_for("job dispatched", None);
    victim.kill().expect("SIGKILL");
    victim.wait().unwrap();
    let mut survivor = start_worker(&address, "survivor");
    master.wait_for("job re-queued", None);
    master.finish();
    assert!(survivor.wait().unwrap().success());
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
}
