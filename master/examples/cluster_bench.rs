//! A generation's wall time with 1 and with 2 worker processes (each `--threads 1`), and
//! the master's own CPU share during the run. Runs the release binaries, so build them
//! first:
//!
//! ```sh
//! cargo build --release -p eant-master -p eant-worker
//! cargo run --release -p eant-master --example cluster_bench
//! ```
//!
//! The run: 4 generations (0–3, the last with about 17 jobs), up to 20 individuals,
//! 2,000 evaluations per optimisation. Prints one JSON line per worker count.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

const CONFIG: &str = "generations = 4\n[cmaes]\nmax_fevals = 2000\n";

fn binary(name: &str) -> PathBuf {
    let path = std::env::current_exe()
        .expect("the example's path")
        .parent()
        .and_then(Path::parent)
        .expect("target/release")
        .join(name);
    assert!(
        path.exists(),
        "{} is missing: cargo build --release -p eant-master -p eant-worker",
        path.display()
    );
    path
}

/// CPU seconds (user + system) a process has used, from /proc.
fn cpu_seconds(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn run(workers: usize, dir: &Path) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let config = dir.join("config-in.toml");
    std::fs::write(&config, CONFIG).unwrap();
    let out = dir.join("out");
    let started = Instant::now();
    let mut master = Command::new(binary("eant-master"))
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
        .stderr(Stdio::piped())
        .spawn()
        .expect("the master starts");
    let pid = master.id();
    let mut lines = BufReader::new(master.stderr.take().unwrap()).lines();
    let address = loop {
        let line = lines.next().expect("the master logs").unwrap();
        let Ok(event) = serde_json::from_str::<serde_json::Value>(&line) else {
            continue;
        };
        if event["fields"]["message"] == "master listening" {
            break format!("http://{}", event["fields"]["address"].as_str().unwrap());
        }
    };
    let mut children: Vec<_> = (0..workers)
        .map(|i| {
            Command::new(binary("eant-worker"))
                .args([
                    "--master",
                    &address,
                    "--threads",
                    "1",
                    "--name",
                    &format!("bench-{i}"),
                ])
                .stderr(Stdio::null())
                .spawn()
                .expect("a worker starts")
        })
        .collect();
    // Sample the master's CPU time just before it exits (the last "run finished" event).
    let mut master_cpu = 0.0;
    for line in lines.map_while(Result::ok) {
        if let Some(cpu) = cpu_seconds(pid) {
            master_cpu = cpu;
        }
        if line.contains("run finished") {
            break;
        }
    }
    assert!(master.wait().unwrap().success());
    let wall = started.elapsed().as_secs_f64();
    for child in &mut children {
        child.wait().unwrap();
    }
    let generations: Vec<serde_json::Value> =
        std::fs::read_to_string(out.join("generations.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
    let seconds = |g: usize| generations[g]["wall_seconds"].as_f64().unwrap();
    serde_json::json!({
        "workers": workers,
        "generation_3_seconds": seconds(3) - seconds(2),
        "generation_3_jobs": generations[3]["jobs"],
        "run_seconds": wall,
        "master_cpu_seconds": master_cpu,
        "master_cpu_share": master_cpu / wall,
        "best_error": generations[3]["best_error"],
    })
}

fn main() {
    let base = std::env::temp_dir().join(format!("eant-cluster-bench-{}", std::process::id()));
    let one = run(1, &base.join("one"));
    println!("{one}");
    let two = run(2, &base.join("two"));
    println!("{two}");
    let speedup = one["generation_3_seconds"].as_f64().unwrap()
        / two["generation_3_seconds"].as_f64().unwrap();
    println!("{{\"generation_3_speedup_1_to_2_workers\":{speedup:.3}}}");
    assert_eq!(
        one["best_error"], two["best_error"],
        "the same run either way"
    );
}
