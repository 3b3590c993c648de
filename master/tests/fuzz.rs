//! Seeded structured-random fuzzing of what the master takes from outside: genome
//! documents (the JSON parser and every encoding rule), checkpoint documents, and job
//! results (the verification behind `Complete`). Every input must be answered with a
//! value or an error — never a panic — and a verdict the input's construction predicts.
//!
//! CI runs a fixed number of inputs; the long run of RELIABILITY.md sets a duration:
//!   EANT_FUZZ_SECONDS=600 cargo test --release -p eant-master --test fuzz -- --nocapture

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use eant_common::config::{CmaesConfig, RunConfig};
use eant_common::exploit::ExploitJob;
use eant_common::explore::Exploration;
use eant_common::genome::{Genome, MAX_GENES};
use eant_common::network::CompiledNetwork;
use eant_common::task::{QuadraticTask, Task};
use eant_master::coordinator::CoordinatorService;
use eant_master::coordinator::hub::{Hub, HubSettings};
use eant_master::outputs::checkpoint::Checkpoint;
use eant_proto::PROTOCOL_VERSION;
use eant_proto::convert::{genome_from_wire, genome_to_wire, job_from_wire, result_to_wire};
use eant_proto::v1::{self, coordinator_server::Coordinator};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tonic::Request;

/// Inputs per target in CI, or a duration per target from the environment.
enum Budget {
    Inputs(u64),
    Time(Duration),
}

impl Budget {
    fn spent(&self, inputs: u64, started: Instant) -> bool {
        match *self {
            Budget::Inputs(max) => inputs >= max,
            Budget::Time(max) => started.elapsed() >= max,
        }
    }
}

fn budget(ci_inputs: u64) -> Budget {
    match std::env::var("EANT_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
    {
        Some(seconds) => Budget::Time(Duration::from_secs_f64(seconds)),
        None => Budget::Inputs(ci_inputs),
    }
}

/// Calls `one` with a fresh input number until the budget is spent; returns the count.
fn drive(name: &str, budget: Budget, mut one: impl FnMut(u64)) -> u64 {
    let started = Instant::now();
    let mut n = 0;
    while !budget.spent(n, started) {
        one(n);
        n += 1;
    }
    println!(
        "fuzz {name}: {n} inputs in {:.1} s, no crash",
        started.elapsed().as_secs_f64()
    );
    n
}

const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "null",
    "true",
    "-",
    "0",
    "1e999",
    "-1e999",
    "NaN",
    "18446744073709551616",
    "-0.0",
    "4294967296",
    "\"neuron\"",
    "\"input\"",
    "\"forward\"",
    "\"recurrent\"",
    "\"bias\"",
    "\"id\"",
    "\"inputs\"",
    "\"activation\"",
    "\"tanh\"",
    "\"weight\"",
    "\"format\"",
    "\"eant-genome/1\"",
    "\"genes\"",
    "\"outputs\"",
    "\u{fffd}",
];

/// A few random edits of `text`: bytes changed, spans cut or doubled, tokens dropped in.
fn mutate_text(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for _ in 0..rng.random_range(1..6) {
        let at = rng.random_range(0..=bytes.len());
        match rng.random_range(0..5) {
            0 if at < bytes.len() => bytes[at] = rng.random_range(0..=255u8),
            1 => {
                let end = (at + rng.random_range(0..40)).min(bytes.len());
                bytes.drain(at..end);
            }
            2 => {
                let end = (at + rng.random_range(0..60)).min(bytes.len());
                let span = bytes[at..end].to_vec();
                bytes.splice(at..at, span);
            }
            _ => {
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                bytes.splice(at..at, token.bytes());
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// A few edits of a genome document's structure: a number replaced, genes dropped,
/// doubled or swapped. The JSON stays well-formed, so the encoding rules decide.
fn mutate_genes(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut doc: serde_json::Value = serde_json::from_str(text).expect("a seed is JSON");
    let genes = doc["genes"].as_array_mut().expect("a seed has genes");
    for _ in 0..rng.random_range(1..3) {
        let i = rng.random_range(0..genes.len());
        let j = rng.random_range(0..genes.len());
        match rng.random_range(0..5) {
            0 => drop(genes.remove(i)),
            1 => genes.insert(i, genes[j].clone()),
            2 => genes.swap(i, j),
            3 => genes[i]["weight"] = rng.random_range(-5.0..5.0).into(),
            _ => {
                // The gene's own number: a neuron's id or arity, an input, a jumper's source.
                if let Some(object) = genes[i].as_object_mut() {
                    for (key, value) in object.iter_mut() {
                        if key == "weight" {
                            continue;
                        }
                        let small = rng.random_range(0..14u64);
                        match value {
                            serde_json::Value::Object(neuron) => {
                                let field = ["id", "inputs"][rng.random_range(0..2)];
                                neuron.insert(field.into(), small.into());
                            }
                            other => *other = small.into(),
                        }
                    }
                }
            }
        }
        if genes.is_empty() {
            break;
        }
    }
    doc.to_string()
}

/// A genome document of random genes, most of them breaking some rule.
fn random_genome_document(rng: &mut ChaCha8Rng) -> String {
    let inputs = rng.random_range(0..5);
    let outputs = rng.random_range(0..4);
    let genes: Vec<serde_json::Value> = (0..rng.random_range(0..14))
        .map(|_| {
            let weight = match rng.random_range(0..6) {
                0 => serde_json::json!(1e308 * 10.0_f64.powi(rng.random_range(0..3))),
                1 => serde_json::json!("NaN"),
                _ => serde_json::json!(rng.random_range(-2.0..2.0)),
            };
            let small = |rng: &mut ChaCha8Rng| rng.random_range(0..8u64);
            let activation = ["linear", "tanh", "sigmoid", "relu"][rng.random_range(0..4)];
            let kind = match rng.random_range(0..6) {
                0 => serde_json::json!({"neuron": {"id": small(rng), "inputs": small(rng),
                    "activation": activation}}),
                1 => serde_json::json!({"input": small(rng)}),
                2 => serde_json::json!({"forward": small(rng)}),
                3 => serde_json::json!({"recurrent": small(rng)}),
                4 => serde_json::json!({"bias": {}}),
                _ => serde_json::json!({"neuron": small(rng), "input": small(rng)}),
            };
            let mut gene = kind;
            gene["weight"] = weight;
            gene
        })
        .collect();
    serde_json::json!({"format": "eant-genome/1", "inputs": inputs, "outputs": outputs,
        "genes": genes})
    .to_string()
}

fn seed_genomes() -> Vec<String> {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/results");
    let mut corpus: Vec<String> = std::fs::read_dir(results)
        .unwrap()
        .filter_map(|e| {
            let path = e.unwrap().path();
            let text = std::fs::read_to_string(&path).ok()?;
            Genome::from_json(&text).ok().map(|_| text)
        })
        .collect();
    corpus.push(Genome::minimal(3, 2).unwrap().to_json());
    assert!(
        corpus.len() >= 3,
        "the seed corpus is the published champions"
    );
    corpus
}

/// What an accepted genome must be: valid by every rule, compilable, and its document
/// must read back as the same genome.
fn check_accepted_genome(genome: &Genome) {
    Genome::new(genome.inputs(), genome.outputs(), genome.genes().to_vec())
        .expect("an accepted genome passes validation again");
    assert!(genome.weights().iter().all(|w| w.is_finite()));
    assert_eq!(Genome::from_json(&genome.to_json()).unwrap(), *genome);
    assert_eq!(
        CompiledNetwork::new(genome).param_count(),
        genome.weight_count()
    );
}

fn no_panic<T>(what: &str, input: &str, f: impl FnOnce() -> T) -> T {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| panic!("{what} panicked on {input:?}"))
}

#[test]
fn genome_documents_are_parsed_or_refused_never_a_crash() {
    let corpus = seed_genomes();
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e6f6d65);
    let (mut accepted, mut refused) = (0u64, 0u64);
    let inputs = drive("genome JSON", budget(2500), |n| {
        let seed = &corpus[rng.random_range(0..corpus.len())];
        let text = match n % 3 {
            0 => random_genome_document(&mut rng),
            1 => mutate_text(seed, &mut rng),
            _ => mutate_genes(seed, &mut rng),
        };
        match no_panic("Genome::from_json", &text, || Genome::from_json(&text)) {
            Ok(genome) => {
                no_panic("an accepted genome's checks", &text, || {
                    check_accepted_genome(&genome)
                });
                accepted += 1;
            }
            Err(err) => {
                assert!(!err.to_string().is_empty());
                refused += 1;
            }
        }
    });
    println!("  {accepted} accepted, {refused} refused");
    assert_eq!(accepted + refused, inputs);
    // The generator reaches both sides, or it tests nothing.
    assert!(
        accepted > inputs / 50 && refused > inputs / 2,
        "{accepted} {refused}"
    );
}

#[test]
fn wire_genomes_are_converted_or_refused_never_a_crash() {
    use v1::gene::Kind;
    let seeds: Vec<v1::Genome> = seed_genomes()
        .iter()
        .map(|text| genome_to_wire(&Genome::from_json(text).unwrap()))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(0x77697265);
    let (mut accepted, mut refused) = (0u64, 0u64);
    let inputs = drive("wire genomes", budget(2500), |_| {
        let mut genome = seeds[rng.random_range(0..seeds.len())].clone();
        for _ in 0..rng.random_range(1..4) {
            let genes = &mut genome.genes;
            let i = rng.random_range(0..genes.len());
            let j = rng.random_range(0..genes.len());
            let small = rng.random_range(0..14u32);
            match rng.random_range(0..8) {
                0 => drop(genes.remove(i)),
                1 => genes.insert(i, genes[j]),
                2 => genes.swap(i, j),
                3 => genes[i].weight = [f64::NAN, 1e300, -0.0, 0.5][rng.random_range(0..4)],
                4 => genes[i].kind = None,
                5 => genome.inputs = rng.random_range(0..u32::MAX),
                _ => match &mut genes[i].kind {
                    Some(Kind::Neuron(n)) => match rng.random_range(0..3) {
                        0 => n.id = small,
                        1 => n.inputs = small,
                        _ => n.activation = rng.random_range(-2..6),
                    },
                    Some(Kind::Input(input)) => input.index = small,
                    Some(Kind::Forward(j)) | Some(Kind::Recurrent(j)) => j.source = small,
                    _ => genes[i].kind = Some(Kind::Bias(v1::Bias {})),
                },
            }
            if genome.genes.is_empty() {
                break;
            }
        }
        let said = format!("{genome:?}");
        match no_panic("genome_from_wire", &said, || {
            genome_from_wire(&genome, MAX_GENES)
        }) {
            Ok(genome) => {
                no_panic("an accepted genome's checks", &said, || {
                    check_accepted_genome(&genome)
                });
                accepted += 1;
            }
            Err(_) => refused += 1,
        }
    });
    println!("  {accepted} accepted, {refused} refused");
    assert!(
        accepted > inputs / 50 && refused > inputs / 2,
        "{accepted} {refused}"
    );
}

#[test]
fn checkpoint_documents_are_parsed_or_refused_never_a_crash() {
    // A real checkpoint of a small run as the seed (the run is in-process and short).
    let config = RunConfig {
        generations: 2,
        max_population: 3,
        cmaes: CmaesConfig {
            max_fevals: 100,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    };
    let task = QuadraticTask {
        inputs: 3,
        outputs: 2,
    };
    let mut exploration = Exploration::new(config.clone(), Genome::minimal(3, 2).unwrap()).unwrap();
    let mut history = Vec::new();
    while !exploration.is_finished() {
        for job in exploration.jobs_for_generation().unwrap() {
            exploration
                .accept(job.individual, job.run_all(&task, 1).unwrap())
                .unwrap();
        }
        let report = exploration.finish_generation().unwrap();
        history.push(serde_json::to_value(report).unwrap());
    }
    let good = Checkpoint {
        run_id: "fuzz".into(),
        task_fingerprint: task.fingerprint(),
        config,
        snapshot: exploration.snapshot().unwrap(),
        wall_seconds: 1.5,
        history,
    }
    .to_json();
    let path = Path::new("fuzzed-checkpoint.json");
    assert!(Checkpoint::parse(path, &good).is_ok());
    let mut rng = ChaCha8Rng::seed_from_u64(0x636b7074);
    let mut refused = 0u64;
    let inputs = drive("checkpoint JSON", budget(1500), |_| {
        let text = mutate_text(&good, &mut rng);
        match no_panic("Checkpoint::parse", &text, || {
            Checkpoint::parse(path, &text)
        }) {
            // An edit may land in whitespace; what parses must then be the same state.
            Ok(parsed) => assert_eq!(parsed.to_json(), good, "a changed checkpoint passed"),
            Err(_) => refused += 1,
        }
    });
    assert!(refused > inputs * 9 / 10, "{refused} of {inputs}");
}

/// Jobs of a small run's generation 1 (several structures), queued on a hub.
fn fuzz_hub() -> (Arc<Hub>, CoordinatorService, Vec<ExploitJob>) {
    let task = QuadraticTask {
        inputs: 3,
        outputs: 2,
    };
    let config = RunConfig {
        generations: 3,
        max_population: 4,
        cmaes: CmaesConfig {
            max_fevals: 100,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    };
    let mut exploration = Exploration::new(config, Genome::minimal(3, 2).unwrap()).unwrap();
    for job in exploration.jobs_for_generation().unwrap() {
        exploration
            .accept(job.individual, job.run_all(&task, 1).unwrap())
            .unwrap();
    }
    exploration.finish_generation().unwrap();
    let jobs = exploration.jobs_for_generation().unwrap();
    let spec = v1::TaskSpec {
        name: "quadratic".into(),
        ..Default::default()
    };
    let settings = HubSettings {
        max_attempts: u32::MAX,
        ..HubSettings::for_lease(Duration::from_secs(600))
    };
    let hub = Hub::new("fuzz".into(), Arc::new(task), spec, settings);
    hub.start_generation(0, jobs.clone());
    let service = CoordinatorService::new(Arc::clone(&hub));
    (hub, service, jobs)
}

/// Edits of an honest result set that keep it valid.
fn neutral_edit(
    results: &mut [v1::RunResult],
    task: &QuadraticTask,
    genome: &Genome,
    rng: &mut ChaCha8Rng,
) {
    let i = rng.random_range(0..results.len());
    if rng.random_bool(0.5) {
        // Other weights, with their true error: a different but honest result.
        let weights: Vec<f64> = (0..genome.weight_count())
            .map(|_| rng.random_range(-3.0..3.0))
            .collect();
        let truth = task.evaluator(genome).unwrap().error(&weights).unwrap();
        results[i].weights = weights;
        results[i].error = truth;
    } else {
        // A last-bit difference in the claimed error is within the tolerance.
        results[i].error *= 1.0 + 1e-13;
    }
}

/// One edit that makes the result set invalid; says which.
fn breaking_edit(results: &mut Vec<v1::RunResult>, rng: &mut ChaCha8Rng) -> &'static str {
    let i = rng.random_range(0..results.len());
    match rng.random_range(0..9) {
        0 => {
            results.remove(i);
            "a result missing"
        }
        1 => {
            let extra = results[i].clone();
            results.push(extra);
            "a result too many"
        }
        2 => {
            results[i].run += rng.random_range(1..u32::MAX - results[i].run);
            "a wrong run label"
        }
        3 => {
            if results[i].weights.pop().is_none() || rng.random_bool(0.5) {
                results[i].weights.extend([0.0, 0.0]);
            }
            "weights of the wrong length"
        }
        4 => {
            let w = rng.random_range(0..results[i].weights.len());
            results[i].weights[w] =
                [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][rng.random_range(0..3)];
            "a non-finite weight"
        }
        5 => {
            results[i].error = [f64::NAN, f64::INFINITY, -1.0, 0.0][rng.random_range(0..4)];
            "an impossible error"
        }
        6 => {
            results[i].error *= 1.0 + rng.random_range(1e-6..1.0);
            "an error the master does not compute"
        }
        7 => {
            results[i].termination = [-1, 99, i32::MAX][rng.random_range(0..3)];
            "an unknown termination reason"
        }
        _ => {
            let other = (i + 1) % results.len();
            results.swap(i, other);
            if results.len() == 1 {
                results[0].run = 1;
            }
            "results out of order"
        }
    }
}

#[tokio::test]
async fn completions_are_verified_exactly_as_built_never_a_crash() {
    let (hub, service, jobs) = fuzz_hub();
    let task = QuadraticTask {
        inputs: 3,
        outputs: 2,
    };
    let worker = service
        .register(Request::new(v1::RegisterRequest {
            protocol_version: PROTOCOL_VERSION,
            worker_name: "fuzzer".into(),
            slots: 1,
            task_fingerprint: String::new(),
            tasks: Vec::new(),
        }))
        .await
        .unwrap()
        .into_inner();
    // Honest results of each job, by job id of the wire.
    let mut honest: std::collections::BTreeMap<u64, (Genome, Vec<v1::RunResult>)> =
        Default::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x72736c74);
    let (mut accepted, mut rejected) = (0u64, 0u64);
    let started = Instant::now();
    let budget = budget(2000);
    let mut n = 0u64;
    while !budget.spent(n, started) {
        let mut leased = service
            .next_job(Request::new(v1::NextJobRequest {
                worker_id: worker.worker_id,
                free_slots: 1,
                wait_ms: 0,
                task_fingerprint: worker.task_fingerprint.clone(),
            }))
            .await
            .unwrap()
            .into_inner()
            .jobs;
        let Some(job) = leased.pop() else {
            // Every job has its results: the same generation again.
            hub.start_generation(0, jobs.clone());
            continue;
        };
        n += 1;
        let (genome, truth) = honest.entry(job.job_id).or_insert_with(|| {
            let (_, _, exploit) = job_from_wire(&job, MAX_GENES).unwrap();
            let results = exploit
                .run_all(&task, 1)
                .unwrap()
                .iter()
                .map(result_to_wire)
                .collect();
            (exploit.genome, results)
        });
        let mut results = truth.clone();
        for _ in 0..rng.random_range(0..3) {
            neutral_edit(&mut results, &task, genome, &mut rng);
        }
        let broken = rng
            .random_bool(0.7)
            .then(|| breaking_edit(&mut results, &mut rng));
        let request = v1::CompleteRequest {
            worker_id: worker.worker_id,
            job_id: job.job_id,
            attempt: job.attempt,
            results: results.clone(),
            failure: String::new(),
        };
        let reply = service
            .complete(Request::new(request))
            .await
            .unwrap()
            .into_inner();
        match broken {
            Some(what) => {
                assert!(!reply.accepted, "accepted {what}: {results:?}");
                assert!(!reply.reason.is_empty());
                rejected += 1;
            }
            None => {
                assert!(
                    reply.accepted,
                    "refused an honest result ({}): {results:?}",
                    reply.reason
                );
                accepted += 1;
            }
        }
    }
    println!(
        "fuzz results: {n} inputs in {:.1} s ({accepted} accepted, {rejected} rejected), no crash",
        started.elapsed().as_secs_f64()
    );
    assert!(
        accepted > n / 10 && rejected > n / 2,
        "{accepted} {rejected}"
    );
}
