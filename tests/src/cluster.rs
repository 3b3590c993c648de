//! Real master and worker processes on loopback, for the cluster tests.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::{binary, master};

/// The log filter that shows every job event.
pub const JOB_EVENTS: &str = "info,eant_master=debug";

pub fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-cluster-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

pub fn worker_binary() -> PathBuf {
    binary("eant-worker")
}

/// The master's JSON log events, line by line, as they come.
pub struct Master {
    child: Child,
    events: mpsc::Receiver<serde_json::Value>,
}

impl Master {
    pub fn start(config: &Path, out: &Path, extra: &[&str]) -> Master {
        // External workers only, unless the test says how many embedded ones it wants.
        let workers: &[&str] = if extra.contains(&"--workers") {
            &[]
        } else {
            &["--workers", "0"]
        };
        let mut args = vec!["run", "--listen", "127.0.0.1:0"];
        args.extend_from_slice(workers);
        args.extend(["--config", config.to_str().unwrap()]);
        args.extend(["--out", out.to_str().unwrap()]);
        args.extend_from_slice(extra);
        Master::spawn(&args)
    }

    /// `eant-master` with `args` as they are (plus JSON logs), followed event by event.
    pub fn spawn(args: &[&str]) -> Master {
        let mut command = Command::new(binary("eant-master"));
        command.args(args);
        Master::follow(command)
    }

    /// Runs `command` (an `eant-master` one, however it is wrapped) with JSON logs, and
    /// follows its events.
    pub fn follow(mut command: Command) -> Master {
        let mut child = command
            .args(["--log-format", "json"])
            // Job events are debug-level; the tests follow them.
            .env("RUST_LOG", JOB_EVENTS)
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
    pub fn wait_for(&self, message: &str, field: Option<(&str, &str)>) -> serde_json::Value {
        self.wait_until(&format!("{message:?}"), |fields| {
            fields["message"] == message && field.is_none_or(|(k, v)| fields[k] == v)
        })
    }

    /// Waits for an event whose fields satisfy `wanted`.
    pub fn wait_until(
        &self,
        what: &str,
        wanted: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let deadline = Instant::now() + Duration::from_secs(180);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let event = self
                .events
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("no event from the master: {what}"));
            if wanted(&event["fields"]) {
                return event;
            }
        }
    }

    /// Waits until the checkpoint after `finished` generations is on disk.
    pub fn wait_for_checkpoint(&self, finished: u64) {
        self.wait_until(&format!("checkpoint {finished}"), |fields| {
            fields["message"] == "checkpoint written" && fields["generation"] == finished
        });
    }

    /// SIGKILL, as a crash or the OOM killer would; waits for the process to end.
    pub fn kill(&mut self) {
        self.child.kill().expect("SIGKILL");
        self.child.wait().expect("the killed master is reaped");
    }

    pub fn address(&self) -> String {
        format!("http://{}", self.socket_address())
    }

    /// `host:port` as the master reports it once it listens.
    pub fn socket_address(&self) -> String {
        let event = self.wait_for("master listening", None);
        event["fields"]["address"].as_str().unwrap().to_string()
    }

    /// Sends SIGTERM, as a service manager would.
    pub fn terminate(&self) {
        self.signal("-TERM");
    }

    /// Sends SIGINT, as Ctrl-C on a terminal would.
    pub fn interrupt(&self) {
        self.signal("-INT");
    }

    fn signal(&self, which: &str) {
        let status = Command::new("kill")
            .args([which, &self.child.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(status.success());
    }

    /// Waits (at most a minute) for the master to exit.
    pub fn exit_status(mut self) -> std::process::ExitStatus {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < deadline, "the master did not exit");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn finish(mut self) {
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

/// A failed test must not leave its master running (it holds the test's output pipes).
impl Drop for Master {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A worker process, killed when dropped: workers wait for a lost master for ever, so a
/// failed test must not leave one behind.
pub struct Worker(Child);

impl std::ops::Deref for Worker {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Worker {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub fn start_worker(address: &str, name: &str, extra: &[&str]) -> Worker {
    let mut command = Command::new(worker_binary());
    command.args(extra);
    Worker::start(command, address, name)
}

impl From<Child> for Worker {
    fn from(child: Child) -> Worker {
        Worker(child)
    }
}

impl Worker {
    /// Runs `command` (an `eant-worker` one, however it is wrapped) on one thread
    /// against the master at `address`.
    pub fn start(mut command: Command, address: &str, name: &str) -> Worker {
        command
            .args(["--master", address, "--threads", "1", "--name", name])
            .stderr(Stdio::null())
            .spawn()
            .map(Worker)
            .expect("the worker starts")
    }
}

pub fn in_process_champion(config: &Path, name: &str) -> String {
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
