//! The chaos driver: a master and N workers as real processes on loopback, and a seeded
//! schedule of faults against them — workers killed (SIGKILL) and restarted, workers
//! stalled (SIGSTOP past their lease, then SIGCONT), the master killed after a checkpoint
//! and started again with `--resume` on the same address. It counts what the master
//! reports (jobs re-queued, results ignored or rejected) and checks the champion against
//! an undisturbed run's, byte for byte.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to run and how hard to shake it.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Seeds the fault schedule (not the run: the run's seed is in its config).
    pub seed: u64,
    pub config: PathBuf,
    pub workers: usize,
    pub lease_ttl: Duration,
    /// Mean time between two worker faults.
    pub fault_interval: Duration,
    /// Master kills, each after a distinct generation's checkpoint, each resumed.
    pub master_kills: usize,
    /// The run's generations (to place the master kills inside the run).
    pub generations: u32,
    /// The run's directory; logs go to its `logs/`.
    pub out: PathBuf,
    /// Where `eant-master` and `eant-worker` are.
    pub bin_dir: PathBuf,
    /// The longest the run may take: faults that come faster than jobs finish would
    /// otherwise keep it going for ever.
    pub deadline: Duration,
}

/// What happened, by the driver's count and by the master's log.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Faults injected, by kind.
    pub faults: BTreeMap<&'static str, usize>,
    /// Master processes started (1 + the resumes).
    pub master_starts: usize,
    /// "job re-queued" events: leases that expired or were given back.
    pub jobs_requeued: usize,
    /// "job given up" events (attempts exhausted).
    pub jobs_given_up: usize,
    /// Late or stale completions the master ignored.
    pub results_ignored: usize,
    /// Completions that failed the master's verification.
    pub results_rejected: usize,
    /// Workers the master dropped as silent.
    pub workers_lost: usize,
    pub seconds: f64,
}

impl Report {
    pub fn faults_total(&self) -> usize {
        self.faults.values().sum()
    }
}

/// A child process that is killed when dropped, so that a failing run (a panic) leaves
/// no master or worker behind.
#[derive(Debug)]
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A master's JSON log events, and its raw lines copied to a log file.
struct MasterProcess {
    child: Proc,
    events: mpsc::Receiver<serde_json::Value>,
}

fn start_master(plan: &Plan, port: u16, resume: bool, log: &Path) -> MasterProcess {
    let address = format!("127.0.0.1:{port}");
    let mut command = Command::new(plan.bin_dir.join("eant-master"));
    command.args(["run", "--listen", &address, "--workers", "0"]);
    command.args(["--log-format", "json", "--max-attempts", "1000"]);
    let ttl = plan.lease_ttl.as_millis().to_string();
    command.args(["--lease-ttl-ms", &ttl]);
    if resume {
        command.args(["--resume", plan.out.to_str().unwrap()]);
    } else {
        command.args(["--config", plan.config.to_str().unwrap()]);
        command.args(["--out", plan.out.to_str().unwrap(), "--overwrite"]);
    }
    let mut child = command
        .env("RUST_LOG", crate::cluster::JOB_EVENTS)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the master starts");
    let stderr = child.stderr.take().unwrap();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .expect("the master's log opens");
    let (sender, events) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = writeln!(file, "{line}");
            if let Ok(event) = serde_json::from_str::<serde_json::Value>(&line) {
                let _ = sender.send(event);
            }
        }
    });
    MasterProcess {
        child: Proc(child),
        events,
    }
}

fn start_worker(plan: &Plan, port: u16, index: usize, log: &Path) -> Proc {
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .expect("a worker's log opens");
    Command::new(plan.bin_dir.join("eant-worker"))
        .args(["--master", &format!("http://127.0.0.1:{port}")])
        .args(["--threads", "1", "--name", &format!("chaos-{index}")])
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .map(Proc)
        .expect("the worker starts")
}

fn signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status();
}

/// A port that was free a moment ago: the master must come back on the same address.
pub fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    listener.local_addr().unwrap().port()
}

#[derive(Debug)]
enum Slot {
    Running(Proc),
    Paused(Proc, Instant),
    Dead(Instant),
}

/// Runs `plan` to the run's end and reports; panics if the master fails by itself.
pub fn run(plan: &Plan) -> Report {
    let started = Instant::now();
    let logs = plan.out.join("logs");
    let _ = std::fs::remove_dir_all(&plan.out);
    std::fs::create_dir_all(&logs).expect("the log directory");
    let mut rng = ChaCha8Rng::seed_from_u64(plan.seed);
    let port = free_port();
    let master_log = logs.join("master.log");
    let worker_log = |i: usize| logs.join(format!("worker-{i}.log"));
    let mut report = Report::default();

    // The master kills: after distinct generations' checkpoints, never the last two, so
    // that a whole generation is left to be killed in.
    let last_kill = plan.generations.saturating_sub(2).max(1) as u64;
    let mut kill_after: Vec<u64> = (1..=last_kill).collect();
    while kill_after.len() > plan.master_kills {
        kill_after.remove(rng.random_range(0..kill_after.len()));
    }
    let mut master_kill_at: Option<Instant> = None;
    let mut master_down_until: Option<Instant> = None;

    let mut master = Some(start_master(plan, port, false, &master_log));
    report.master_starts = 1;
    let mut workers: Vec<Slot> = (0..plan.workers)
        .map(|i| Slot::Running(start_worker(plan, port, i, &worker_log(i))))
        .collect();
    let ttl = plan.lease_ttl;
    let next_gap = |rng: &mut ChaCha8Rng| plan.fault_interval.mul_f64(rng.random_range(0.5..1.5));
    let mut next_fault = Instant::now() + next_gap(&mut rng);

    loop {
        let now = Instant::now();
        assert!(
            now.duration_since(started) < plan.deadline,
            "the run did not finish within {:?} ({report:?}); see {}",
            plan.deadline,
            logs.display()
        );
        if let Some(running) = &mut master {
            for event in running.events.try_iter() {
                let fields = &event["fields"];
                match fields["message"].as_str().unwrap_or("") {
                    "job re-queued" => report.jobs_requeued += 1,
                    "job given up: attempts exhausted, the individual gets no result" => {
                        report.jobs_given_up += 1
                    }
                    "completion ignored" => report.results_ignored += 1,
                    "result rejected" => report.results_rejected += 1,
                    "worker lost" => report.workers_lost += 1,
                    "checkpoint written" => {
                        let finished = fields["generation"].as_u64().unwrap_or(0);
                        if kill_after.first() == Some(&finished) {
                            kill_after.remove(0);
                            let delay = ttl.mul_f64(rng.random_range(0.0..2.0));
                            master_kill_at = Some(now + delay);
                        }
                    }
                    _ => {}
                }
            }
            if let Some(status) = running.child.0.try_wait().expect("the master's status") {
                assert!(
                    status.success(),
                    "the master failed by itself ({status}); see {}",
                    master_log.display()
                );
                break;
            }
            if master_kill_at.is_some_and(|at| now >= at) {
                master_kill_at = None;
                running.child.0.kill().expect("SIGKILL the master");
                running.child.0.wait().expect("reap the master");
                master = None;
                *report
                    .faults
                    .entry("master killed, then resumed")
                    .or_default() += 1;
                master_down_until = Some(now + ttl.mul_f64(rng.random_range(0.2..2.0)));
            }
        } else if master_down_until.is_some_and(|at| now >= at) {
            master_down_until = None;
            master = Some(start_master(plan, port, true, &master_log));
            report.master_starts += 1;
        }

        // Workers: bring back the dead and the paused when their time comes.
        for (i, slot) in workers.iter_mut().enumerate() {
            match slot {
                Slot::Dead(until) if now >= *until => {
                    *slot = Slot::Running(start_worker(plan, port, i, &worker_log(i)));
                }
                Slot::Paused(child, until) if now >= *until => {
                    signal(child.0.id(), "-CONT");
                    let Slot::Paused(child, _) = std::mem::replace(slot, Slot::Dead(now)) else {
                        unreachable!()
                    };
                    *slot = Slot::Running(child);
                }
                Slot::Running(child) => {
                    // A worker that exits by itself (its master gone for good) comes back.
                    if let Ok(Some(_)) = child.0.try_wait() {
                        *slot = Slot::Dead(now + ttl);
                    }
                }
                _ => {}
            }
        }
        if now >= next_fault {
            next_fault = now + next_gap(&mut rng);
            let victim = rng.random_range(0..workers.len());
            let kill = rng.random_bool(0.6);
            if let Slot::Running(child) = &mut workers[victim] {
                if kill {
                    child.0.kill().expect("SIGKILL a worker");
                    child.0.wait().expect("reap a worker");
                    let back = now + ttl.mul_f64(rng.random_range(0.0..2.0));
                    workers[victim] = Slot::Dead(back);
                    *report
                        .faults
                        .entry("worker killed, then restarted")
                        .or_default() += 1;
                } else {
                    signal(child.0.id(), "-STOP");
                    let until = now + ttl.mul_f64(rng.random_range(1.2..3.0));
                    let Slot::Running(child) =
                        std::mem::replace(&mut workers[victim], Slot::Dead(now))
                    else {
                        unreachable!()
                    };
                    workers[victim] = Slot::Paused(child, until);
                    *report
                        .faults
                        .entry("worker stalled past its lease")
                        .or_default() += 1;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }

    // The run is over: workers learn it and leave; any still around are stopped.
    let deadline = Instant::now() + Duration::from_secs(10);
    for slot in &mut workers {
        let child = match slot {
            Slot::Running(child) => child,
            Slot::Paused(child, _) => {
                signal(child.0.id(), "-CONT");
                child
            }
            Slot::Dead(_) => continue,
        };
        while Instant::now() < deadline && matches!(child.0.try_wait(), Ok(None)) {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    report.seconds = started.elapsed().as_secs_f64();
    report
}

/// The run's champion and its generations without their clock: what must not change.
pub fn outcome(dir: &Path) -> (String, Vec<serde_json::Value>) {
    let champion = std::fs::read_to_string(dir.join("champion.json")).expect("champion.json");
    let generations = crate::generations_without_time(dir);
    (champion, generations)
}

/// The undisturbed reference: the same config in process.
pub fn reference(bin_dir: &Path, config: &Path, out: &Path) -> (String, Vec<serde_json::Value>) {
    let _ = std::fs::remove_dir_all(out);
    let result = Command::new(bin_dir.join("eant-master"))
        .args(["run", "--in-process", "--config", config.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .expect("the reference run starts");
    assert!(
        result.status.success(),
        "the reference run failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    outcome(out)
}
