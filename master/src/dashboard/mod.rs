//! The run seen from a browser (`run --http ADDR`): one page, its assets compiled in, that
//! polls `/api/state`; the champion drawn (`/api/champion.svg`); Prometheus metrics
//! (`/metrics`); and an open `/healthz`. [`RunView`] is what the page shows, kept up to
//! date by the run's reporter and, on a cluster, read off the hub.

pub mod metrics;
mod server;

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use eant_common::driver::Progress;
use eant_common::explore::Snapshot;
use eant_common::genome::Genome;

use crate::coordinator::hub::Hub;
use crate::dashboard::metrics::Metrics;
use crate::outputs::progress::Rates;
use crate::tools::draw::Drawing;

pub use server::{Dashboard, DashboardOptions};

/// Where a run is in its life, as the page says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Running generations.
    Running,
    /// Ended at its configured stop.
    Finished,
    /// Ended by a stop request, resumable.
    Stopped,
    /// Ended, and serving until a stop is asked for (`--linger`).
    Lingering,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Running => "running",
            Phase::Finished => "finished",
            Phase::Stopped => "stopped",
            Phase::Lingering => "lingering",
        }
    }
}

#[derive(Debug)]
struct ViewState {
    run: serde_json::Value,
    phase: Phase,
    generations: Vec<serde_json::Value>,
    population: Vec<serde_json::Value>,
    champion_svg: Option<String>,
    champion: Option<serde_json::Value>,
    progress: Option<serde_json::Value>,
    /// Evaluations of the finished generations.
    finished_fevals: u64,
}

/// What the dashboard shows of a run: shared by the reporter (which writes it) and the
/// HTTP server (which reads it).
pub struct RunView {
    state: Mutex<ViewState>,
    metrics: Arc<Metrics>,
    hub: Option<Arc<Hub>>,
    /// The last `/api/state` body and when it was made: however many browsers poll, the
    /// state is put together at most once per `FRESH_FOR`.
    body: Mutex<Option<(Instant, Arc<String>)>>,
}

/// How long a state body is served as it is (a page polls every second).
const FRESH_FOR: std::time::Duration = std::time::Duration::from_millis(250);

fn rounded(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

impl RunView {
    /// A view of the run described by `run` (its id, task, seed, folder, settings…),
    /// exporting `metrics`, with the cluster's `hub` if it runs on one.
    pub fn new(run: serde_json::Value, metrics: Arc<Metrics>, hub: Option<Arc<Hub>>) -> Arc<Self> {
        Arc::new(RunView {
            state: Mutex::new(ViewState {
                run,
                phase: Phase::Running,
                generations: Vec::new(),
                population: Vec::new(),
                champion_svg: None,
                champion: None,
                progress: None,
                finished_fevals: 0,
            }),
            metrics,
            hub,
            body: Mutex::new(None),
        })
    }

    fn lock(&self) -> MutexGuard<'_, ViewState> {
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The metrics this view exports.
    pub fn metrics(&self) -> &Metrics {
        &self.metrics
    }

    /// Adds a key to the run's description (its files, once known, say).
    pub fn describe(&self, key: &str, value: serde_json::Value) {
        self.lock().run[key] = value;
    }

    /// A finished generation: its line of `generations.jsonl`, and the champion so far.
    pub fn generation(&self, line: &serde_json::Value, champion: &Genome, champion_id: u64) {
        let mut state = self.lock();
        state.generations.push(line.clone());
        let number = |key: &str| line[key].as_f64();
        let generation = line["generation"].as_u64().unwrap_or(0);
        let m = &self.metrics;
        m.generation.set(generation as i64);
        m.generations_finished.set(state.generations.len() as i64);
        m.best_error.set(number("best_error").unwrap_or(f64::NAN));
        m.median_error
            .set(number("median_error").unwrap_or(f64::NAN));
        if let Some(heldout) = number("champion_heldout_error") {
            m.heldout_error.set(heldout);
        }
        let fevals = line["fevals"].as_u64().unwrap_or(0);
        state.finished_fevals = fevals;
        m.evaluations_reach(fevals);
        // An individual's genome never changes: draw a champion once.
        if state.champion.as_ref().map(|c| &c["id"]) != Some(&champion_id.into()) {
            state.champion_svg = Some(Drawing::of(champion).svg());
        }
        state.champion = Some(serde_json::json!({
            "id": champion_id,
            "neurons": champion.neuron_count(),
            "weights": champion.weight_count(),
            "generation": generation,
        }));
        state.progress = None;
    }

    /// A resumed run's finished generations, from its checkpoint.
    pub fn resumed(&self, history: &[serde_json::Value], champion: Option<(&Genome, u64)>) {
        let Some((last, before)) = history.split_last() else {
            return;
        };
        self.lock().generations.extend_from_slice(before);
        match champion {
            Some((genome, id)) => self.generation(last, genome, id),
            None => self.lock().generations.push(last.clone()),
        }
    }

    /// More of generation `generation`'s work has ended, at `rates`, `elapsed` into it
    /// (as the run's progress display reckons them).
    pub fn progress(
        &self,
        generation: u32,
        progress: &Progress,
        rates: &Rates,
        elapsed: std::time::Duration,
    ) {
        let mut state = self.lock();
        state.progress = Some(serde_json::json!({
            "generation": generation,
            "ended": progress.ended,
            "total": progress.total,
            "unit": progress.unit,
            "fevals": progress.fevals,
            "evals_per_second": rounded(rates.evals_per_second),
            "eta_seconds": rates.eta_seconds.map(rounded),
            "elapsed_seconds": rounded(elapsed.as_secs_f64()),
        }));
        self.metrics.generation.set(i64::from(generation));
        self.metrics
            .evaluations_reach(state.finished_fevals + progress.fevals);
    }

    /// The population after a generation (best first).
    pub fn population(&self, snapshot: &Snapshot) {
        let finished = snapshot.generation.saturating_sub(1);
        let rows = snapshot
            .population
            .iter()
            .map(|i| {
                serde_json::json!({
                    "id": i.id,
                    "parent": i.parent,
                    "generation": i.generation,
                    "neurons": i.genome.neuron_count(),
                    "weights": i.genome.weight_count(),
                    "error": i.error,
                    "new": i.generation == finished && snapshot.generation > 0,
                })
            })
            .collect();
        self.lock().population = rows;
    }

    /// The run has ended (or lingers).
    pub fn set_phase(&self, phase: Phase) {
        self.lock().phase = phase;
    }

    /// Everything the page shows, as one JSON object.
    pub fn state_json(&self) -> serde_json::Value {
        let cluster = self.hub.as_ref().map(|hub| hub.dashboard());
        let state = self.lock();
        let mut view = serde_json::json!({
            "run": state.run,
            "phase": state.phase.name(),
            "generations": state.generations,
            "population": state.population,
            "champion": state.champion,
            "progress": state.progress,
        });
        if let Some(cluster) = cluster {
            view["cluster"] = cluster;
        }
        view
    }

    /// `state_json` as text, made anew at most once per `FRESH_FOR`.
    pub fn state_body(&self) -> Arc<String> {
        let mut body = self
            .body
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some((made, text)) = body.as_ref()
            && made.elapsed() < FRESH_FOR
        {
            return Arc::clone(text);
        }
        let text = Arc::new(self.state_json().to_string());
        *body = Some((Instant::now(), Arc::clone(&text)));
        text
    }

    /// The champion's drawing, once a generation has finished.
    pub fn champion_svg(&self) -> Option<String> {
        self.lock().champion_svg.clone()
    }

    /// The metrics as Prometheus text, the gauges read off the cluster first.
    pub fn metrics_text(&self) -> String {
        if let Some(hub) = &self.hub {
            let running = hub.refresh_metrics();
            let finished = self.lock().finished_fevals;
            self.metrics.evaluations_reach(finished + running);
        }
        self.metrics.text()
    }
}
