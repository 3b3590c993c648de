//! What a run serves while it runs, on a runtime of its own: the cluster's gRPC servers
//! and embedded workers (unless in process) and the dashboard (with `--http`), and the
//! token and TLS they listen with.

use std::sync::Arc;

use anyhow::{Context, Result, bail};
use eant_common::driver::{DriverError, RunSummary, ThreadPool, drive};
use eant_common::explore::Exploration;
use eant_common::task::Task;

use crate::dashboard::metrics::Metrics;
use crate::dashboard::{Dashboard, DashboardOptions, Phase, RunView};
use crate::modes::run::RunArgs;
use crate::modes::stop::StopRequest;
use crate::outputs::reporter::FileReporter;

/// How the master listens: its token and TLS, from the command line.
pub(crate) struct Listen {
    pub(crate) token: Option<String>,
    pub(crate) tls: Option<eant_proto::tls::ServerTls>,
}

impl Listen {
    /// Beyond loopback a master needs a token, and should have TLS.
    pub(crate) fn of(args: &RunArgs) -> Result<Self> {
        let token = eant_proto::auth::resolve_token(args.token.clone(), args.token_file.as_deref())
            .map_err(anyhow::Error::msg)?;
        let tls = match (&args.tls_cert, &args.tls_key) {
            (Some(cert), Some(key)) => Some(eant_proto::tls::ServerTls::from_files(cert, key)?),
            _ => None,
        };
        if !args.listen.ip().is_loopback() && token.is_none() {
            bail!(
                "refusing to listen on {} without a token: bind a loopback address (the default)",
                args.listen
            );
        }
        if let Some(http) = args.http
            && !http.ip().is_loopback()
            && token.is_none()
        {
            bail!(
                "refusing to serve the dashboard on {http} without a token: bind a loopback \
                 address, or give --token"
            );
        }
        if !args.listen.ip().is_loopback() && tls.is_none() {
            tracing::warn!(listen = %args.listen,
                "no TLS: the token and the jobs cross the network in plaintext (see --tls-cert)");
        }
        Ok(Listen { token, tls })
    }
}

/// What a run serves, on a runtime of its own: the cluster (unless in process) and the
/// dashboard (with --http). An in-process run without a dashboard has neither.
pub(crate) struct Serving {
    runtime: Option<tokio::runtime::Runtime>,
    pub(crate) cluster: Option<crate::modes::cluster::Cluster>,
    dashboard: Option<Dashboard>,
    view: Option<Arc<RunView>>,
}

impl Serving {
    /// A runtime if anything is to be served.
    pub(crate) fn runtime(needed: bool) -> Result<Self> {
        let runtime = needed
            .then(|| {
                tokio::runtime::Builder::new_multi_thread()
                    .enable_all()
                    .build()
                    .context("starting the runtime")
            })
            .transpose()?;
        Ok(Serving {
            runtime,
            cluster: None,
            dashboard: None,
            view: None,
        })
    }

    pub(crate) fn handle(&self) -> tokio::runtime::Handle {
        self.runtime
            .as_ref()
            .expect("a runtime for what is served")
            .handle()
            .clone()
    }

    /// Binds the master's address and starts its servers and embedded workers.
    pub(crate) fn start_cluster(
        &mut self,
        task: Arc<dyn Task>,
        spec: eant_proto::v1::TaskSpec,
        options: crate::modes::cluster::ClusterOptions,
    ) -> Result<&crate::modes::cluster::Cluster> {
        let cluster = self
            .handle()
            .block_on(crate::modes::cluster::Cluster::start(task, spec, options))?;
        Ok(self.cluster.insert(cluster))
    }

    /// Serves the dashboard on `address`; returns its URL.
    pub(crate) fn start_dashboard(
        &mut self,
        address: std::net::SocketAddr,
        token: Option<String>,
        description: serde_json::Value,
        reporter: &mut FileReporter,
        champion: Option<(&eant_common::genome::Genome, u64)>,
    ) -> Result<String> {
        let (metrics, hub) = match &self.cluster {
            Some(cluster) => {
                let hub = cluster.hub();
                (hub.metrics(), Some(hub))
            }
            None => (Arc::new(Metrics::new()), None),
        };
        let view = RunView::new(description, metrics, hub);
        reporter.observe(Arc::clone(&view), champion);
        let options = DashboardOptions {
            listen: address,
            token,
        };
        let dashboard = self
            .handle()
            .block_on(Dashboard::start(options, Arc::clone(&view)))?;
        let url = dashboard.url();
        self.dashboard = Some(dashboard);
        self.view = Some(view);
        Ok(url)
    }

    /// The generation loop on this thread: its jobs through the cluster, or on a pool of
    /// `threads` threads in process.
    pub(crate) fn drive(
        &mut self,
        task: &dyn Task,
        exploration: Exploration,
        threads: usize,
        stop: &StopRequest,
        reporter: &mut FileReporter,
    ) -> Result<RunSummary, DriverError> {
        let runtime = self.runtime.as_ref().map(|r| r.handle().clone());
        match (&mut self.cluster, runtime) {
            (Some(cluster), Some(handle)) => {
                drive(task, exploration, &mut cluster.runner(handle), reporter)
            }
            _ => {
                let mut pool = ThreadPool::new(task, threads).stopped_by(stop.flag());
                drive(task, exploration, &mut pool, reporter)
            }
        }
    }

    /// The workers learn that the run is over and leave.
    pub(crate) fn end_run(&mut self, interrupted: bool) {
        if let (Some(runtime), Some(cluster)) = (&self.runtime, &mut self.cluster) {
            runtime.block_on(cluster.end_run(interrupted));
        }
    }

    pub(crate) fn set_phase(&self, phase: Phase) {
        if let Some(view) = &self.view {
            view.set_phase(phase);
        }
    }

    /// Serves status, health and the dashboard until a stop is asked for.
    pub(crate) fn linger(&self, run_id: &str, stop: &StopRequest) {
        let Some(runtime) = &self.runtime else {
            tracing::info!(
                run_id,
                "--linger: nothing is served (in process, no --http)"
            );
            return;
        };
        self.set_phase(Phase::Lingering);
        tracing::info!(
            run_id,
            "run finished; lingering: serving status, health and the dashboard until SIGTERM or Ctrl-C"
        );
        let signal = runtime.block_on(stop.asked());
        tracing::info!(run_id, signal = signal.name(), "lingering ended");
    }

    /// Stops serving.
    pub(crate) fn close(self) -> Result<()> {
        let Some(runtime) = self.runtime else {
            return Ok(());
        };
        if let Some(cluster) = self.cluster {
            runtime.block_on(cluster.shutdown())?;
        }
        if let Some(dashboard) = self.dashboard {
            runtime.block_on(dashboard.stop())?;
        }
        Ok(())
    }
}
