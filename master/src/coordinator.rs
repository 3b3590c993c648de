//! The master's gRPC service (design section 6): workers register, long-poll for jobs,
//! renew their leases, and complete jobs; every result is verified by the master's own
//! fitness evaluation before it can reach the population.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use eant_common::exploit::{ExploitJob, RunResult};
use eant_common::task::Task;
use eant_proto::PROTOCOL_VERSION;
use eant_proto::convert::{job_to_wire, result_from_wire};
use eant_proto::v1::{self, coordinator_server::Coordinator};
use tokio::sync::Notify;
use tonic::{Request, Response, Status};

use crate::scheduler::{Completion, Requeued, Scheduler};

/// How the master treats its workers.
#[derive(Clone, Debug)]
pub struct HubSettings {
    pub lease_ttl: Duration,
    pub heartbeat_interval: Duration,
    pub max_attempts: u32,
    /// The longest a `NextJob` call may wait for work.
    pub max_wait: Duration,
}

impl HubSettings {
    /// Heartbeats six times per lease and long-polls for at most half of one, so that a
    /// live worker never loses a lease to timing.
    pub fn for_lease(lease_ttl: Duration) -> Self {
        HubSettings {
            lease_ttl,
            heartbeat_interval: lease_ttl / 6,
            max_attempts: 4,
            max_wait: (lease_ttl / 2).min(Duration::from_secs(20)),
        }
    }
}

#[derive(Debug)]
struct WorkerInfo {
    name: String,
    slots: u32,
    jobs_done: u64,
    last_seen: Instant,
}

/// The population figures `Status` reports.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    pub generation: u32,
    pub best_error: f64,
    pub median_error: f64,
    pub population: u32,
}

#[derive(Debug)]
struct HubState {
    scheduler: Scheduler,
    workers: BTreeMap<u64, WorkerInfo>,
    next_worker: u64,
    summary: Summary,
    finished: bool,
}

/// The state the service and the generation loop share.
pub struct Hub {
    run_id: String,
    task: Arc<dyn Task>,
    spec: v1::TaskSpec,
    fingerprint: String,
    settings: HubSettings,
    state: Mutex<HubState>,
    /// Woken when jobs are queued or the run ends (long-polls wait on it).
    jobs_ready: Notify,
    /// Woken when a job is done or given up (the generation loop waits on it).
    progress: Notify,
}

impl Hub {
    pub fn new(
        run_id: String,
        task: Arc<dyn Task>,
        spec: v1::TaskSpec,
        settings: HubSettings,
    ) -> Arc<Self> {
        let fingerprint = task.fingerprint();
        Arc::new(Hub {
            run_id,
            task,
            spec,
            fingerprint,
            state: Mutex::new(HubState {
                scheduler: Scheduler::new(settings.lease_ttl, settings.max_attempts),
                workers: BTreeMap::new(),
                next_worker: 1,
                summary: Summary::default(),
                finished: false,
            }),
            settings,
            jobs_ready: Notify::new(),
            progress: Notify::new(),
        })
    }

    fn lock(&self) -> MutexGuard<'_, HubState> {
        // A panic while holding the lock is a bug; its data is still consistent enough
        // to report, so recover rather than cascade.
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// Queues a generation's jobs.
    pub fn start_generation(&self, jobs: Vec<ExploitJob>) {
        self.lock().scheduler.start_generation(jobs);
        self.jobs_ready.notify_waiters();
    }

    /// Waits until every job of the generation is done or given up, calling `on_progress`
    /// (jobs ended, jobs) whenever that count grows; returns the outcomes by individual id.
    pub async fn generation_outcomes(
        &self,
        mut on_progress: impl FnMut(usize, usize),
    ) -> Vec<(u64, Option<Vec<RunResult>>)> {
        let mut reported = 0;
        loop {
            let notified = self.progress.notified();
            let mut notified = std::pin::pin!(notified);
            notified.as_mut().enable();
            let (ended, total) = {
                let mut state = self.lock();
                if state.scheduler.generation_done() {
                    let (ended, total) = state.scheduler.progress();
                    let outcomes = state.scheduler.take_outcomes();
                    drop(state);
                    if ended > reported {
                        on_progress(ended, total);
                    }
                    return outcomes;
                }
                state.scheduler.progress()
            };
            if ended > reported {
                reported = ended;
                on_progress(ended, total);
            }
            notified.await;
        }
    }

    pub fn set_summary(&self, summary: Summary) {
        self.lock().summary = summary;
    }

    /// Ends the run: long-polls return with `finished`, and workers leave.
    pub fn finish(&self) {
        self.lock().finished = true;
        self.jobs_ready.notify_waiters();
    }

    /// After `finish`: waits (at most `limit`) for the registered workers to learn that
    /// the run is over and leave, so that none is cut off mid-call.
    pub async fn wait_for_workers_to_leave(&self, limit: Duration) {
        let deadline = Instant::now() + limit;
        while !self.lock().workers.is_empty() && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Takes back expired leases; run periodically.
    pub fn reap(&self) {
        let now = Instant::now();
        let (requeued, lost) = {
            let mut state = self.lock();
            let requeued = state.scheduler.reap(now);
            // A worker silent for two leases is gone (killed, or cut off).
            let silent = 2 * self.settings.lease_ttl;
            let lost: Vec<(u64, String)> = state
                .workers
                .iter()
                .filter(|(_, w)| now.duration_since(w.last_seen) > silent)
                .map(|(&id, w)| (id, w.name.clone()))
                .collect();
            for (id, _) in &lost {
                state.workers.remove(id);
            }
            (requeued, lost)
        };
        for (worker, name) in &lost {
            tracing::warn!(run_id = %self.run_id, worker, %name, "worker lost");
        }
        self.log_requeued(&requeued, "lease expired");
        if !requeued.is_empty() {
            self.jobs_ready.notify_waiters();
            self.progress.notify_waiters();
        }
    }

    fn log_requeued(&self, requeued: &[Requeued], why: &str) {
        for r in requeued {
            match r.next_attempt {
                Some(attempt) => tracing::warn!(
                    run_id = %self.run_id, generation = r.generation, job = r.job_id,
                    worker = r.worker, attempt, reason = why, "job re-queued"
                ),
                None => tracing::error!(
                    run_id = %self.run_id, generation = r.generation, job = r.job_id,
                    worker = r.worker, reason = why, "job given up: attempts exhausted, the individual gets no result"
                ),
            }
        }
    }

    fn known_worker(&self, state: &mut HubState, worker: u64) -> Result<(), Status> {
        match state.workers.get_mut(&worker) {
            Some(info) => {
                info.last_seen = Instant::now();
                Ok(())
            }
            None => Err(Status::not_found(format!(
                "worker {worker} is not registered with run {} (register again)",
                self.run_id
            ))),
        }
    }

    fn check_fingerprint(&self, theirs: &str) -> Result<(), Status> {
        if theirs == self.fingerprint {
            return Ok(());
        }
        Err(Status::failed_precondition(format!(
            "task fingerprint mismatch: the worker's task {} is {theirs}, the master's is {}; \
             the two builds simulate different tasks",
            self.spec.name, self.fingerprint
        )))
    }

    /// Checks a job's results against the job and the master's own evaluation; the
    /// results to keep carry the master's errors.
    fn verify(
        &self,
        job: &ExploitJob,
        results: &[v1::RunResult],
    ) -> Result<Vec<RunResult>, String> {
        let runs = job.settings.runs;
        if results.len() != runs {
            return Err(format!(
                "{} results for a job of {runs} runs",
                results.len()
            ));
        }
        let weights = job.genome.weight_count();
        let mut evaluator = self
            .task
            .evaluator(&job.genome)
            .map_err(|e| e.to_string())?;
        let mut verified = Vec::with_capacity(runs);
        for (i, wire) in results.iter().enumerate() {
            let result = result_from_wire(wire).map_err(|e| e.to_string())?;
            if result.run as usize != i {
                return Err(format!("result {i} is labelled run {}", result.run));
            }
            if result.weights.len() != weights {
                return Err(format!(
                    "run {i} has {} weights; the structure has {weights}",
                    result.weights.len()
                ));
            }
            if let Some(w) = result.weights.iter().position(|w| !w.is_finite()) {
                return Err(format!("run {i}: weight {w} is not finite"));
            }
            let truth = evaluator
                .error(&result.weights)
                .map_err(|e| e.to_string())?;
            let claimed = result.error;
            if !(claimed.is_finite() && (claimed - truth).abs() <= 1e-9 * truth.abs().max(1e-300)) {
                return Err(format!(
                    "run {i} claims error {claimed}; the master computes {truth}"
                ));
            }
            verified.push(RunResult {
                error: truth,
                ..result
            });
        }
        Ok(verified)
    }
}

/// The tonic service over a shared hub.
#[derive(Clone)]
pub struct CoordinatorService {
    hub: Arc<Hub>,
}

impl CoordinatorService {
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
        let r = request.into_inner();
        if r.protocol_version != PROTOCOL_VERSION {
            tracing::warn!(run_id = %hub.run_id, name = %r.worker_name, version = r.protocol_version, "worker refused: protocol version");
            return Err(Status::failed_precondition(format!(
                "protocol version mismatch: the worker speaks {}, the master {PROTOCOL_VERSION}",
                r.protocol_version
            )));
        }
        if !r.task_fingerprint.is_empty() {
            hub.check_fingerprint(&r.task_fingerprint)?;
        }
        let mut state = hub.lock();
        let id = state.next_worker;
        state.next_worker += 1;
        state.workers.insert(
            id,
            WorkerInfo {
                name: r.worker_name.clone(),
                slots: r.slots,
                jobs_done: 0,
                last_seen: Instant::now(),
            },
        );
        drop(state);
        tracing::info!(run_id = %hub.run_id, worker = id, name = %r.worker_name, slots = r.slots, "worker joined");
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
            hub.known_worker(&mut state, r.worker_id)?;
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
        // Verification evaluates the task: CPU work, off the runtime.
        let verifier = Arc::clone(&hub);
        let results = r.results;
        let job_for_check = job.clone();
        let verdict =
            tokio::task::spawn_blocking(move || verifier.verify(&job_for_check, &results))
                .await
                .map_err(|e| Status::internal(format!("verification failed to run: {e}")))?;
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
        let s = &state.summary;
        Ok(Response::new(v1::StatusReply {
            run_id: hub.run_id.clone(),
            generation: s.generation,
            best_error: s.best_error,
            population: s.population,
            median_error: s.median_error,
            workers,
            queued_jobs: state.scheduler.queued() as u32,
            running_jobs: state.scheduler.running() as u32,
            finished: state.finished,
        }))
    }
}
