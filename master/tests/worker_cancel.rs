//! A real worker against the master's service: a job the master cancels, or one it
//! re-queued because it dropped the worker, stops within one optimiser iteration and
//! frees the worker's slot; without that, the one-slot worker would be busy for an hour.

use std::sync::Arc;
use std::time::{Duration, Instant};

use eant_common::config::{CmaesConfig, RunConfig};
use eant_common::exploit::{ExploitJob, ExploitSettings};
use eant_common::genome::Genome;
use eant_common::optim::Candidates;
use eant_common::registry::{BoxError, Registry, TaskDefinition};
use eant_common::task::{Evaluator, QuadraticTask, Task, TaskError};
use eant_master::coordinator::CoordinatorService;
use eant_master::coordinator::hub::{Hub, HubSettings};
use eant_proto::v1::{
    self, coordinator_server::Coordinator, coordinator_server::CoordinatorServer,
};
use serde::{Deserialize, Serialize};

/// Each optimiser iteration sleeps this long: slow enough to tell "within an iteration"
/// from "at the job's end", and CPU-free, so a busy machine does not blur it.
const ITERATION: Duration = Duration::from_millis(400);
const HEARTBEAT: Duration = Duration::from_millis(100);
/// Calls, scheduling and the long poll's wake-up, on a loaded two-core machine.
const SLACK: Duration = Duration::from_millis(600);

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct SlowSettings {}

/// The quadratic stand-in, one iteration taking [`ITERATION`].
struct Slow;

struct SlowTask(QuadraticTask);

struct SlowEvaluator<'t>(Box<dyn Evaluator + 't>);

impl Evaluator for SlowEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.0.param_count()
    }
    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        self.0.error(params)
    }
    fn errors(&mut self, candidates: &Candidates, errors: &mut Vec<f64>) -> Result<(), TaskError> {
        std::thread::sleep(ITERATION);
        self.0.errors(candidates, errors)
    }
}

impl Task for SlowTask {
    fn name(&self) -> &str {
        "slow"
    }
    fn inputs(&self) -> usize {
        self.0.inputs
    }
    fn outputs(&self) -> usize {
        self.0.outputs
    }
    fn fingerprint(&self) -> String {
        format!("slow-{}", self.0.fingerprint())
    }
    fn evaluator<'t>(&'t self, genome: &Genome) -> Result<Box<dyn Evaluator + 't>, TaskError> {
        Ok(Box::new(SlowEvaluator(self.0.evaluator(genome)?)))
    }
}

impl TaskDefinition for Slow {
    type Settings = SlowSettings;
    fn name(&self) -> &'static str {
        "slow"
    }
    fn about(&self) -> &'static str {
        "a quadratic whose iterations take 400 ms"
    }
    fn section(&self) -> &'static str {
        "slow"
    }
    fn build(&self, _settings: &SlowSettings) -> Result<Arc<dyn Task>, BoxError> {
        Ok(Arc::new(SlowTask(QuadraticTask {
            inputs: 3,
            outputs: 2,
        })))
    }
}

/// A job of `iterations` iterations (no tolerance stop ends it sooner).
fn job(generation: u32, individual: u64, iterations: u64) -> ExploitJob {
    let genome = Genome::minimal(3, 2).unwrap();
    let lambda = eant_common::optim::cmaes::default_lambda(genome.weight_count()) as u64;
    let config = RunConfig {
        runs_per_individual: 1,
        cmaes: CmaesConfig {
            max_fevals: 1 + iterations * lambda,
            tol_fun: 1e-300,
            tol_x: 1e-300,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    };
    ExploitJob {
        generation,
        individual,
        parent: None,
        genome,
        settings: ExploitSettings::from_config(&config),
        run_seed: 1,
        start: None,
    }
}

/// The jobs the hub's one worker holds: (job id, attempt), and that worker's id.
fn leases(hub: &Hub) -> Option<(u64, Vec<(u64, u64)>)> {
    let view = hub.dashboard();
    let worker = view["workers"].as_array()?.first()?.clone();
    let jobs = worker["jobs"]
        .as_array()?
        .iter()
        .map(|j| (j["job"].as_u64().unwrap(), j["attempt"].as_u64().unwrap()))
        .collect();
    Some((worker["id"].as_u64()?, jobs))
}

/// Waits (at most `limit`) until `until` holds of the worker's leases; how long it took.
async fn wait_for(
    hub: &Hub,
    limit: Duration,
    what: &str,
    until: impl Fn(u64, &[(u64, u64)]) -> bool,
) -> Duration {
    let started = Instant::now();
    loop {
        if let Some((worker, jobs)) = leases(hub)
            && until(worker, &jobs)
        {
            return started.elapsed();
        }
        assert!(
            started.elapsed() < limit,
            "{what}: not within {limit:?}; the worker holds {:?}",
            leases(hub)
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_or_lost_job_frees_its_worker_within_one_iteration() {
    let registry = Registry::empty().with(Slow);
    let spec = v1::TaskSpec {
        name: "slow".into(),
        settings_version: 1,
        settings: "{}".into(),
    };
    let task = eant_proto::convert::task_from_wire(&registry, &spec).unwrap();
    let settings = HubSettings {
        heartbeat_interval: HEARTBEAT,
        ..HubSettings::for_lease(Duration::from_secs(60))
    };
    let hub = Hub::new("cancel-test".into(), task, spec, settings);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap();
    let server = tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(CoordinatorServer::new(CoordinatorService::new(Arc::clone(
                &hub,
            ))))
            .serve_with_incoming(eant_master::modes::cluster::incoming(listener)),
    );
    // Nine thousand iterations: an hour, unless cancelled.
    const LONG: u64 = 9_000;
    hub.start_generation(0, vec![job(0, 1, LONG)]);
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let worker = tokio::spawn(eant_worker::run(
        eant_worker::WorkerOptions {
            master: format!("http://{address}"),
            name: "one-slot".into(),
            slots: 1,
            threads: 1,
            token: None,
            tls: None,
            registry,
            connect_timeout: Duration::from_secs(10),
        },
        async move {
            let _ = stopped.await;
        },
    ));
    let limit = Duration::from_secs(20);
    wait_for(&hub, limit, "the long job leased", |_, jobs| {
        jobs.len() == 1
    })
    .await;
    // Let it run a few iterations, then end its generation: the next one's short job
    // needs the worker's only slot.
    tokio::time::sleep(3 * ITERATION).await;
    let (_, before) = leases(&hub).unwrap();
    hub.start_generation(1, vec![job(1, 2, 2)]);
    let freed = wait_for(&hub, limit, "the short job leased", |_, jobs| {
        jobs.len() == 1 && jobs != before
    })
    .await;
    eprintln!("cancelled job: the slot was free again after {freed:?}");
    assert!(
        freed <= HEARTBEAT + ITERATION + SLACK,
        "the cancelled job held the slot {freed:?}: more than a heartbeat ({HEARTBEAT:?}) \
         and an iteration ({ITERATION:?})"
    );
    let outcomes = hub.generation_outcomes(&mut |_| {}).await;
    assert_eq!(outcomes.len(), 1);
    assert!(
        outcomes[0].1.as_ref().is_some_and(|r| r[0].iterations == 2),
        "{outcomes:?}"
    );

    // The master drops the worker (as it does a lost one): its long job goes back to
    // the queue, the worker stops it, registers again, and takes it up anew.
    hub.start_generation(2, vec![job(2, 3, LONG)]);
    wait_for(&hub, limit, "the second long job leased", |_, jobs| {
        jobs.len() == 1
    })
    .await;
    tokio::time::sleep(2 * ITERATION).await;
    let (old_id, _) = leases(&hub).unwrap();
    CoordinatorService::new(Arc::clone(&hub))
        .deregister(tonic::Request::new(v1::DeregisterRequest {
            worker_id: old_id,
        }))
        .await
        .unwrap();
    let rejoined = wait_for(&hub, limit, "the job leased again", |id, jobs| {
        id != old_id && jobs.len() == 1 && jobs[0].1 == 1
    })
    .await;
    eprintln!("dropped worker: its job was leased again after {rejoined:?}");
    assert!(
        rejoined <= HEARTBEAT + ITERATION + SLACK,
        "the dropped worker's job held its slot {rejoined:?}"
    );

    stop.send(()).unwrap();
    // The worker finishes what it holds before it leaves: end that job too.
    hub.start_generation(3, Vec::new());
    tokio::time::timeout(limit, worker)
        .await
        .expect("the worker leaves")
        .unwrap()
        .unwrap();
    server.abort();
}
