//! The master's service driven call by call, with the clock real but short leases: a
//! worker lost at every point of a job, a stalled worker's late result, a poison job,
//! and hostile calls — each answered with a clear error and no change to the run.

use std::sync::Arc;
use std::time::Duration;

use eant_common::config::{CmaesConfig, RunConfig};
use eant_common::explore::Exploration;
use eant_common::genome::{Genome, MAX_GENES};
use eant_common::task::{QuadraticTask, Task};
use eant_master::coordinator::CoordinatorService;
use eant_master::coordinator::hub::{Hub, HubSettings};
use eant_proto::PROTOCOL_VERSION;
use eant_proto::convert::{job_from_wire, result_to_wire};
use eant_proto::v1::{self, coordinator_server::Coordinator};
use tonic::{Code, Request};

const TTL: Duration = Duration::from_millis(300);

fn task() -> QuadraticTask {
    QuadraticTask {
        inputs: 3,
        outputs: 2,
    }
}

fn config() -> RunConfig {
    RunConfig {
        generations: 3,
        max_population: 4,
        cmaes: CmaesConfig {
            max_fevals: 200,
            ..CmaesConfig::default()
        },
        ..RunConfig::default()
    }
}

/// A hub with generation 0 queued (one job), and the exploration behind it.
fn hub(settings: HubSettings) -> (Arc<Hub>, CoordinatorService, Exploration) {
    let task: Arc<dyn Task> = Arc::new(task());
    let spec = v1::TaskSpec {
        name: "quadratic".into(),
        ..Default::default()
    };
    let hub = Hub::new("test-run".into(), task, spec, settings);
    let mut exploration =
        Exploration::new(config(), Genome::minimal(3, 2).unwrap()).expect("a valid config");
    hub.start_generation(0, exploration.jobs_for_generation().unwrap());
    let service = CoordinatorService::new(Arc::clone(&hub));
    (hub, service, exploration)
}

fn settings() -> HubSettings {
    HubSettings::for_lease(TTL)
}

struct FakeWorker<'s> {
    service: &'s CoordinatorService,
    id: u64,
    fingerprint: String,
}

async fn join<'s>(service: &'s CoordinatorService, name: &str) -> FakeWorker<'s> {
    let reply = service
        .register(Request::new(v1::RegisterRequest {
            protocol_version: PROTOCOL_VERSION,
            worker_name: name.into(),
            slots: 1,
            task_fingerprint: String::new(),
            tasks: Vec::new(),
        }))
        .await
        .expect("registered")
        .into_inner();
    FakeWorker {
        service,
        id: reply.worker_id,
        fingerprint: reply.task_fingerprint,
    }
}

impl FakeWorker<'_> {
    async fn next(&self) -> Result<Vec<v1::Job>, tonic::Status> {
        let reply = self
            .service
            .next_job(Request::new(v1::NextJobRequest {
                worker_id: self.id,
                free_slots: 1,
                wait_ms: 0,
                task_fingerprint: self.fingerprint.clone(),
            }))
            .await?;
        Ok(reply.into_inner().jobs)
    }

    async fn complete(
        &self,
        job: &v1::Job,
        results: Vec<v1::RunResult>,
    ) -> Result<v1::CompleteReply, tonic::Status> {
        self.finish(job, results, String::new()).await
    }

    /// Completes `job` with `results`, or says it failed (`failure` non-empty).
    async fn finish(
        &self,
        job: &v1::Job,
        results: Vec<v1::RunResult>,
        failure: String,
    ) -> Result<v1::CompleteReply, tonic::Status> {
        let reply = self
            .service
            .complete(Request::new(v1::CompleteRequest {
                worker_id: self.id,
                job_id: job.job_id,
                attempt: job.attempt,
                results,
                failure,
            }))
            .await?;
        Ok(reply.into_inner())
    }

    async fn heartbeat(&self, running: &[u64]) -> Result<v1::HeartbeatReply, tonic::Status> {
        Ok(self
            .service
            .heartbeat(Request::new(v1::HeartbeatRequest {
                worker_id: self.id,
                running_job_ids: running.to_vec(),
            }))
            .await?
            .into_inner())
    }
}

/// The honest results of a job, as a worker would send them.
fn honest(job: &v1::Job) -> Vec<v1::RunResult> {
    let (_, _, exploit) = job_from_wire(job, MAX_GENES).expect("a valid job");
    exploit
        .run_all(&task(), 1)
        .unwrap()
        .iter()
        .map(result_to_wire)
        .collect()
}

/// What `Status` says of the run, without the clock.
async fn state(service: &CoordinatorService) -> String {
    let mut status = service
        .status(Request::new(v1::StatusRequest {}))
        .await
        .unwrap()
        .into_inner();
    for worker in &mut status.workers {
        worker.last_seen_ms_ago = 0;
    }
    format!("{status:?}")
}

/// The generation's outcome once every job has ended.
async fn outcomes(hub: &Hub) -> Vec<(u64, Option<usize>)> {
    let all = tokio::time::timeout(
        Duration::from_secs(10),
        hub.generation_outcomes(&mut |_| {}),
    )
    .await
    .expect("the generation ends");
    all.into_iter()
        .map(|(id, results)| (id, results.map(|r| r.len())))
        .collect()
}

async fn expire_leases(hub: &Hub, leases: u32) {
    tokio::time::sleep(TTL * leases + TTL / 4).await;
    hub.reap();
}

#[tokio::test]
async fn a_worker_lost_before_its_first_job_holds_nothing_and_is_dropped() {
    let (hub, service, _) = hub(settings());
    let silent = join(&service, "silent").await;
    let before = state(&service).await;
    assert!(before.contains("silent"), "{before}");
    // Two leases of silence: dropped, and no job was re-queued (it held none).
    expire_leases(&hub, 2).await;
    let after = state(&service).await;
    assert!(!after.contains("silent"), "{after}");
    assert!(after.contains("queued_jobs: 1, running_jobs: 0"), "{after}");
    let err = silent.next().await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound, "{err}");
    let honest_worker = join(&service, "honest").await;
    let job = honest_worker.next().await.unwrap().remove(0);
    assert_eq!(job.attempt, 0, "the job was never leased before");
    assert!(
        honest_worker
            .complete(&job, honest(&job))
            .await
            .unwrap()
            .accepted
    );
    assert_eq!(outcomes(&hub).await, vec![(0, Some(3))]);
}

#[tokio::test]
async fn a_worker_lost_mid_job_has_its_job_run_again() {
    let (hub, service, _) = hub(settings());
    let victim = join(&service, "victim").await;
    let job = victim.next().await.unwrap().remove(0);
    expire_leases(&hub, 1).await;
    let survivor = join(&service, "survivor").await;
    let again = survivor.next().await.unwrap().remove(0);
    assert_eq!((again.job_id, again.attempt), (job.job_id, 1));
    assert!(
        survivor
            .complete(&again, honest(&again))
            .await
            .unwrap()
            .accepted
    );
    assert_eq!(outcomes(&hub).await, vec![(0, Some(3))]);
}

#[tokio::test]
async fn results_finished_but_never_delivered_are_recomputed_and_a_late_delivery_ignored() {
    let (hub, service, _) = hub(settings());
    let first = join(&service, "first").await;
    let job = first.next().await.unwrap().remove(0);
    // The worker finished its job, then went quiet before `Complete` (killed, or cut off).
    let finished = honest(&job);
    expire_leases(&hub, 1).await;
    let second = join(&service, "second").await;
    let again = second.next().await.unwrap().remove(0);
    assert_eq!(again.attempt, 1);
    assert!(
        second
            .complete(&again, honest(&again))
            .await
            .unwrap()
            .accepted
    );
    // The first worker's `Complete` arrives at last: the job already has its results.
    let late = first.complete(&job, finished).await.unwrap();
    assert!(!late.accepted && late.reason == "AlreadyDone", "{late:?}");
    assert_eq!(outcomes(&hub).await, vec![(0, Some(3))]);
}

#[tokio::test]
async fn a_stalled_worker_is_told_to_cancel_and_its_late_result_is_ignored() {
    let (hub, service, _) = hub(settings());
    let stalled = join(&service, "stalled").await;
    let job = stalled.next().await.unwrap().remove(0);
    let finished = honest(&job);
    // Stopped past its lease, but not for long enough to be dropped.
    expire_leases(&hub, 1).await;
    let other = join(&service, "other").await;
    let again = other.next().await.unwrap().remove(0);
    // Resumed: its heartbeat is told the job is no longer its own ...
    let beat = stalled.heartbeat(&[job.job_id]).await.unwrap();
    assert_eq!(beat.cancel_job_ids, vec![job.job_id]);
    // ... and its result for the expired attempt is ignored while the re-run is pending.
    let before = state(&service).await;
    let late = stalled.complete(&job, finished).await.unwrap();
    assert!(!late.accepted && late.reason == "Stale", "{late:?}");
    assert_eq!(state(&service).await, before);
    assert!(
        other
            .complete(&again, honest(&again))
            .await
            .unwrap()
            .accepted
    );
    assert_eq!(outcomes(&hub).await, vec![(0, Some(3))]);
    // Stalled past two leases, a worker is dropped; its word is then refused outright.
    expire_leases(&hub, 2).await;
    let err = stalled.complete(&job, Vec::new()).await.unwrap_err();
    assert_eq!(err.code(), Code::NotFound);
    // The metrics counted it all: one lease ran out and was re-queued, two workers lost
    // (both went quiet for two leases at the end), one job dispatched twice and
    // completed once.
    let metrics = hub.metrics();
    assert_eq!(
        (
            metrics.lease_expiries.get(),
            metrics.requeued.get(),
            metrics.workers_lost.get(),
            metrics.dispatched.get(),
            metrics.completed.get(),
        ),
        (1, 1, 2, 2, 1)
    );
    let text = metrics.text();
    assert!(text.contains("eant_job_duration_seconds_count 1"), "{text}");
    assert!(
        text.contains("eant_dispatch_latency_seconds_count 2"),
        "{text}"
    );
}

#[tokio::test]
async fn a_poison_job_is_given_up_after_its_attempts_and_the_run_goes_on() {
    let (hub, service, mut exploration) = hub(settings());
    // Generation 0 honestly, so that the run has a population to go on with.
    let worker = join(&service, "w").await;
    let job = worker.next().await.unwrap().remove(0);
    assert!(worker.complete(&job, honest(&job)).await.unwrap().accepted);
    for (id, results) in hub.generation_outcomes(&mut |_| {}).await {
        exploration.accept(id, results.unwrap()).unwrap();
    }
    exploration.finish_generation().unwrap();
    let survivors: Vec<u64> = exploration.population().iter().map(|p| p.id).collect();
    hub.start_generation(0, exploration.jobs_for_generation().unwrap());
    // Every job of generation 1 fails every attempt (here: a result that cannot be true).
    let attempts = settings().max_attempts;
    let mut failed = 0;
    while let Some(job) = worker.next().await.unwrap().pop() {
        let mut results = honest(&job);
        results[0].error += 1.0;
        let reply = worker.complete(&job, results).await.unwrap();
        assert!(
            !reply.accepted && reply.reason.contains("claims error"),
            "{reply:?}"
        );
        failed += 1;
    }
    let outcome = outcomes(&hub).await;
    assert_eq!(failed, outcome.len() as u32 * attempts, "{outcome:?}");
    let metrics = hub.metrics();
    assert_eq!(metrics.rejected.get(), u64::from(failed));
    assert_eq!(metrics.given_up.get(), outcome.len() as u64);
    assert_eq!(
        metrics.requeued.get(),
        u64::from(failed) - outcome.len() as u64
    );
    assert!(
        metrics
            .text()
            .contains(&format!("eant_results_rejected_total {failed}"))
    );
    assert!(outcome.iter().all(|(_, results)| results.is_none()));
    for (id, _) in outcome {
        exploration.fail(id).unwrap();
    }
    // The given-up children got the worst fitness: the run goes on with the old population.
    exploration.finish_generation().unwrap();
    let after: Vec<u64> = exploration.population().iter().map(|p| p.id).collect();
    assert_eq!(after, survivors);
}

#[tokio::test]
async fn hostile_calls_get_clear_errors_and_change_nothing() {
    let (_hub, service, _) = hub(HubSettings {
        max_workers: 2,
        max_attempts: 10,
        ..settings()
    });
    let worker = join(&service, "w").await;
    let job = worker.next().await.unwrap().remove(0);
    let before = state(&service).await;
    let unchanged = |after: String, what: &str| {
        assert_eq!(after, before, "{what} changed the run's state");
    };

    // `Complete` for a job the master never handed out.
    let unknown = v1::Job {
        job_id: job.job_id + 1000,
        ..job.clone()
    };
    let reply = worker.complete(&unknown, honest(&job)).await.unwrap();
    assert!(!reply.accepted && reply.reason == "Unknown", "{reply:?}");
    unchanged(state(&service).await, "an unknown job");

    // Calls from a worker that never registered.
    let stranger = FakeWorker {
        service: &service,
        id: worker.id + 77,
        fingerprint: worker.fingerprint.clone(),
    };
    for err in [
        stranger.complete(&job, honest(&job)).await.unwrap_err(),
        stranger.heartbeat(&[job.job_id]).await.unwrap_err(),
        stranger.next().await.unwrap_err(),
    ] {
        assert_eq!(err.code(), Code::NotFound, "{err}");
        assert!(err.message().contains("is not registered"), "{err}");
    }
    unchanged(state(&service).await, "an unregistered worker");

    // A flood of `Register` calls: the master holds at most max_workers.
    let second = join(&service, "second").await;
    let full = state(&service).await;
    for i in 0..50 {
        let err = service
            .register(Request::new(v1::RegisterRequest {
                protocol_version: PROTOCOL_VERSION,
                worker_name: format!("flood-{i}"),
                slots: 1,
                task_fingerprint: String::new(),
                tasks: Vec::new(),
            }))
            .await
            .unwrap_err();
        assert_eq!(err.code(), Code::ResourceExhausted);
        assert!(err.message().contains("--max-workers"), "{err}");
    }
    assert_eq!(state(&service).await, full, "the flood changed the workers");
    // A name no log should hold.
    let err = service
        .register(Request::new(v1::RegisterRequest {
            protocol_version: PROTOCOL_VERSION,
            worker_name: "x".repeat(100_000),
            slots: 1,
            task_fingerprint: String::new(),
            tasks: Vec::new(),
        }))
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::InvalidArgument, "{err}");
    drop(second);

    // Results that break the rules: refused, naming the fault; no result is recorded
    // and the job goes back to the queue for an honest run.
    let results = honest(&job);
    type Edit = Box<dyn Fn(&mut Vec<v1::RunResult>)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("2 results for a job of 3 runs", Box::new(|r| drop(r.pop()))),
        ("result 1 is labelled run 2", Box::new(|r| r[1].run = 2)),
        (
            "weights; the structure has",
            Box::new(|r| r[0].weights.push(0.0)),
        ),
        (
            "weight 0 is not finite",
            Box::new(|r| r[2].weights[0] = f64::INFINITY),
        ),
        ("claims error NaN", Box::new(|r| r[0].error = f64::NAN)),
        (
            "result.termination: 99 is not a reason",
            Box::new(|r| r[0].termination = 99),
        ),
    ];
    let mut current = job;
    for (attempt, (says, edit)) in (1..).zip(edits) {
        let mut bad = results.clone();
        edit(&mut bad);
        let reply = worker.complete(&current, bad).await.unwrap();
        assert!(
            !reply.accepted && reply.reason.contains(says),
            "{says}: {reply:?}"
        );
        let status = state(&service).await;
        assert!(
            status.contains("queued_jobs: 1, running_jobs: 0"),
            "{says}: {status}"
        );
        current = worker.next().await.unwrap().remove(0);
        assert_eq!(
            current.attempt, attempt,
            "{says}: the rejection counts as an attempt"
        );
    }
}

/// A worker whose build lacks the run's task is refused at registration, the task and
/// the worker's own tasks named; one that fails a job says so, and the job runs again.
#[tokio::test]
async fn a_worker_without_the_task_is_refused_and_a_failed_job_runs_again() {
    let (hub, service, _) = hub(settings());
    let err = service
        .register(Request::new(v1::RegisterRequest {
            protocol_version: PROTOCOL_VERSION,
            worker_name: "servo-only".into(),
            slots: 1,
            task_fingerprint: String::new(),
            tasks: vec!["servo3".into(), "dpv".into()],
        }))
        .await
        .unwrap_err();
    assert_eq!(err.code(), Code::FailedPrecondition, "{err}");
    assert!(
        err.message().contains("\"quadratic\"") && err.message().contains("servo3, dpv"),
        "{err}"
    );
    assert!(!state(&service).await.contains("servo-only"));

    let worker = join(&service, "faulty").await;
    let job = worker.next().await.unwrap().remove(0);
    let reply = worker
        .finish(&job, Vec::new(), "the simulator crashed".into())
        .await
        .unwrap();
    assert!(
        !reply.accepted && reply.reason.contains("the simulator crashed"),
        "{reply:?}"
    );
    let again = worker.next().await.unwrap().remove(0);
    assert_eq!((again.job_id, again.attempt), (job.job_id, 1));
    assert!(
        worker
            .complete(&again, honest(&again))
            .await
            .unwrap()
            .accepted
    );
    assert_eq!(outcomes(&hub).await, vec![(0, Some(3))]);
}
