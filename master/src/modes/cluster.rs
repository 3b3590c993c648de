//! A run on the cluster: the gRPC server, its lease reaper and optional embedded workers
//! on loopback ([`Cluster`]), and the [`JobRunner`] that hands each generation's jobs to
//! the hub. The generation loop is the engine's own (`driver::drive`), the same one an
//! in-process run uses; results are merged by individual id, so the champion is the
//! in-process one.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Arc;

use anyhow::{Context, Result};
use eant_common::driver::{GenerationEvents, JobRunner, Outcomes, RunnerError};
use eant_common::exploit::ExploitJob;
use eant_common::explore::GenerationReport;
use eant_common::registry::Registry;
use eant_common::task::Task;
use eant_proto::MAX_MESSAGE_BYTES;
use eant_proto::auth::RequireToken;
use eant_proto::tls::ServerTls;
use eant_proto::v1::{self, coordinator_server::CoordinatorServer};
use eant_worker::WorkerOptions;
use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Server;
use tonic::transport::server::TcpIncoming;
use tonic_health::ServingStatus;

use crate::coordinator::CoordinatorService;
use crate::coordinator::hub::{Hub, HubSettings, Summary};
use crate::modes::stop::StopRequest;

/// How a cluster run is served: its address, workers, settings and security.
pub struct ClusterOptions {
    /// The run's id, for logs and the workers.
    pub run_id: String,
    /// The address the master listens on.
    pub listen: SocketAddr,
    /// In-process workers on loopback (0: wait for external ones).
    pub embedded_workers: usize,
    /// How the master treats its workers.
    pub hub: HubSettings,
    /// The token workers must present (none: loopback only).
    pub token: Option<String>,
    /// The master's certificate and key; embedded workers then reach it over a second,
    /// plaintext listener on loopback, so they need no CA.
    pub tls: Option<ServerTls>,
    /// The tasks embedded workers can build.
    pub registry: Registry,
    /// Ctrl-C or SIGTERM, once asked for: the run then ends after its last finished
    /// generation.
    pub stop: StopRequest,
    /// A second, plaintext listener for the gRPC health service alone: probes that
    /// cannot speak TLS (Kubernetes' grpc probe) reach a TLS master there.
    pub health_listen: Option<SocketAddr>,
}

type ServerTask = JoinHandle<Result<(), tonic::transport::Error>>;

/// Tells the servers to drain, and waits for them.
async fn stop_servers(
    stop: &tokio::sync::watch::Sender<bool>,
    servers: Vec<ServerTask>,
) -> Result<()> {
    let _ = stop.send(true);
    for server in servers {
        server
            .await
            .context("the server task")?
            .context("the server")?;
    }
    Ok(())
}

/// Accepted connections without Nagle's algorithm: a reply's header and data frames
/// would otherwise wait out the peer's delayed ACK (about 40 ms a call on Linux).
pub fn incoming(listener: TcpListener) -> TcpIncoming {
    TcpIncoming::from(listener).with_nodelay(Some(true))
}

/// Where in-process workers reach a listener: loopback when it listens on every address.
fn local_address(address: SocketAddr) -> SocketAddr {
    match address.ip() {
        IpAddr::V4(ip) if ip.is_unspecified() => (Ipv4Addr::LOCALHOST, address.port()).into(),
        IpAddr::V6(ip) if ip.is_unspecified() => (Ipv6Addr::LOCALHOST, address.port()).into(),
        _ => address,
    }
}

/// A master's servers, lease reaper and embedded workers, from `start` to `shutdown`.
pub struct Cluster {
    hub: Arc<Hub>,
    address: SocketAddr,
    options: ClusterOptions,
    health: tonic_health::server::HealthReporter,
    stop: tokio::sync::watch::Sender<bool>,
    servers: Vec<ServerTask>,
    reaper: JoinHandle<()>,
    workers: Vec<JoinHandle<Result<()>>>,
}

impl Cluster {
    /// A resumed run's status, until its first generation here: the checkpoint's last
    /// finished generation (its line of generations.jsonl).
    pub fn resumed_from(&self, last_line: &serde_json::Value) {
        let number = |key: &str| last_line[key].as_f64();
        if let (Some(generation), Some(best_error), Some(median_error)) = (
            last_line["generation"].as_u64(),
            number("best_error"),
            number("median_error"),
        ) {
            self.hub.set_summary(Summary {
                generation: generation as u32,
                best_error,
                median_error,
                population: last_line["population"].as_u64().unwrap_or(0) as u32,
            });
        }
    }

    /// Starts serving `task` (described to workers by `spec`) on the options' address.
    pub async fn start(
        task: Arc<dyn Task>,
        spec: v1::TaskSpec,
        options: ClusterOptions,
    ) -> Result<Self> {
        let hub = Hub::new(
            options.run_id.clone(),
            Arc::clone(&task),
            spec,
            options.hub.clone(),
        );
        let listener = TcpListener::bind(options.listen)
            .await
            .with_context(|| format!("cannot listen on {}", options.listen))?;
        let address = listener.local_addr()?;
        let service = InterceptedService::new(
            CoordinatorServer::new(CoordinatorService::new(Arc::clone(&hub)))
                .max_decoding_message_size(MAX_MESSAGE_BYTES)
                .max_encoding_message_size(MAX_MESSAGE_BYTES),
            RequireToken::new(options.token.clone()),
        );
        // Health answers without a token (for probes); reflection is behind it, like the
        // service.
        let (health, health_service) = tonic_health::server::health_reporter();
        for name in ["", "eant.v1.Coordinator"] {
            health
                .set_service_status(name, ServingStatus::Serving)
                .await;
        }
        let reflection = tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(eant_proto::FILE_DESCRIPTOR_SET)
            .build_v1()
            .context("building the reflection service")?;
        let reflection =
            InterceptedService::new(reflection, RequireToken::new(options.token.clone()));
        let (stop, stopped) = tokio::sync::watch::channel(false);
        let serve = |builder: Server, listener: TcpListener| -> ServerTask {
            let mut stopped = stopped.clone();
            tokio::spawn(
                builder
                    .http2_keepalive_interval(Some(std::time::Duration::from_secs(20)))
                    .add_service(health_service.clone())
                    .add_service(reflection.clone())
                    .add_service(service.clone())
                    .serve_with_incoming_shutdown(incoming(listener), async move {
                        let _ = stopped.wait_for(|stop| *stop).await;
                    }),
            )
        };
        let public = match &options.tls {
            Some(tls) => Server::builder()
                .tls_config(tls.config())
                .context("the TLS certificate and key")?,
            None => Server::builder(),
        };
        let mut servers = vec![serve(public, listener)];
        if let Some(health_address) = options.health_listen {
            let health_listener = TcpListener::bind(health_address)
                .await
                .with_context(|| format!("cannot listen on {health_address} for health"))?;
            let bound = health_listener.local_addr()?;
            let mut stopped = stopped.clone();
            servers.push(tokio::spawn(
                Server::builder()
                    .add_service(health_service.clone())
                    .serve_with_incoming_shutdown(incoming(health_listener), async move {
                        let _ = stopped.wait_for(|stop| *stop).await;
                    }),
            ));
            tracing::info!(run_id = hub.run_id(), address = %bound, "plaintext health listening");
        }
        let embedded_address = if options.tls.is_some() && options.embedded_workers > 0 {
            let internal = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))
                .await
                .context("cannot listen on loopback for the embedded workers")?;
            let internal_address = internal.local_addr()?;
            servers.push(serve(Server::builder(), internal));
            internal_address
        } else {
            local_address(address)
        };
        tracing::info!(run_id = hub.run_id(), %address, tls = options.tls.is_some(),
            workers = options.embedded_workers, "master listening");
        let reaper = {
            let hub = Arc::clone(&hub);
            let period = options.hub.lease_ttl / 4;
            tokio::spawn(async move {
                loop {
                    tokio::time::sleep(period).await;
                    hub.reap();
                }
            })
        };
        let workers: Vec<_> = (0..options.embedded_workers)
            .map(|i| {
                let options = WorkerOptions {
                    master: format!("http://{embedded_address}"),
                    name: format!("embedded-{i}"),
                    slots: 1,
                    threads: 1,
                    token: options.token.clone(),
                    tls: None,
                    registry: options.registry.clone(),
                    // The master is listening already; a refusal would be a bug, said soon.
                    connect_timeout: std::time::Duration::from_secs(10),
                };
                tokio::spawn(eant_worker::run(options, std::future::pending()))
            })
            .collect();
        Ok(Cluster {
            hub,
            address,
            options,
            health,
            stop,
            servers,
            reaper,
            workers,
        })
    }

    /// The address the master listens on.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The state the service shares with the generation loop, for the dashboard.
    pub fn hub(&self) -> Arc<Hub> {
        Arc::clone(&self.hub)
    }

    /// The runner of the generation loop: it blocks the calling thread (which must not be
    /// one of the runtime's) while the runtime serves the workers.
    pub fn runner(&mut self, runtime: tokio::runtime::Handle) -> ClusterRunner<'_> {
        ClusterRunner {
            cluster: self,
            runtime,
        }
    }

    /// Ends the run: workers learn it is over and leave; the servers go on (status,
    /// health) until [`Cluster::shutdown`]. After an interrupted run, embedded workers
    /// are not waited for (they may hold jobs).
    pub async fn end_run(&mut self, interrupted: bool) {
        let Cluster {
            hub,
            options,
            health,
            workers,
            ..
        } = self;
        hub.finish();
        health
            .set_service_status("eant.v1.Coordinator", ServingStatus::NotServing)
            .await;
        let workers = std::mem::take(workers);
        if interrupted {
            hub.wait_for_workers_to_leave(options.hub.max_wait).await;
            workers.iter().for_each(JoinHandle::abort);
        } else {
            hub.wait_for_workers_to_leave(options.hub.max_wait + options.hub.lease_ttl)
                .await;
            for worker in workers {
                match worker.await {
                    Ok(Ok(())) => {}
                    Ok(Err(err)) => {
                        tracing::warn!(error = %format!("{err:#}"), "an embedded worker failed")
                    }
                    Err(err) => tracing::warn!(error = %err, "an embedded worker panicked"),
                }
            }
        }
    }

    /// Stops serving: health says so, the servers drain.
    pub async fn shutdown(self) -> Result<()> {
        let Cluster {
            health,
            stop,
            servers,
            reaper,
            ..
        } = self;
        health
            .set_service_status("", ServingStatus::NotServing)
            .await;
        reaper.abort();
        stop_servers(&stop, servers).await
    }
}

/// Runs each generation's jobs on the cluster's workers, through the hub.
pub struct ClusterRunner<'c> {
    cluster: &'c mut Cluster,
    runtime: tokio::runtime::Handle,
}

impl JobRunner for ClusterRunner<'_> {
    fn run_generation(
        &mut self,
        generation: u32,
        jobs: Vec<ExploitJob>,
        events: &mut dyn GenerationEvents,
    ) -> Result<Outcomes, RunnerError> {
        let cluster = &mut *self.cluster;
        let hub = Arc::clone(&cluster.hub);
        hub.start_generation(generation, jobs);
        self.runtime.block_on(async {
            tokio::select! {
                outcomes = hub.generation_outcomes(&mut *events) => Ok(outcomes),
                signal = cluster.options.stop.asked() => {
                    // Jobs accepted as the stop came still reach the journal.
                    hub.report_done(&mut *events);
                    tracing::warn!(run_id = hub.run_id(), generation, signal = signal.name(),
                        "stop requested: ending the run after the last finished generation");
                    Err(RunnerError::Interrupted { generation })
                }
            }
        })
    }

    fn generation_finished(&mut self, report: &GenerationReport) {
        self.cluster.hub.set_summary(Summary {
            generation: report.generation,
            best_error: report.best_error,
            median_error: report.median_error,
            population: report.population as u32,
        });
    }
}
