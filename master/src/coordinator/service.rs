//! The master's gRPC service (docs/protocol.md): workers register, long-poll for jobs,
//! renew their leases, and complete jobs, each call checked against the shared `Hub`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use eant_proto::PROTOCOL_VERSION;
use eant_proto::convert::job_to_wire;
use eant_proto::v1::{self, coordinator_server::Coordinator};
use tonic::{Request, Response, Status};

use crate::coordinator::hub::{Hub, WorkerInfo};
use crate::coordinator::scheduler::Completion;

/// Worker names are for logs and `status`; a longer one is refused, not stored.
const MAX_NAME_BYTES: usize = 256;

/// The tonic service over a shared hub.
#[derive(Clone)]
pub struct CoordinatorService {
    hub: Arc<Hub>,
}

impl CoordinatorService {
    /// The service over `hub`, which the generation loop shares.
    pub fn new(hub: Arc<Hub>) -> Self {
        CoordinatorService { hub }
    }
}

#[tonic::async_trait]
impl Coordinator for CoordinatorService {
    async fn register(
        &self,
        request: Request<v1::RegisterRequest>,
    ) -> Result<Response<v1::RegisterReply>, Status> {
        let hub = &self.hub;
        // Where the worker connects from: across machines, the host to look at.
        let peer = request
            .remote_addr()
            .map_or_else(|| "unknown".to_string(), |a| a.to_string());
        let r = request.into_inner();
        if r.protocol_version != PROTOCOL_VERSION {
            tracing::warn!(run_id = %hub.run_id, name = %r.worker_name, version = r.protocol_version, "worker refused: protocol version");
            return Err(Status::failed_precondition(format!(
                "protocol version mismatch: the worker speaks {}, the master {PROTOCOL_VERSION}",
                r.protocol_version
            )));
        }
        if !r.tasks.is_empty() && !r.tasks.contains(&hub.spec.name) {
            tracing::warn!(run_id = %hub.run_id, name = %r.worker_name, task = %hub.spec.name,
                worker_tasks = ?r.tasks, "worker refused: it lacks the run's task");
            return Err(Status::failed_precondition(format!(
                "this run's task is {:?}, which the worker's build does not have (it has {}); \
                 start a worker built with that task, such as the task's own worker binary",
                hub.spec.name,
                r.tasks.join(", ")
            )));
        }
        if !r.task_fingerprint.is_empty() {
            hub.check_fingerprint(&r.task_fingerprint)?;
        }
        if r.worker_name.len() > MAX_NAME_BYTES {
            return Err(Status::invalid_argument(format!(
                "a worker name of {} bytes; at most {MAX_NAME_BYTES}",
                r.worker_name.len()
            )));
        }
        let mut state = hub.lock();
        if state.workers.len() >= hub.settings.max_workers {
            let registered = state.workers.len();
            drop(state);
            tracing::warn!(run_id = %hub.run_id, name = %r.worker_name, registered, "worker refused: the master is full");
            return Err(Status::resource_exhausted(format!(
                "the master already has {registered} workers, its maximum (--max-workers); \
                 workers that stop calling are dropped after two lease periods"
            )));
        }
        let id = state.next_worker;
        state.next_worker += 1;
        let rejoined = state.lost.iter().any(|w| w.name == r.worker_name);
        state.workers.insert(
            id,
            WorkerInfo {
                name: r.worker_name.clone(),
                slots: r.slots,
                jobs_done: 0,
                last_seen: Instant::now(),
                peer: peer.clone(),
                rejoined,
            },
        );
        drop(state);
        tracing::info!(run_id = %hub.run_id, worker = id, name = %r.worker_name, slots = r.slots, %peer, "worker joined");
        Ok(Response::new(v1::RegisterReply {
            worker_id: id,
            run_id: hub.run_id.clone(),
            task: Some(hub.spec.clone()),
            task_fingerprint: hub.fingerprint.clone(),
            lease_ttl_ms: hub.settings.lease_ttl.as_millis() as u64,
            heartbeat_interval_ms: hub.settings.heartbeat_interval.as_millis() as u64,
        }))
    }

    async fn next_job(
        &self,
        request: Request<v1::NextJobRequest>,
    ) -> Result<Response<v1::NextJobReply>, Status> {
        let hub = &self.hub;
        let r = request.into_inner();
        hub.check_fingerprint(&r.task_fingerprint)?;
        let wait = Duration::from_millis(r.wait_ms).min(hub.settings.max_wait);
        let deadline = tokio::time::Instant::now() + wait;
        loop {
            let notified = hub.jobs_ready.notified();
            let mut notified = std::pin::pin!(notified);
            notified.as_mut().enable();
            {
                let mut state = hub.lock();
                hub.known_worker(&mut state, r.worker_id)?;
                let now = Instant::now();
                state.scheduler.renew_all(r.worker_id, now);
                let leased = state
                    .scheduler
                    .lease(r.worker_id, r.free_slots as usize, now);
                if !leased.is_empty() || state.finished {
                    let finished = state.finished && leased.is_empty();
                    for (job, _, _) in &leased {
                        if let Some((waited, _)) = state.scheduler.timing(*job, now) {
                            hub.metrics.dispatch_latency.observe(waited.as_secs_f64());
                        }
                    }
                    hub.metrics.dispatched.inc_by(leased.len() as u64);
                    drop(state);
                    for (job, attempt, exploit) in &leased {
                        tracing::debug!(run_id = %hub.run_id, generation = exploit.generation, job, attempt,
                            individual = exploit.individual, worker = r.worker_id, "job dispatched");
                    }
                    let jobs = leased
                        .iter()
                        .map(|(job, attempt, exploit)| job_to_wire(*job, *attempt, exploit))
                        .collect();
                    return Ok(Response::new(v1::NextJobReply { jobs, finished }));
                }
            }
            if tokio::time::timeout_at(deadline, notified).await.is_err() {
                return Ok(Response::new(v1::NextJobReply {
                    jobs: Vec::new(),
                    finished: false,
                }));
            }
        }
    }

    async fn heartbeat(
        &self,
        request: Request<v1::HeartbeatRequest>,
    ) -> Result<Response<v1::HeartbeatReply>, Status> {
        let hub = &self.hub;
        let r = request.into_inner();
        let mut state = hub.lock();
        hub.known_worker(&mut state, r.worker_id)?;
        let cancel = state
            .scheduler
            .renew(r.worker_id, &r.running_job_ids, Instant::now());
        Ok(Response::new(v1::HeartbeatReply {
            cancel_job_ids: cancel,
            drain: state.finished,
        }))
    }

    async fn complete(
        &self,
        request: Request<v1::CompleteRequest>,
    ) -> Result<Response<v1::CompleteReply>, Status> {
        let hub = Arc::clone(&self.hub);
        let r = request.into_inner();
        let job = {
            let mut state = hub.lock();
            if let Err(status) = hub.known_worker(&mut state, r.worker_id) {
                tracing::info!(run_id = %hub.run_id, job = r.job_id, attempt = r.attempt, worker = r.worker_id,
                    outcome = "UnknownWorker", "completion ignored");
                return Err(status);
            }
            match state.scheduler.check_completion(r.job_id, r.attempt, r.worker_id) {
                Completion::Current => state.scheduler.job(r.job_id).cloned(),
                other => {
                    tracing::info!(run_id = %hub.run_id, job = r.job_id, attempt = r.attempt, worker = r.worker_id,
                        outcome = ?other, "completion ignored");
                    return Ok(Response::new(v1::CompleteReply {
                        accepted: false,
                        reason: format!("{other:?}"),
                    }));
                }
            }
        }
        .ok_or_else(|| Status::internal("a current job has no entry"))?;
        let verdict = if !r.failure.is_empty() {
            // The worker could not run the job: run it again, elsewhere if need be.
            Err(format!(
                "the worker failed the job: {}",
                truncate(&r.failure, MAX_NAME_BYTES * 4)
            ))
        } else {
            // Verification evaluates the task: CPU work, off the runtime.
            let verifier = Arc::clone(&hub);
            let results = r.results;
            let job_for_check = job.clone();
            tokio::task::spawn_blocking(move || verifier.verify(&job_for_check, &results))
                .await
                .map_err(|e| Status::internal(format!("verification failed to run: {e}")))?
        };
        let mut state = hub.lock();
        if state
            .scheduler
            .check_completion(r.job_id, r.attempt, r.worker_id)
            != Completion::Current
        {
            return Ok(Response::new(v1::CompleteReply {
                accepted: false,
                reason: "the lease ended during verification".into(),
            }));
        }
        match verdict {
            Ok(results) => {
                if let Some((_, running)) = state.scheduler.timing(r.job_id, Instant::now()) {
                    hub.metrics.job_duration.observe(running.as_secs_f64());
                }
                hub.metrics.completed.inc();
                state.scheduler.accept(r.job_id, results);
                if let Some(w) = state.workers.get_mut(&r.worker_id) {
                    w.jobs_done += 1;
                }
                drop(state);
                tracing::debug!(run_id = %hub.run_id, generation = job.generation, job = r.job_id,
                    individual = job.individual, worker = r.worker_id, "job completed");
                hub.progress.notify_waiters();
                Ok(Response::new(v1::CompleteReply {
                    accepted: true,
                    reason: String::new(),
                }))
            }
            Err(reason) => {
                hub.metrics.rejected.inc();
                let requeued = state.scheduler.reject(r.job_id, r.worker_id);
                drop(state);
                tracing::warn!(run_id = %hub.run_id, generation = job.generation, job = r.job_id,
                    worker = r.worker_id, %reason, "result rejected");
                hub.log_requeued(&[requeued], "result rejected");
                hub.jobs_ready.notify_waiters();
                hub.progress.notify_waiters();
                Ok(Response::new(v1::CompleteReply {
                    accepted: false,
                    reason,
                }))
            }
        }
    }

    async fn deregister(
        &self,
        request: Request<v1::DeregisterRequest>,
    ) -> Result<Response<v1::DeregisterReply>, Status> {
        let hub = &self.hub;
        let worker = request.into_inner().worker_id;
        let requeued = {
            let mut state = hub.lock();
            state.workers.remove(&worker);
            state.scheduler.release_worker(worker)
        };
        tracing::info!(run_id = %hub.run_id, worker, "worker left");
        hub.log_requeued(&requeued, "worker left");
        if !requeued.is_empty() {
            hub.jobs_ready.notify_waiters();
            hub.progress.notify_waiters();
        }
        Ok(Response::new(v1::DeregisterReply {}))
    }

    async fn status(
        &self,
        _request: Request<v1::StatusRequest>,
    ) -> Result<Response<v1::StatusReply>, Status> {
        let hub = &self.hub;
        let state = hub.lock();
        let now = Instant::now();
        let workers = state
            .workers
            .iter()
            .map(|(&id, w)| v1::WorkerStatus {
                worker_id: id,
                name: w.name.clone(),
                slots: w.slots,
                running: state.scheduler.running_for(id) as u32,
                jobs_done: w.jobs_done,
                last_seen_ms_ago: now.duration_since(w.last_seen).as_millis() as u64,
            })
            .collect();
        let summary = state.summary.as_ref();
        let (generation, generations_finished) = state.started.unwrap_or((0, 0));
        let (generation_jobs_ended, generation_jobs) = state.scheduler.progress();
        Ok(Response::new(v1::StatusReply {
            run_id: hub.run_id.clone(),
            generation,
            generations_finished,
            best_error: summary.map(|s| s.best_error),
            population: summary.map_or(0, |s| s.population),
            median_error: summary.map(|s| s.median_error),
            workers,
            queued_jobs: state.scheduler.queued() as u32,
            running_jobs: state.scheduler.running() as u32,
            generation_jobs: generation_jobs as u32,
            generation_jobs_ended: generation_jobs_ended as u32,
            finished: state.finished,
        }))
    }
}

/// At most `max` bytes of `text`, cut at a character boundary: a worker's words go into
/// the master's log, and a faulty one must not flood it.
fn truncate(text: &str, max: usize) -> &str {
    let mut end = text.len().min(max);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    &text[..end]
}
