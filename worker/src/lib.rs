//! The worker (docs/protocol.md): registers with a master, builds the task it is told to
//! and checks its fingerprint, pulls jobs, runs each job's optimisations on dedicated
//! threads (never on the tokio runtime), heartbeats from an independent task, and
//! completes. A job the master cancels (or no longer knows) stops within an optimiser
//! iteration and frees its slot. On shutdown it stops pulling, finishes the jobs it
//! holds, and deregisters.

#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::future::Future;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use eant_common::exploit::{ExploitError, RunResult};
use eant_common::genome::MAX_GENES;
use eant_common::registry::Registry;
use eant_common::task::Task;
use eant_proto::auth::Bearer;
use eant_proto::convert::{job_from_wire, result_to_wire};
use eant_proto::tls::ClientTls;
use eant_proto::v1::{self, coordinator_client::CoordinatorClient};
use eant_proto::{MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use tokio::sync::{Semaphore, mpsc};
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;

pub mod cli;
pub mod logs;
mod retry;

use retry::{Backoff, is_transient};

/// What a worker needs to serve a master: where it is, how to reach it, how much to take on.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    /// The master's URL, e.g. `http://127.0.0.1:50051`.
    pub master: String,
    /// How this worker appears in the master's logs and status.
    pub name: String,
    /// Jobs held at once.
    pub slots: usize,
    /// Threads for the optimisations, shared by the slots.
    pub threads: usize,
    /// The master's shared token, if it requires one.
    pub token: Option<String>,
    /// The CA to trust the master with, for an `https://` master.
    pub tls: Option<ClientTls>,
    /// The tasks this worker can build.
    pub registry: Registry,
    /// How long a master that refuses connections is retried before the worker gives
    /// up (its first connection; once registered, a worker waits for its master to come
    /// back for as long as it runs).
    pub connect_timeout: Duration,
}

/// What is wrong with a master's address, found before any connection is tried.
#[derive(Debug, thiserror::Error)]
pub enum AddressError {
    /// Not a URL at all, or one without `http://` or `https://`.
    #[error(
        "the master's address `{url}` is not a URL of the form http://HOST:PORT or https://HOST:PORT{hint}"
    )]
    Malformed {
        /// The address as given.
        url: String,
        /// A suggestion, when the fault is plain (a missing scheme).
        hint: String,
    },
    /// The host name does not resolve.
    #[error("the master's host `{host}` (from {url}) does not resolve: {reason}")]
    Unresolvable {
        /// The address as given.
        url: String,
        /// Its host.
        host: String,
        /// The resolver's words.
        reason: String,
    },
}

/// Checks a master's URL, and resolves its host once: a typo is an error at once, never
/// a retry loop that cannot succeed.
pub async fn check_master_address(url: &str) -> Result<(), AddressError> {
    check_master_address_with(url, |host, port| async move {
        tokio::net::lookup_host((host.as_str(), port))
            .await
            .map(|addresses| addresses.count())
    })
    .await
}

/// [`check_master_address`] with the resolver given: (host, port) to how many
/// addresses, or the resolver's error.
async fn check_master_address_with<F, R>(url: &str, resolve: F) -> Result<(), AddressError>
where
    F: FnOnce(String, u16) -> R,
    R: Future<Output = std::io::Result<usize>>,
{
    let malformed = |hint: &str| AddressError::Malformed {
        url: url.to_string(),
        hint: hint.to_string(),
    };
    let uri: tonic::transport::Uri = url.parse().map_err(|_| malformed(""))?;
    let port = match uri.scheme_str() {
        Some("http") => uri.port_u16().unwrap_or(80),
        Some("https") => uri.port_u16().unwrap_or(443),
        Some(other) => return Err(malformed(&format!(" (not {other}://)"))),
        None => return Err(malformed(&format!("; did you mean http://{url}?"))),
    };
    let Some(host) = uri.host().filter(|h| !h.is_empty()) else {
        return Err(malformed(" (it names no host)"));
    };
    let host = host
        .trim_start_matches('[')
        .trim_end_matches(']')
        .to_string();
    let unresolvable = |reason: String| AddressError::Unresolvable {
        url: url.to_string(),
        host: host.clone(),
        reason,
    };
    match resolve(host.clone(), port).await {
        Ok(0) => Err(unresolvable("no address".into())),
        Ok(_) => Ok(()),
        Err(err) => Err(unresolvable(err.to_string())),
    }
}

/// Builds the task a master names with this build's registration of it; the fingerprint
/// check then proves the two builds simulate the same task.
pub fn build_task(registry: &Registry, spec: &v1::TaskSpec) -> Result<Arc<dyn Task>> {
    eant_proto::convert::task_from_wire(registry, spec)
        .with_context(|| format!("the master's task {:?}", spec.name))
}

/// Connects to the master, retrying a refused or failed connection with growing waits
/// until `give_up_after` has passed, each attempt logged with its cause.
async fn connect(
    master: &str,
    tls: Option<&ClientTls>,
    backoff: &mut Backoff,
    give_up_after: Duration,
) -> Result<Channel> {
    let endpoint = eant_proto::tls::endpoint(master, tls)?
        .connect_timeout(Duration::from_secs(5))
        .http2_keep_alive_interval(Duration::from_secs(20))
        .keep_alive_while_idle(true);
    let started = tokio::time::Instant::now();
    let mut attempt = 0u32;
    loop {
        attempt += 1;
        match endpoint.connect().await {
            Ok(channel) => {
                backoff.reset();
                return Ok(channel);
            }
            // A certificate the worker does not trust will not heal by retrying.
            Err(err) if is_tls_failure(&err) => {
                bail!(
                    "the TLS handshake with {master} failed: {}",
                    error_chain(&err)
                )
            }
            Err(err) => {
                let cause = error_chain(&err);
                let waited = started.elapsed();
                if waited >= give_up_after {
                    bail!(
                        "cannot connect to the master at {master}: {attempt} attempts in {} s \
                         failed (--connect-timeout {} s); the last: {cause}",
                        waited.as_secs(),
                        give_up_after.as_secs()
                    );
                }
                let delay = backoff.next().min(give_up_after - waited);
                tracing::warn!(
                    master,
                    attempt,
                    cause = %cause,
                    retry_in_ms = delay.as_millis() as u64,
                    give_up_in_s = (give_up_after - waited).as_secs(),
                    "cannot connect to the master; retrying"
                );
                tokio::time::sleep(delay).await;
            }
        }
    }
}

/// tokio-rustls reports handshake failures as `InvalidData` I/O errors.
fn is_tls_failure(err: &(dyn std::error::Error + 'static)) -> bool {
    let mut source = Some(err);
    while let Some(err) = source {
        if let Some(io) = err.downcast_ref::<std::io::Error>()
            && io.kind() == std::io::ErrorKind::InvalidData
        {
            return true;
        }
        source = err.source();
    }
    false
}

fn error_chain(err: &(dyn std::error::Error + 'static)) -> String {
    let causes = std::iter::successors(Some(err), |e| e.source()).map(|e| e.to_string());
    cli::each_cause_once(causes)
}

type Client = CoordinatorClient<InterceptedService<Channel, Bearer>>;

/// Registers again (after the master dropped this worker, or a new master took over the
/// address), retrying while the master is away; returns the new id.
async fn register_again(
    rpc: &mut Client,
    request: v1::RegisterRequest,
    backoff: &mut Backoff,
) -> Result<u64> {
    loop {
        match rpc.register(request.clone()).await {
            Ok(reply) => return Ok(reply.into_inner().worker_id),
            Err(status) if is_transient(&status) => {
                let wait = backoff.next();
                tracing::warn!(error = %status, retry_in_ms = wait.as_millis() as u64, "registering again: master unavailable");
                tokio::time::sleep(wait).await;
            }
            Err(status) => return Err(status).context("registering again with the master"),
        }
    }
}

fn client(channel: Channel, token: Bearer) -> Client {
    CoordinatorClient::with_interceptor(channel, token)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// How a job ended on this worker.
enum Outcome {
    /// The runs' results, for the master.
    Done(Vec<RunResult>),
    /// Why the job could not be run, for the master.
    Failed(String),
    /// The master cancelled it (or no longer knew it): nothing to report.
    Cancelled,
}

/// A finished job on its way to `Complete`; its slot is freed once it is sent.
struct Finished {
    job_id: u64,
    attempt: u32,
    outcome: Outcome,
    _slot: tokio::sync::OwnedSemaphorePermit,
}

/// A running job: the worker id it was leased under, and the flag that cancels it.
type RunningJob = (u64, Arc<AtomicBool>);

/// The jobs running here, by (job id, attempt): a job re-queued and leased to this
/// worker again runs beside its older attempt.
#[derive(Clone, Default)]
struct Running(Arc<Mutex<BTreeMap<(u64, u32), RunningJob>>>);

/// Which running jobs to cancel.
enum Cancel<'a> {
    /// These job ids (the master's heartbeat reply).
    Jobs(&'a [u64]),
    /// Every job leased under this worker id (a master that no longer knows it).
    LeasedTo(u64),
}

impl Running {
    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<(u64, u32), RunningJob>> {
        self.0.lock().expect("no panics holding it")
    }

    fn start(&self, job_id: u64, attempt: u32, worker_id: u64) -> Arc<AtomicBool> {
        let flag = Arc::new(AtomicBool::new(false));
        self.lock()
            .insert((job_id, attempt), (worker_id, Arc::clone(&flag)));
        flag
    }

    fn end(&self, job_id: u64, attempt: u32) {
        self.lock().remove(&(job_id, attempt));
    }

    /// The distinct job ids, for the heartbeat.
    fn job_ids(&self) -> Vec<u64> {
        let mut ids: Vec<u64> = self.lock().keys().map(|&(id, _)| id).collect();
        ids.dedup();
        ids
    }

    /// Raises the flags of the jobs `which` names; returns the ids newly cancelled.
    fn cancel(&self, which: Cancel<'_>) -> Vec<u64> {
        let mut cancelled = Vec::new();
        for (&(id, _), (leased_to, flag)) in self.lock().iter() {
            let named = match which {
                Cancel::Jobs(ids) => ids.contains(&id),
                Cancel::LeasedTo(worker) => *leased_to == worker,
            };
            if named && !flag.swap(true, Ordering::Relaxed) {
                cancelled.push(id);
            }
        }
        cancelled.dedup();
        cancelled
    }
}

/// Runs a worker until the master's run ends or `shutdown` resolves.
pub async fn run(options: WorkerOptions, shutdown: impl Future<Output = ()>) -> Result<()> {
    let mut shutdown = std::pin::pin!(shutdown);
    check_master_address(&options.master).await?;
    let mut connecting = Backoff::new(&options.name);
    let channel = tokio::select! {
        channel = connect(&options.master, options.tls.as_ref(), &mut connecting,
            options.connect_timeout) => channel?,
        () = &mut shutdown => return Ok(()),
    };
    let token = Bearer::new(options.token.as_deref()).map_err(anyhow::Error::msg)?;
    let mut rpc = client(channel, token.clone());
    let slots = options.slots.max(1);
    let register = |task_fingerprint: String| v1::RegisterRequest {
        protocol_version: PROTOCOL_VERSION,
        worker_name: options.name.clone(),
        slots: slots as u32,
        task_fingerprint,
        tasks: options
            .registry
            .names()
            .iter()
            .map(|n| n.to_string())
            .collect(),
    };
    // A master that goes away between the connection and the registration (killed,
    // restarting) is waited for: connecting again retries while the address refuses. A
    // transport error that comes back on a fresh connection is most likely plaintext
    // spoken to a TLS listener, and is reported as such at once.
    let mut fresh_connections = 0;
    let reply = loop {
        let status = tokio::select! {
            reply = rpc.register(register(String::new())) => match reply {
                Ok(reply) => break reply.into_inner(),
                Err(status) => status,
            },
            () = &mut shutdown => return Ok(()),
        };
        if is_transient(&status) && fresh_connections < 2 {
            fresh_connections += 1;
            tracing::warn!(error = %status, "registering failed; connecting again");
            let channel = tokio::select! {
                channel = connect(&options.master, options.tls.as_ref(), &mut connecting,
                    options.connect_timeout) => channel?,
                () = &mut shutdown => return Ok(()),
            };
            rpc = client(channel, token.clone());
            continue;
        }
        // A plaintext client talking to a TLS listener sees only a transport error
        // (which one depends on timing), never a reply of the master's.
        let from_transport = matches!(
            status.code(),
            tonic::Code::Internal
                | tonic::Code::Unknown
                | tonic::Code::Unavailable
                | tonic::Code::Cancelled
        );
        let hint = if options.master.starts_with("http://") && from_transport {
            " (if the master uses TLS, connect with https:// and --tls-ca)"
        } else {
            ""
        };
        // The master's own words, unescaped: they say what to do.
        bail!(
            "registering with the master at {}{hint}: {:?}: {}",
            options.master,
            status.code(),
            status.message()
        );
    };
    // The id changes if the master drops this worker as lost and it registers again.
    let id = Arc::new(AtomicU64::new(reply.worker_id));
    let worker_id = reply.worker_id;
    let spec = reply.task.context("the master sent no task spec")?;
    let registry = options.registry.clone();
    let task = tokio::task::spawn_blocking(move || build_task(&registry, &spec)).await??;
    let fingerprint = task.fingerprint();
    // Every event from here on names the run: a worker's log is read beside its master's.
    let run_id: Arc<str> = reply.run_id.clone().into();
    tracing::info!(worker = worker_id, run_id = %run_id, task = task.name(), %fingerprint, "registered");

    let running = Running::default();
    let heartbeat = {
        let (mut rpc, running, id) = (rpc.clone(), running.clone(), Arc::clone(&id));
        let run_id = Arc::clone(&run_id);
        let interval = Duration::from_millis(reply.heartbeat_interval_ms.max(100));
        tokio::spawn(async move {
            let mut ticks = tokio::time::interval(interval);
            // One warning per outage, not one per tick.
            let mut failing = false;
            loop {
                ticks.tick().await;
                let worker_id = id.load(Ordering::Relaxed);
                let running_job_ids = running.job_ids();
                let reply = rpc
                    .heartbeat(v1::HeartbeatRequest {
                        worker_id,
                        running_job_ids,
                    })
                    .await;
                // Jobs the master no longer wants from us: re-queued after a lost lease and
                // done elsewhere, given up, or of a generation that has ended. A master that
                // does not know this worker id has re-queued every job leased under it (and
                // the worker registers again, under a new id, for new ones).
                let cancelled = match &reply {
                    Ok(reply) => running.cancel(Cancel::Jobs(&reply.get_ref().cancel_job_ids)),
                    Err(status) if status.code() == tonic::Code::NotFound => {
                        running.cancel(Cancel::LeasedTo(worker_id))
                    }
                    Err(_) => Vec::new(),
                };
                if !cancelled.is_empty() {
                    tracing::info!(worker = worker_id, run_id = %run_id, jobs = ?cancelled,
                        "jobs cancelled by the master; stopping them after their current iteration");
                }
                match reply {
                    Err(err) if !failing => {
                        failing = true;
                        tracing::warn!(worker = worker_id, run_id = %run_id, error = %err, "heartbeat failed; retrying each interval");
                    }
                    Ok(_) if failing => {
                        failing = false;
                        tracing::info!(worker = worker_id, run_id = %run_id, "heartbeats answered again");
                    }
                    _ => {}
                }
            }
        })
    };
    let (done_tx, mut done_rx) = mpsc::unbounded_channel::<Finished>();
    let lease_ttl = Duration::from_millis(reply.lease_ttl_ms.max(100));
    let completer = {
        let (mut rpc, running, id) = (rpc.clone(), running.clone(), Arc::clone(&id));
        let run_id = Arc::clone(&run_id);
        tokio::spawn(async move {
            while let Some(done) = done_rx.recv().await {
                let worker_id = id.load(Ordering::Relaxed);
                let (results, failure) = match &done.outcome {
                    Outcome::Done(results) => {
                        (results.iter().map(result_to_wire).collect(), String::new())
                    }
                    Outcome::Failed(failure) => (Vec::new(), failure.clone()),
                    Outcome::Cancelled => {
                        tracing::info!(worker = worker_id, run_id = %run_id, job = done.job_id,
                            attempt = done.attempt, "cancelled job stopped; its slot is free");
                        running.end(done.job_id, done.attempt);
                        continue;
                    }
                };
                let request = v1::CompleteRequest {
                    worker_id,
                    job_id: done.job_id,
                    attempt: done.attempt,
                    results,
                    failure,
                };
                // A network blip must not waste a finished job: retry for about a lease.
                // Past that the master has re-queued it, and a new master would not know
                // the job at all.
                let mut backoff = Backoff::new(&format!("{worker_id}/{}", done.job_id));
                let give_up = tokio::time::Instant::now() + lease_ttl;
                loop {
                    match rpc.complete(request.clone()).await {
                        Ok(reply) if !reply.get_ref().accepted => {
                            tracing::warn!(worker = worker_id, run_id = %run_id, job = done.job_id, reason = %reply.get_ref().reason, "result not accepted");
                        }
                        Ok(_) => {
                            tracing::debug!(worker = worker_id, run_id = %run_id, job = done.job_id, "job completed")
                        }
                        Err(err) if is_transient(&err) && tokio::time::Instant::now() < give_up => {
                            tokio::time::sleep(backoff.next()).await;
                            continue;
                        }
                        Err(err) => {
                            tracing::warn!(worker = worker_id, run_id = %run_id, job = done.job_id, error = %err, "completing failed; the result is dropped")
                        }
                    }
                    break;
                }
                running.end(done.job_id, done.attempt);
            }
        })
    };

    let free = Arc::new(Semaphore::new(slots));
    let mut backoff = Backoff::new(&options.name);
    let threads_per_job = (options.threads / slots).max(1);
    loop {
        let worker_id = id.load(Ordering::Relaxed);
        let first = tokio::select! {
            permit = Arc::clone(&free).acquire_owned() => permit.expect("never closed"),
            () = &mut shutdown => break,
        };
        let mut permits = vec![first];
        while let Ok(more) = Arc::clone(&free).try_acquire_owned() {
            permits.push(more);
        }
        let request = v1::NextJobRequest {
            worker_id,
            free_slots: permits.len() as u32,
            wait_ms: 10_000,
            task_fingerprint: fingerprint.clone(),
        };
        let reply = tokio::select! {
            reply = rpc.next_job(request) => reply,
            () = &mut shutdown => break,
        };
        let reply = match reply {
            Ok(reply) => {
                backoff.reset();
                reply.into_inner()
            }
            Err(status) if is_transient(&status) => {
                // The master is away (crashed, restarting, cut off): it holds the run's
                // state, this worker none that matters, so wait for it to come back.
                drop(permits);
                let wait = backoff.next();
                tracing::warn!(worker = worker_id, run_id = %run_id, error = %status, retry_in_ms = wait.as_millis() as u64, "master unavailable; retrying");
                tokio::select! {
                    () = tokio::time::sleep(wait) => {}
                    () = &mut shutdown => break,
                }
                continue;
            }
            Err(status) if status.code() == tonic::Code::NotFound => {
                // The master dropped us as lost (e.g. we were paused), or a new master
                // resumed the run on this address: join again. Jobs held under the old id
                // were re-queued by the master already.
                drop(permits);
                tracing::warn!(worker = worker_id, run_id = %run_id, error = %status, "the master does not know this worker; registering again");
                let new_id = tokio::select! {
                    new_id = register_again(&mut rpc, register(fingerprint.clone()), &mut backoff) => new_id?,
                    () = &mut shutdown => break,
                };
                id.store(new_id, Ordering::Relaxed);
                tracing::info!(worker = new_id, run_id = %run_id, "registered again");
                continue;
            }
            Err(status) => {
                heartbeat.abort();
                return Err(status).context("asking for jobs");
            }
        };
        if reply.finished {
            tracing::info!(worker = worker_id, run_id = %run_id, "the run is over");
            break;
        }
        for job in reply.jobs {
            let slot = permits.pop().expect("no more jobs than free slots");
            let (job_id, attempt) = (job.job_id, job.attempt);
            let cancel = running.start(job_id, attempt, worker_id);
            let (task, done_tx, run_id) = (Arc::clone(&task), done_tx.clone(), Arc::clone(&run_id));
            // A dedicated thread: optimisations never run on the runtime.
            std::thread::spawn(move || {
                let outcome = match job_from_wire(&job, MAX_GENES) {
                    Ok((_, _, exploit)) => {
                        match exploit.run_all_until(task.as_ref(), threads_per_job, &cancel) {
                            Ok(results) => Outcome::Done(results),
                            Err(ExploitError::Cancelled { .. }) => Outcome::Cancelled,
                            Err(err) => {
                                tracing::error!(worker = worker_id, run_id = %run_id, job = job_id, error = %err, "job failed");
                                Outcome::Failed(format!("the job failed: {err}"))
                            }
                        }
                    }
                    Err(err) => {
                        tracing::error!(worker = worker_id, run_id = %run_id, job = job_id, error = %err, "malformed job");
                        Outcome::Failed(format!("a malformed job: {err}"))
                    }
                };
                // The master re-queues a failed job (up to its attempt limit).
                let _ = done_tx.send(Finished {
                    job_id,
                    attempt,
                    outcome,
                    _slot: slot,
                });
            });
        }
    }
    // Finish what we hold (its results are still useful), then leave.
    drop(done_tx);
    completer.await.ok();
    heartbeat.abort();
    let worker_id = id.load(Ordering::Relaxed);
    rpc.deregister(v1::DeregisterRequest { worker_id })
        .await
        .ok();
    tracing::info!(worker = worker_id, run_id = %run_id, "deregistered");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checked(url: &str, resolved: std::io::Result<usize>) -> Result<(), AddressError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .build()
            .unwrap();
        runtime.block_on(check_master_address_with(url, |_, _| async { resolved }))
    }

    #[test]
    fn a_master_address_is_checked_before_any_connection() {
        assert!(checked("http://127.0.0.1:50051", Ok(1)).is_ok());
        assert!(checked("https://master.example:443", Ok(2)).is_ok());
        let said = |url: &str, resolved| checked(url, resolved).unwrap_err().to_string();
        let no_scheme = said("127.0.0.1:50051", Ok(1));
        assert!(
            no_scheme.contains("did you mean http://127.0.0.1:50051?"),
            "{no_scheme}"
        );
        let scheme = said("ftp://host:1", Ok(1));
        assert!(scheme.contains("not ftp://"), "{scheme}");
        let spaces = said("not a url", Ok(1));
        assert!(spaces.contains("`not a url` is not a URL"), "{spaces}");
        let unknown = said(
            "http://no-such-host:50051",
            Err(std::io::Error::other(
                "failed to lookup address information",
            )),
        );
        assert!(
            unknown.contains("host `no-such-host`")
                && unknown.contains("does not resolve")
                && unknown.contains("failed to lookup"),
            "{unknown}"
        );
        assert!(said("http://empty:1", Ok(0)).contains("no address"));
    }
}
