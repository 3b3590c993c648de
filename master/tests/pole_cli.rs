//! The pole benchmarks from the command line, as the built binary: `run --task` through
//! the cluster and in process, `eval --task` on what a run found, `seeds`, and refusals.

use std::path::{Path, PathBuf};
use std::process::Output;

use eant_tests::cluster::Master;
use eant_tests::{generations_without_time, master, scratch};

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(out: Output) -> serde_json::Value {
    serde_json::from_slice(&ok(out).stdout).expect("one JSON object")
}

fn refused(out: Output) -> String {
    assert!(
        !out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-pole-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("the file exists")).unwrap()
}

fn run(task: &str, seed: &str, dir: &Path, extra: &[&str]) -> Output {
    let dir = dir.to_str().unwrap();
    // An ephemeral port, for runs on the cluster (ignored in process).
    let mut args = vec![
        "run",
        "--task",
        task,
        "--seed",
        seed,
        "--out",
        dir,
        "--listen",
        "127.0.0.1:0",
    ];
    args.extend_from_slice(extra);
    ok(master(&args))
}

#[test]
fn dpv_on_the_cluster_and_in_process_finds_the_same_solution_which_eval_confirms() {
    let (cluster, local) = (out_dir("dpv-cluster"), out_dir("dpv-local"));
    run("dpv", "2", &cluster, &["--threads", "2", "--workers", "2"]);
    run("dpv", "2", &local, &["--in-process", "--threads", "1"]);
    let summary = read_json(&cluster.join("summary.json"));
    assert_eq!(summary, read_json(&local.join("summary.json")));
    assert_eq!(
        generations_without_time(&cluster),
        generations_without_time(&local)
    );
    assert_eq!(summary["task"], "dpv");
    assert_eq!(summary["solved"], true);
    assert_eq!(summary["cart_friction"], false);
    let evaluations = summary["evaluations"].as_u64().unwrap();
    assert_eq!(
        summary["evaluations_neat_style"].as_u64(),
        Some(evaluations)
    );
    assert!(evaluations <= summary["evaluations_total"].as_u64().unwrap());
    let solution = cluster.join("solution.json");
    assert_eq!(
        std::fs::read(&solution).unwrap(),
        std::fs::read(local.join("solution.json")).unwrap()
    );
    let config = std::fs::read_to_string(cluster.join("config.toml")).unwrap();
    assert!(config.contains("task = \"dpv\""), "{config}");
    let eval = json(master(&[
        "eval",
        solution.to_str().unwrap(),
        "--task",
        "dpv",
        "--json",
    ]));
    assert_eq!(eval["steps"], 100_000);
    assert_eq!(eval["max_steps"], 100_000);
    assert_eq!(eval["fitness"].as_f64(), Some(100_000.0));
    assert_eq!(eval["solved"], true);
    assert!(
        eval.get("generalization").is_none(),
        "DPV has no generalisation test"
    );
}

#[test]
fn dpnv_reports_its_success_test_and_eval_reproduces_it() {
    let dir = out_dir("dpnv");
    let printed = run("dpnv", "3", &dir, &["--threads", "2"]);
    let summary = read_json(&dir.join("summary.json"));
    assert_eq!(summary["solved"], true, "{summary}");
    assert_eq!(summary["long_test_steps"], 100_000);
    let generalization = summary["generalization"].as_u64().unwrap();
    assert!(generalization >= 200, "{summary}");
    // The spec's protocol: one test per generation, of its best; DPNV counts to the end
    // of the solving generation, past the winner.
    assert_eq!(summary["success_test"], "generation");
    let evaluations = summary["evaluations"].as_u64().unwrap();
    assert_eq!(
        summary["evaluations_to_generation_end"].as_u64(),
        Some(evaluations)
    );
    assert_eq!(summary["evaluations_total"].as_u64(), Some(evaluations));
    let neat_style = summary["evaluations_neat_style"].as_u64().unwrap();
    assert!(neat_style <= summary["evaluations_to_iteration_end"].as_u64().unwrap());
    assert!(summary["evaluations_to_iteration_end"].as_u64().unwrap() <= evaluations);
    assert_eq!(summary["long_tests"], summary["generations"]);
    assert!(
        summary["long_tests"].as_u64().unwrap()
            >= summary["generalization_tests"].as_u64().unwrap()
    );
    assert!(summary["test_steps"].as_u64().unwrap() >= 100_000);
    let line = String::from_utf8(printed.stdout).unwrap();
    assert!(
        line.contains(&format!("after {evaluations} evaluations")),
        "{line}"
    );
    let solution = dir.join("solution.json");
    let eval = json(master(&[
        "eval",
        solution.to_str().unwrap(),
        "--task",
        "dpnv",
        "--json",
    ]));
    assert_eq!(eval["solved"], true);
    assert_eq!(eval["long_test_steps"], 100_000);
    assert_eq!(eval["generalization"].as_u64(), Some(generalization));
    assert!(eval["steps"].as_u64().unwrap() <= 1_000);
    let text = String::from_utf8(
        ok(master(&[
            "eval",
            solution.to_str().unwrap(),
            "--task",
            "dpnv",
        ]))
        .stdout,
    )
    .unwrap();
    assert!(
        text.contains(&format!("generalisation    {generalization} of 625")),
        "{text}"
    );
    // The friction switch is another task: the fitness changes.
    let rough = json(master(&[
        "eval",
        solution.to_str().unwrap(),
        "--task",
        "dpnv",
        "--setting",
        "cart_friction=true",
        "--json",
    ]));
    assert_eq!(rough["cart_friction"], true);
    assert_ne!(rough["fitness"], eval["fitness"]);
    let lines = generations_without_time(&dir);
    assert_eq!(lines.last().unwrap()["solved"], true);
    assert!(lines.iter().all(|l| l["champion_steps"].as_u64().is_some()));
}

#[test]
fn seeds_runs_each_seed_and_summarises_them() {
    let records = scratch("dpv-seeds.jsonl", "");
    let summary = json(master(&[
        "seeds",
        "--task",
        "dpv",
        "--seeds",
        "3",
        "--first",
        "4",
        "--json",
        "--jsonl",
        records.to_str().unwrap(),
    ]));
    assert_eq!(
        (summary["runs"].as_u64(), summary["solved"].as_u64()),
        (Some(3), Some(3))
    );
    let spread = &summary["evaluations"];
    let (min, max) = (
        spread["min"].as_f64().unwrap(),
        spread["max"].as_f64().unwrap(),
    );
    let (mean, median) = (
        spread["mean"].as_f64().unwrap(),
        spread["median"].as_f64().unwrap(),
    );
    assert!(
        min <= median && median <= max && min <= mean && mean <= max,
        "{spread}"
    );
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&records)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let seeds: Vec<u64> = lines.iter().map(|l| l["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [4, 5, 6]);
    let counts: Vec<f64> = lines
        .iter()
        .map(|l| l["evaluations"].as_f64().unwrap())
        .collect();
    assert_eq!(mean, counts.iter().sum::<f64>() / 3.0);
    // The same seed alone gives the same record: seeds do not leak into each other.
    let alone = scratch("dpv-seed5.jsonl", "");
    ok(master(&[
        "seeds",
        "--task",
        "dpv",
        "--seeds",
        "1",
        "--first",
        "5",
        "--jsonl",
        alone.to_str().unwrap(),
    ]));
    let line: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&alone).unwrap().trim()).unwrap();
    assert_eq!(line, lines[1]);
}

#[test]
fn pole_commands_refuse_bad_input_naming_it() {
    let servo_genome = String::from_utf8(master(&["genome", "minimal"]).stdout).unwrap();
    let file = scratch("servo-minimal.json", &servo_genome);
    let said = refused(master(&["eval", file.to_str().unwrap(), "--task", "dpv"]));
    assert!(
        said.contains("pole/dpv") && said.contains("6 inputs and 1 outputs"),
        "{said}"
    );
    let margin = scratch(
        "pole-margin.toml",
        "task = \"dpv\"\n[servo]\nfitness_margin = 0.03\n",
    );
    let dir = out_dir("refused");
    let said = refused(master(&[
        "run",
        "--config",
        margin.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]));
    assert!(
        said.contains("[servo]") && said.contains("another task") && said.contains("dpv"),
        "{said}"
    );
    let said = refused(master(&["seeds", "--task", "servo3", "--seeds", "1"]));
    assert!(said.contains("servo"), "{said}");
    // A task's own settings are its own: the servo task has no bias input, and the
    // pole tasks no pose set.
    let said = refused(master(&[
        "eval",
        file.to_str().unwrap(),
        "--setting",
        "bias_input=true",
    ]));
    assert!(
        said.contains("bias_input") && said.contains("servo"),
        "{said}"
    );
    let said = refused(master(&[
        "eval",
        file.to_str().unwrap(),
        "--task",
        "dpnv",
        "--setting",
        "fitness_set=extra2000",
    ]));
    assert!(
        said.contains("fitness_set") && said.contains("pole"),
        "{said}"
    );
    let said = refused(master(&["eval", file.to_str().unwrap(), "--setting", "x"]));
    assert!(said.contains("KEY=VALUE"), "{said}");
    let said = refused(master(&["run", "--task", "cartpole"]));
    assert!(said.contains("cartpole"), "{said}");
}

#[test]
fn a_killed_pole_run_resumes_to_the_same_solution_and_counts() {
    // From the self-loop start seed 54 solves DPNV in generation 8 (its committed record in
    // dpnv-self-loop.jsonl), so a kill after generation 0's checkpoint usually lands before
    // the solution; if the run got there first, the resume must still report it.
    let config = scratch(
        "dpnv-resume.toml",
        "task = \"dpnv\"\nseed = 54\ninitial_self_loop = true\n",
    );
    let reference = out_dir("dpnv-reference");
    ok(master(&[
        "run",
        "--config",
        config.to_str().unwrap(),
        "--out",
        reference.to_str().unwrap(),
        "--in-process",
    ]));
    let out = out_dir("dpnv-killed");
    let mut run = Master::start(&config, &out, &["--workers", "2", "--threads", "2"]);
    run.wait_for_checkpoint(1);
    run.kill();
    ok(master(&[
        "run",
        "--resume",
        out.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
    ]));
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary, read_json(&reference.join("summary.json")));
    assert_eq!(summary["solved_in_generation"], 8, "{summary}");
    assert_eq!(
        std::fs::read(out.join("solution.json")).unwrap(),
        std::fs::read(reference.join("solution.json")).unwrap()
    );
    assert_eq!(
        generations_without_time(&out),
        generations_without_time(&reference)
    );
}
