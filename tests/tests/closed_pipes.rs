//! A reader that goes away (`| head -2`, a log collector or ssh session that dies) stops
//! nothing: the run and the worker drop the output nobody reads, finish with the champion
//! they would have found, and exit as they would have; the run folder's `log.jsonl` and a
//! worker's `--log-file` keep every event.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use eant_tests::cluster::{Master, in_process_champion, out_dir, worker_binary};
use eant_tests::{binary, scratch};

const SMALL: &str = "generations = 2\nmax_population = 3\n[cmaes]\nmax_fevals = 300\n";

/// Starts `command` with standard output and standard error on one pipe, as `2>&1 |`
/// does, reads `lines` lines of it and closes it, as `head` does.
fn spawn_then_close_after(mut command: Command, lines: usize) -> Child {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    let mut child = command
        .stdout(writer.try_clone().expect("the pipe's writer"))
        .stderr(writer)
        .stdin(Stdio::null())
        .spawn()
        .expect("the process starts");
    // The command holds the parent's copies of the writer until it is dropped.
    drop(command);
    let mut reader = BufReader::new(reader);
    for _ in 0..lines {
        let mut line = String::new();
        reader.read_line(&mut line).expect("a line");
        assert!(
            !line.is_empty(),
            "the process said fewer than {lines} lines"
        );
    }
    drop(reader);
    let _ = child.stdin.take();
    child
}

fn wait(child: &mut Child, what: &str) -> ExitStatus {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what} hung after its reader went away");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn events(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|line| serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}")))
        .collect()
}

fn count(events: &[serde_json::Value], message: &str) -> usize {
    events
        .iter()
        .filter(|e| e["fields"]["message"] == message)
        .count()
}

#[test]
fn a_run_whose_log_pipe_closes_finishes_with_its_champion_and_logs_to_its_folder() {
    let config = scratch("closed-pipe-run.toml", SMALL);
    let reference = in_process_champion(&config, "closed-pipe-reference");
    let out = out_dir("closed-pipe-run");
    let mut command = Command::new(binary("eant-master"));
    command.args([
        "run",
        "--listen",
        "127.0.0.1:0",
        "--workers",
        "2",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let mut master = spawn_then_close_after(command, 2);
    let status = wait(&mut master, "the master");
    assert!(status.success(), "{status}");
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
    let logged = events(&out.join("log.jsonl"));
    assert_eq!(count(&logged, "master listening"), 1, "{logged:?}");
    assert_eq!(count(&logged, "run started"), 1);
    assert_eq!(count(&logged, "generation finished"), 2);
    assert_eq!(count(&logged, "run finished"), 1);
}

/// The folder's log is the run's `--log-format json` events, line for line.
#[test]
fn the_run_folders_log_holds_the_events_of_json_logging() {
    let config = scratch("folder-log.toml", SMALL);
    let out = out_dir("folder-log");
    let said = Command::new(binary("eant-master"))
        .args(["run", "--in-process", "--log-format", "json", "--config"])
        .args([config.as_os_str(), "--out".as_ref(), out.as_os_str()])
        .output()
        .expect("the master runs");
    assert!(said.status.success());
    // Each of the two is stamped as it is written: the same events, microseconds apart.
    let untimed = |text: &str| -> Vec<serde_json::Value> {
        text.lines()
            .map(|line| {
                let mut event: serde_json::Value = serde_json::from_str(line).unwrap();
                assert!(event["timestamp"].is_string(), "{line}");
                event.as_object_mut().unwrap().remove("timestamp");
                event
            })
            .collect()
    };
    let logged = std::fs::read_to_string(out.join("log.jsonl")).unwrap();
    assert_eq!(
        untimed(&logged),
        untimed(&String::from_utf8(said.stderr).unwrap())
    );
    assert_eq!(
        count(&events(&out.join("log.jsonl")), "generation finished"),
        2
    );
    // A resumed run appends to it.
    let resumed = Command::new(binary("eant-master"))
        .args(["run", "--in-process", "--generations", "3", "--resume"])
        .arg(&out)
        .output()
        .expect("the master runs");
    assert!(resumed.status.success());
    let after = events(&out.join("log.jsonl"));
    assert_eq!(count(&after, "run started"), 2);
    assert_eq!(count(&after, "generation finished"), 3);
}

#[test]
fn a_worker_whose_log_pipe_closes_serves_on_and_its_log_file_has_every_event() {
    let config = scratch("closed-pipe-worker.toml", SMALL);
    let reference = in_process_champion(&config, "closed-pipe-worker-reference");
    let out = out_dir("closed-pipe-worker");
    let master = Master::start(&config, &out, &[]);
    let address = master.address();
    let log_file = out_dir("closed-pipe-worker-log");
    let mut command = Command::new(worker_binary());
    command
        .args(["--master", &address, "--threads", "1", "--log-file"])
        .arg(&log_file)
        // Job events are debug-level.
        .env("RUST_LOG", "info,eant_worker=debug");
    let mut worker = spawn_then_close_after(command, 1);
    master.finish();
    let status = wait(&mut worker, "the worker");
    assert!(status.success(), "{status}");
    let champion = std::fs::read_to_string(out.join("champion.json")).unwrap();
    assert_eq!(champion, reference);
    let logged = events(&log_file);
    assert_eq!(count(&logged, "registered"), 1, "{logged:?}");
    assert!(count(&logged, "job completed") >= 2, "{logged:?}");
    assert_eq!(count(&logged, "deregistered"), 1, "{logged:?}");
}

/// A worker that cannot reach its master says so and exits 1, pipe or no pipe; never a
/// panic's 101.
#[test]
fn a_worker_that_cannot_reach_its_master_exits_1_with_its_pipe_closed() {
    let run = |close: bool| {
        let mut command = Command::new(worker_binary());
        command.args(["--master", "http://127.0.0.1:1", "--connect-timeout", "1"]);
        if close {
            let mut worker = spawn_then_close_after(command, 1);
            wait(&mut worker, "the worker")
        } else {
            let mut worker = command
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let mut said = String::new();
            worker
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut said)
                .unwrap();
            assert!(said.contains("127.0.0.1:1"), "{said}");
            wait(&mut worker, "the worker")
        }
    };
    assert_eq!(run(false).code(), Some(1));
    assert_eq!(run(true).code(), Some(1));
}
