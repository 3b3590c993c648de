//! The published pole numbers (EXPERIMENTS.md, "Pole balancing") are kept honest by their
//! artefacts: each preset's 120 records (`experiments/results/pole/<preset>.jsonl`), the
//! summary its table quotes (`<preset>.summary.json`) and every solution genome
//! (`<preset>/<seed>.json`). These tests fail when the summary no longer follows from the
//! records, when a solution is missing or no longer passes its task's test with its
//! recorded score, or when the engine no longer reproduces a sample of the records.

use std::path::{Path, PathBuf};

use eant_tests::master;
use serde_json::Value;

/// Each published preset, and the `eval` flags that rebuild its task.
const PRESETS: [(&str, &[&str]); 8] = [
    ("dpv", &["--task", "dpv"]),
    ("dpnv", &["--task", "dpnv"]),
    (
        "dpnv-bias",
        &["--task", "dpnv", "--setting", "bias_input=true"],
    ),
    ("dpnv-self-loop", &["--task", "dpnv"]),
    (
        "dpnv-bias-self-loop",
        &["--task", "dpnv", "--setting", "bias_input=true"],
    ),
    ("dpnv-per-iteration", &["--task", "dpnv"]),
    (
        "dpv-robust",
        &["--task", "dpv", "--setting", "robust_success=12"],
    ),
    (
        "dpnv-robust",
        &["--task", "dpnv", "--setting", "robust_success=12"],
    ),
];

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn results() -> PathBuf {
    repository().join("experiments/results/pole")
}

fn records(preset: &str) -> Vec<Value> {
    let path = results().join(format!("{preset}.jsonl"));
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|line| serde_json::from_str(line).expect("a JSON record"))
        .collect()
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("JSON")
}

/// Median, mean and range as `seeds` computes them (the mean in the same f64 order).
fn spread(mut values: Vec<u64>) -> Value {
    values.sort_unstable();
    let n = values.len();
    let median = if n % 2 == 1 {
        values[n / 2] as f64
    } else {
        (values[n / 2 - 1] + values[n / 2]) as f64 / 2.0
    };
    serde_json::json!({
        "median": median,
        "mean": values.iter().sum::<u64>() as f64 / n as f64,
        "min": values[0],
        "max": values[n - 1],
    })
}

fn ok(out: std::process::Output) -> std::process::Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn the_published_pole_summaries_follow_from_the_committed_records() {
    for (preset, _) in PRESETS {
        let records = records(preset);
        let summary = read_json(&results().join(format!("{preset}.summary.json")));
        assert_eq!(
            summary["runs"].as_u64(),
            Some(records.len() as u64),
            "{preset}"
        );
        let solved: Vec<&Value> = records.iter().filter(|r| r["solved"] == true).collect();
        assert_eq!(
            summary["solved"].as_u64(),
            Some(solved.len() as u64),
            "{preset}"
        );
        for key in [
            "evaluations",
            "evaluations_neat_style",
            "evaluations_to_generation_end",
            "evaluations_total",
            "generalization",
            "solved_in_generation",
        ] {
            let values: Vec<u64> = solved.iter().filter_map(|r| r[key].as_u64()).collect();
            if values.is_empty() {
                assert!(summary[key].is_null(), "{preset}: {key}");
                continue;
            }
            assert_eq!(summary[key], spread(values), "{preset}: {key}");
        }
        for key in ["long_tests", "generalization_tests", "test_steps"] {
            let total: u64 = records.iter().map(|r| r[key].as_u64().unwrap()).sum();
            assert_eq!(summary[key].as_u64(), Some(total), "{preset}: {key}");
        }
        // Every solved seed's solution genome is committed beside its record.
        for r in &solved {
            let path = results().join(preset).join(format!("{}.json", r["seed"]));
            assert!(path.exists(), "{} is missing", path.display());
        }
    }
}

#[test]
fn committed_pole_solutions_pass_with_their_recorded_scores_and_records_reproduce() {
    for (preset, task) in PRESETS {
        let records = records(preset);
        // The robust variants' tests run 13 balances of 100,000 steps, and their DPV runs
        // go on past their first solver: a smaller sample keeps a debug build quick.
        let robust = preset.ends_with("-robust");
        // Every 20th solution (40th), through the task's own test (`eval`).
        for r in records.iter().step_by(if robust { 40 } else { 20 }) {
            let path = results().join(preset).join(format!("{}.json", r["seed"]));
            let mut args = vec!["eval", path.to_str().unwrap(), "--json"];
            args.extend_from_slice(task);
            let eval: Value = serde_json::from_slice(&ok(master(&args)).stdout).unwrap();
            assert_eq!(eval["solved"], true, "{preset} seed {}", r["seed"]);
            assert_eq!(
                eval["error"], r["solution_error"],
                "{preset} seed {}",
                r["seed"]
            );
            assert_eq!(
                eval["generalization"], r["generalization"],
                "{preset} seed {}",
                r["seed"]
            );
            assert_eq!(
                eval["long_test_steps"], r["long_test_steps"],
                "{preset} seed {}",
                r["seed"]
            );
        }
        // Two seeds rerun from their preset give their records and solutions: the cheapest,
        // and the cheapest solved after a restart or a structural change (generation ≥ 2),
        // so that a debug build reruns them in seconds (a robust variant: the cheapest).
        let cost = |r: &&Value| r["evaluations"].as_u64().unwrap_or(u64::MAX);
        let later = |r: &&Value| r["solved_in_generation"].as_u64().is_some_and(|g| g >= 2);
        let cheapest = records.iter().min_by_key(cost).unwrap();
        let cheapest_later = records.iter().filter(later).min_by_key(cost).unwrap();
        let reruns = if robust {
            vec![cheapest]
        } else {
            vec![cheapest, cheapest_later]
        };
        for record in reruns {
            let seed = record["seed"].as_u64().unwrap().to_string();
            let dir = std::env::temp_dir().join(format!(
                "eant-pole-records-{}-{preset}-{seed}",
                std::process::id()
            ));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            let (jsonl, solutions) = (dir.join("records.jsonl"), dir.join("solutions"));
            let config = repository().join(format!("experiments/{preset}.toml"));
            ok(master(&[
                "seeds",
                "--config",
                config.to_str().unwrap(),
                "--first",
                &seed,
                "--seeds",
                "1",
                "--jsonl",
                jsonl.to_str().unwrap(),
                "--solutions",
                solutions.to_str().unwrap(),
            ]));
            let rerun: Value =
                serde_json::from_str(std::fs::read_to_string(&jsonl).unwrap().trim()).unwrap();
            assert_eq!(
                &rerun, record,
                "{preset} seed {seed}: the engine no longer gives its record"
            );
            let name = format!("{seed}.json");
            assert_eq!(
                std::fs::read(solutions.join(&name)).unwrap(),
                std::fs::read(results().join(preset).join(&name)).unwrap(),
                "{preset} seed {seed}: another solution"
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}

/// A DPV solution that balances 100,000 steps only from the exact standard start (seed 1's
/// topples from 8 of the 12 nudged starts, experiments/results/pole/robustness.json) is
/// solved under the spec's protocol and not under `robust_success`; a sturdy one is
/// solved under both; a count beyond the 12 nudged starts, or on the single pole, is
/// refused by name.
#[test]
fn robust_success_refuses_a_solution_a_nudge_topples() {
    let solved = |seed: u64, robust: &[&str]| -> bool {
        let path = results().join(format!("dpv/{seed}.json"));
        let mut args = vec!["eval", path.to_str().unwrap(), "--json", "--task", "dpv"];
        args.extend_from_slice(robust);
        let eval: Value = serde_json::from_slice(&ok(master(&args)).stdout).unwrap();
        assert_eq!(eval["steps"], 100_000, "seed {seed}");
        eval["solved"].as_bool().unwrap()
    };
    let robust = ["--setting", "robust_success=12"];
    assert!(solved(1, &[]));
    assert!(!solved(1, &robust));
    assert!(solved(2, &[]));
    assert!(solved(2, &robust));
    let path = results().join("dpv/2.json");
    for (task, count) in [("dpv", "robust_success=13"), ("sp", "robust_success=1")] {
        let out = master(&[
            "eval",
            path.to_str().unwrap(),
            "--task",
            task,
            "--setting",
            count,
        ]);
        assert!(!out.status.success());
        let said = String::from_utf8_lossy(&out.stderr);
        assert!(said.contains("pole.robust_success"), "{said}");
    }
}
