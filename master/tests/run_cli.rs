//! `eant-master run`, as the built binary: its outputs, their determinism across thread
//! counts, and refusals of bad settings.

use std::path::{Path, PathBuf};

use eant_tests::{generations_without_time, master, scratch};

/// A small, fast run: three generations, tiny budgets.
const SMALL: &str = "generations = 3\nmax_population = 3\n[cmaes]\nmax_fevals = 120\n";

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eant-master-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A small run on `threads` threads: by default one embedded worker per thread on a
/// loopback ephemeral port; `extra` adds flags (e.g. `--in-process`).
fn run_small(name: &str, threads: &str, extra: &[&str]) -> PathBuf {
    run_config(name, SMALL, threads, extra)
}

/// A run of the settings `toml`, checked as `run_small` says.
fn run_config(name: &str, toml: &str, threads: &str, extra: &[&str]) -> PathBuf {
    let config = scratch(&format!("{name}.toml"), toml);
    let out = out_dir(name);
    let mut args = vec![
        "run",
        "--config",
        config.to_str().unwrap(),
        "--seed",
        "4",
        "--threads",
        threads,
        "--out",
        out.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
        "--log-format",
        "json",
    ];
    args.extend_from_slice(extra);
    let result = std::process::Command::new(eant_tests::binary("eant-master"))
        .args(&args)
        .env("RUST_LOG", eant_tests::cluster::JOB_EVENTS)
        .output()
        .expect("the master runs");
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    // The person who started the run is told how its champion generalises, and where
    // its results are.
    let told = String::from_utf8(result.stdout).unwrap();
    assert!(
        told.contains("held-out poses") && told.contains(&format!("results in {}", out.display())),
        "{told}"
    );
    // And the run drew its own Figure 3.
    assert!(told.contains("fitness.svg"), "{told}");
    let figure = std::fs::read_to_string(out.join("fitness.svg")).unwrap();
    assert!(
        figure.contains("servo3: error on the 937 paper poses, 1 run (")
            && figure.contains("Image Jacobian ("),
        "{figure}"
    );
    let log = String::from_utf8(result.stderr).unwrap();
    let events: Vec<serde_json::Value> = log
        .lines()
        .map(|line| serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}")))
        .collect();
    let with_message = |message: &str| -> Vec<&serde_json::Value> {
        events
            .iter()
            .map(|event| &event["fields"])
            .filter(|fields| fields["message"] == message)
            .collect()
    };
    let run_id = &with_message("run started")[0]["run_id"];
    assert!(run_id.is_string(), "{log}");
    let generations = with_message("generation finished");
    let expected: usize = toml
        .lines()
        .find_map(|line| line.strip_prefix("generations = "))
        .map_or(3, |n| n.parse().unwrap());
    assert_eq!(
        generations.len(),
        expected,
        "one log event per generation:\n{log}"
    );
    for (n, event) in generations.iter().enumerate() {
        assert_eq!(&event["run_id"], run_id);
        assert_eq!(event["generation"], n);
    }
    assert_eq!(&with_message("run finished")[0]["run_id"], run_id);
    // On the cluster, every job event names its run, generation, job and worker.
    let in_process = extra.contains(&"--in-process");
    for message in ["job dispatched", "job completed"] {
        let jobs = with_message(message);
        assert_eq!(jobs.is_empty(), in_process, "{message}:\n{log}");
        for event in jobs {
            assert_eq!(&event["run_id"], run_id);
            for field in ["generation", "job", "worker", "individual"] {
                assert!(event[field].is_u64(), "{message} lacks {field}: {event}");
            }
        }
    }
    out
}

#[test]
fn a_run_writes_its_outputs_and_repeats_exactly_on_any_thread_count() {
    // In process on 1 and 4 threads, and on the cluster with 1 and 2 embedded workers.
    let one = run_small("one-thread", "1", &["--in-process"]);
    let four = run_small("four-threads", "4", &["--in-process"]);
    let one_worker = run_small("one-worker", "1", &[]);
    let two_workers = run_small("two-workers", "2", &[]);
    let lines = generations_without_time(&one);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["generation"], 0);
    let champion = std::fs::read_to_string(one.join("champion.json")).unwrap();
    for other in [&four, &one_worker, &two_workers] {
        assert_eq!(
            lines,
            generations_without_time(other),
            "{}",
            other.display()
        );
        let theirs = std::fs::read_to_string(other.join("champion.json")).unwrap();
        assert_eq!(champion, theirs, "{}", other.display());
    }
    // The effective config records the command line's seed over the file's settings.
    let config = std::fs::read_to_string(one.join("config.toml")).unwrap();
    assert!(
        config.contains("seed = 4") && config.contains("max_fevals = 120"),
        "{config}"
    );

    // The champion is a genome `eval` accepts, with the error the run reported.
    let eval = master(&[
        "eval",
        one.join("champion.json").to_str().unwrap(),
        "--json",
    ]);
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let said: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let best = lines.last().unwrap()["best_error"].as_f64().unwrap();
    let error = said["error"].as_f64().unwrap();
    // One network, one e: the fitness, the champion's score and eval agree to the bit.
    let champion = lines.last().unwrap()["champion_error"].as_f64().unwrap();
    assert_eq!((best, error), (champion, champion));
    // champion.json's sibling says what it is: its e on both pose sets, by name, its
    // generation, seed, run and settings.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("champion.meta.json")).unwrap())
            .unwrap();
    let last = lines.last().unwrap();
    assert_eq!(meta["error"]["paper937"], last["champion_error"], "{meta}");
    assert_eq!(
        meta["error"]["extra2000"], last["champion_heldout_error"],
        "{meta}"
    );
    assert_eq!(meta["fitted_on"], "paper937", "{meta}");
    assert_eq!(
        (meta["seed"].as_u64(), &meta["generation"]),
        (Some(4), &last["generation"])
    );
    assert!(
        meta["run_id"]
            .as_str()
            .is_some_and(|r| r.starts_with("run-")),
        "{meta}"
    );
    assert_eq!(
        meta["settings_fingerprint"].as_str().map(str::len),
        Some(16),
        "{meta}"
    );
    // wall_seconds counts from the start; generation_seconds is each generation's own.
    let raw: Vec<serde_json::Value> = std::fs::read_to_string(one.join("generations.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let own: f64 = raw
        .iter()
        .map(|l| l["generation_seconds"].as_f64().unwrap())
        .sum();
    let total = raw.last().unwrap()["wall_seconds"].as_f64().unwrap();
    assert!((own - total).abs() < 0.01, "{own} vs {total}");
    assert!(
        (error - best).abs() <= 1e-9 * best,
        "eval {error} vs run {best}"
    );
    assert!(best < 2721.0, "the run improved on no move: {best}");

    // Each generation's champion is scored on the held-out poses too; the last one is
    // the champion file's, as `eval --setting fitness_set=extra2000` finds it.
    let heldout = master(&[
        "eval",
        one.join("champion.json").to_str().unwrap(),
        "--setting",
        "fitness_set=extra2000",
        "--json",
    ]);
    let said: serde_json::Value = serde_json::from_slice(&heldout.stdout).unwrap();
    let reported = lines.last().unwrap()["champion_heldout_error"].as_f64();
    assert_eq!(reported, said["error"].as_f64(), "{said}");
    assert!(
        lines
            .iter()
            .all(|l| l["champion_heldout_error"].as_f64() > Some(0.0)),
        "{lines:?}"
    );

    // A second run into the same directory is refused rather than overwriting it.
    let again = master(&[
        "run",
        "--in-process",
        "--out",
        one.to_str().unwrap(),
        "--generations",
        "1",
    ]);
    assert!(!again.status.success());
    let err = String::from_utf8(again.stderr).unwrap();
    assert!(
        err.contains("is a run folder with 3 finished generations"),
        "{err}"
    );
}

/// `eval`'s error of a run's champion on one pose set.
fn champion_error(run: &Path, set: &str) -> f64 {
    let eval = master(&[
        "eval",
        run.join("champion.json").to_str().unwrap(),
        "--setting",
        &format!("fitness_set={set}"),
        "--json",
    ]);
    let said: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    said["error"].as_f64().unwrap()
}

#[test]
fn the_beyond_paper_keys_reach_the_workers_and_the_training_set_is_fitted() {
    // Fitted on the 2000 training poses with a 0.03 mm margin, with its own σ₀ for
    // children and a budget of 8 evaluations a weight (240 for the minimal 30 weights,
    // over max_fevals = 120).
    let beyond = format!(
        "{SMALL}child_sigma0 = 0.02\nfevals_per_weight = 8\n\
         [servo]\nfitness_set = \"extra2000\"\nfitness_margin = 0.03\n"
    );
    let cluster = run_config("beyond-cluster", &beyond, "2", &[]);
    let in_process = run_config("beyond-in-process", &beyond, "1", &["--in-process"]);
    let lines = generations_without_time(&cluster);
    assert_eq!(lines, generations_without_time(&in_process));
    // The fitness is on the training poses, with a margin: champion_error is the
    // champion's e there, best_error its stricter objective; the held-out error is on
    // the paper's 937.
    let last = lines.last().unwrap();
    let best = last["best_error"].as_f64().unwrap();
    let error = last["champion_error"].as_f64().unwrap();
    let heldout = last["champion_heldout_error"].as_f64().unwrap();
    assert_eq!(champion_error(&cluster, "extra2000"), error);
    // best_error comes from the fast path, champion_error from the normative one; they
    // agree to 1e-9 relative, not to the bit.
    assert!(
        best >= error * (1.0 - 1e-12),
        "the margin never lowers e: {best} vs {error}"
    );
    assert_eq!(champion_error(&cluster, "paper937"), heldout);
    // Generation 0: 3 runs of whole iterations of λ = 4 + ⌊3 ln 30⌋ = 14 within 240
    // evaluations, plus each run's start (120 alone would allow 8 iterations, not 17).
    let lambda = 4 + (3.0 * 30f64.ln()).floor() as u64;
    assert_eq!(
        lines[0]["generation_fevals"],
        3 * ((240 / lambda) * lambda + 1),
        "{:?}",
        lines[0]
    );
    let config = std::fs::read_to_string(cluster.join("config.toml")).unwrap();
    for key in [
        "fitness_set = \"extra2000\"",
        "fitness_margin = 0.03",
        "child_sigma0 = 0.02",
        "fevals_per_weight = 8",
    ] {
        assert!(config.contains(key), "{key} in {config}");
    }
    // The child σ₀ is used: without it, the children's runs (generation 1 on) differ.
    let plain = run_config(
        "beyond-plain",
        &beyond.replace("child_sigma0 = 0.02\n", ""),
        "1",
        &["--in-process"],
    );
    let plain_lines = generations_without_time(&plain);
    assert_eq!(plain_lines[0], lines[0]);
    assert_ne!(plain_lines[1..], lines[1..]);
    // The margin is used: without it, generation 0 is fitted to another objective.
    let spec = run_config(
        "beyond-no-margin",
        &beyond.replace("fitness_margin = 0.03\n", ""),
        "1",
        &["--in-process"],
    );
    let spec_first = &generations_without_time(&spec)[0];
    assert_ne!(spec_first["best_error"], lines[0]["best_error"]);
    // Without a margin the objective is e itself (fast and normative path: to 1e-12).
    let (objective, e) = (
        spec_first["best_error"].as_f64().unwrap(),
        spec_first["champion_error"].as_f64().unwrap(),
    );
    assert!((objective - e).abs() <= 1e-12 * e, "{objective} vs {e}");
}

#[test]
fn bad_settings_are_refused_naming_the_key() {
    let cases = [
        ("unknown.toml", "seed = 1\npopulation = 20\n", "population"),
        (
            "rate.toml",
            "structural_mutation_rate = 1.5\n",
            "structural_mutation_rate",
        ),
        (
            "runs.toml",
            "runs_per_individual = 0\n",
            "runs_per_individual",
        ),
    ];
    for (name, text, key) in cases {
        let config = scratch(name, text);
        let out = out_dir(name);
        let result = master(&[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!result.status.success(), "{name} was accepted");
        let err = String::from_utf8(result.stderr).unwrap();
        assert!(err.contains(key) && err.contains(name), "{name}: {err}");
        assert!(
            !out.join("generations.jsonl").exists(),
            "{name} started a run"
        );
    }
    let zero = master(&[
        "run",
        "--generations",
        "0",
        "--out",
        out_dir("zero").to_str().unwrap(),
    ]);
    assert!(!zero.status.success());
    assert!(
        String::from_utf8(zero.stderr)
            .unwrap()
            .contains("generations")
    );
}

/// A traced fixed-topology run writes its best so far at each budget to `trace.jsonl`,
/// the same on the cluster as in process; its last point is the champion, and every
/// point's errors are its weights' e on both pose sets.
#[test]
fn a_traced_run_writes_its_best_so_far_at_every_budget() {
    let traced = "generations = 1\ninitial_hidden = 2\nruns_per_individual = 1\n\
                  trace_runs = true\n[cmaes]\nmax_fevals = 2100\n[servo]\nfitness_set = \"extra2000\"\n";
    let cluster = run_config("traced-cluster", traced, "2", &[]);
    let in_process = run_config("traced-in-process", traced, "1", &["--in-process"]);
    let read = |dir: &Path| std::fs::read_to_string(dir.join("trace.jsonl")).unwrap();
    assert_eq!(read(&cluster), read(&in_process));
    let points: Vec<serde_json::Value> = read(&cluster)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    let fevals: Vec<u64> = points
        .iter()
        .map(|p| p["fevals"].as_u64().unwrap())
        .collect();
    let last = generations_without_time(&cluster).pop().unwrap();
    // Budgets 1,000 and 2,000 (whole iterations after the start), then the run's end.
    assert_eq!(fevals.len(), 3, "{points:?}");
    assert!(fevals[0] <= 1_001 && fevals[1] <= 2_001 && fevals[1] > 1_001);
    assert_eq!(fevals[2], last["fevals"].as_u64().unwrap());
    let end = &points[2];
    assert_eq!(end["error"], last["champion_error"]);
    assert_eq!(end["heldout_error"], last["champion_heldout_error"]);
    for p in &points {
        assert_eq!(
            (p["generation"].as_u64(), p["run"].as_u64()),
            (Some(0), Some(0))
        );
        assert_eq!(p["weights"].as_array().unwrap().len(), 3 * 3 + 2 * 11);
        // No margin: the objective is e itself (fast and normative path, to 1e-12).
        let (objective, e) = (
            p["objective"].as_f64().unwrap(),
            p["error"].as_f64().unwrap(),
        );
        assert!((objective - e).abs() <= 1e-12 * e, "{p}");
    }
    let errors: Vec<f64> = points
        .iter()
        .map(|p| p["error"].as_f64().unwrap())
        .collect();
    assert!(errors[1] < errors[0], "{errors:?}");
    // Without the key, no trace.
    let plain = run_config(
        "untraced",
        &traced.replace("trace_runs = true\n", ""),
        "1",
        &["--in-process"],
    );
    assert!(!plain.join("trace.jsonl").exists());
    assert_eq!(
        generations_without_time(&plain),
        generations_without_time(&cluster)
    );
}

/// A run that cannot listen (its port is taken) fails before it touches its run folder,
/// so the same command on a free port then starts there as if nothing had happened.
#[test]
fn a_run_that_cannot_listen_leaves_no_run_folder() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().to_string();
    let config = scratch("cannot-listen.toml", SMALL);
    let out = out_dir("cannot-listen");
    let run = |listen: &str| {
        master(&[
            "run",
            "--config",
            config.to_str().unwrap(),
            "--generations",
            "1",
            "--listen",
            listen,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let refused = run(&port);
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(
        said.contains("cannot listen on") && said.contains(&port),
        "{said}"
    );
    assert!(!said.contains("run started"), "{said}");
    assert!(!out.exists(), "the failed start left {}", out.display());
    let out_of_range = run("127.0.0.1:99999");
    let said = String::from_utf8_lossy(&out_of_range.stderr);
    assert!(
        !out_of_range.status.success() && said.contains("0 to 65535"),
        "{said}"
    );
    // A host name is resolved (here to loopback).
    let started = run("localhost:0");
    assert!(
        started.status.success(),
        "{}",
        String::from_utf8_lossy(&started.stderr)
    );
    assert!(out.join("champion.json").exists());
}

/// A folder whose run stopped before generation 0 finished: every tool says the same of
/// it, and a new run may start there, since nothing would be lost.
#[test]
fn every_tool_agrees_on_what_a_run_folder_holds() {
    let out = out_dir("one-notion");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("config.toml"), SMALL).unwrap();
    std::fs::write(out.join("generations.jsonl"), "").unwrap();
    let dir = out.to_str().unwrap();
    let words = "is a run folder with no finished generation";
    let said = |output: std::process::Output| {
        assert!(!output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let resumed = said(master(&["run", "--in-process", "--resume", dir]));
    assert!(
        resumed.contains(words) && resumed.contains("--out"),
        "{resumed}"
    );
    let table = said(master(&["table", dir]));
    assert!(table.contains(words), "{table}");
    let plot_out = out.with_extension("svg");
    let plot = said(master(&["plot", dir, "--out", plot_out.to_str().unwrap()]));
    assert!(plot.contains(words), "{plot}");

    let config = scratch("one-notion.toml", SMALL);
    let config = config.to_str().unwrap();
    let args = [
        "run",
        "--in-process",
        "--config",
        config,
        "--generations",
        "1",
        "--out",
        dir,
    ];
    let started = master(&args);
    assert!(
        started.status.success(),
        "{}",
        String::from_utf8_lossy(&started.stderr)
    );
    // Now it holds a generation: a new run there needs --overwrite, and all agree again.
    let again = said(master(&args));
    let words = "is a run folder with 1 finished generation and a checkpoint";
    assert!(
        again.contains(words) && again.contains("--resume") && again.contains("--overwrite"),
        "{again}"
    );
    let foreign = out_dir("one-notion-foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let foreign = foreign.to_str().unwrap();
    for output in [
        master(&["table", foreign]),
        master(&["run", "--in-process", "--resume", foreign]),
        master(&["run", "--in-process", "--config", config, "--out", foreign]),
    ] {
        let said = said(output);
        assert!(
            said.contains("is not a run folder: it has no config.toml"),
            "{said}"
        );
    }
}

/// Without a terminal, progress comes as `progress` events with the numbers a bar would
/// show: ended of total (runs in process, jobs on the cluster), evaluations, their rate
/// and the time left; no bar's drawing reaches the log.
#[test]
fn progress_is_a_log_event_when_no_terminal_is_there() {
    let config = scratch("progress.toml", SMALL);
    for (mode, unit) in [("--in-process", "runs"), ("--listen", "jobs")] {
        let out = out_dir(&format!("progress-{unit}"));
        let mut args = vec![
            "run",
            "--config",
            config.to_str().unwrap(),
            "--generations",
            "1",
        ];
        args.extend(["--out", out.to_str().unwrap(), "--log-format", "json"]);
        args.extend(["--progress-every", "0", mode]);
        if mode == "--listen" {
            args.push("127.0.0.1:0");
        }
        let said = master(&args);
        let stderr = String::from_utf8_lossy(&said.stderr).into_owned();
        assert!(said.status.success(), "{stderr}");
        assert!(
            !stderr.contains('\r'),
            "a bar was drawn into the log: {stderr}"
        );
        let events: Vec<serde_json::Value> = stderr
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter(|e| e["fields"]["message"] == "progress")
            .map(|e| e["fields"].clone())
            .collect();
        assert!(!events.is_empty(), "{stderr}");
        let last = events.last().unwrap();
        assert_eq!(last["unit"], unit, "{last}");
        assert_eq!(last["ended"], last["total"], "{last}");
        assert!(last["fevals"].as_u64() > Some(0), "{last}");
        assert!(last["evals_per_second"].as_f64() > Some(0.0), "{last}");
        assert_eq!(last["eta_seconds"].as_f64(), Some(0.0), "{last}");
        let ended: Vec<u64> = events.iter().filter_map(|e| e["ended"].as_u64()).collect();
        assert!(ended.windows(2).all(|w| w[0] < w[1]), "{ended:?}");
    }
}
