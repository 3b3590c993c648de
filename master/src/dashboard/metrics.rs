//! The master's Prometheus metrics (`/metrics`, the text exposition format through
//! `prometheus-client`): the run's progress and errors, updated by the run's reporter; the
//! cluster's jobs, workers, leases and timings, updated by the hub as they happen.

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::{Registry, Unit};
use std::sync::atomic::AtomicU64;

/// A gauge of real values.
pub type RealGauge = Gauge<f64, AtomicU64>;

type StateLabel = Vec<(String, String)>;

/// Every metric the master exports, registered once.
pub struct Metrics {
    registry: Registry,
    /// The generation running now (or the last one, once the run has ended).
    pub generation: Gauge,
    /// Generations finished.
    pub generations_finished: Gauge,
    /// The error of the best individual of the last finished generation.
    pub best_error: RealGauge,
    /// The median error of the last finished generation.
    pub median_error: RealGauge,
    /// The champion's error on poses it was not fitted to (servo tasks).
    pub heldout_error: RealGauge,
    /// Fitness evaluations spent, the running generation's finished jobs included.
    pub evaluations: Counter,
    /// The running generation's jobs by state: waiting, leased, done, given_up.
    pub jobs: Family<StateLabel, Gauge>,
    /// Jobs handed to workers (a re-queued job counts again).
    pub dispatched: Counter,
    /// Jobs whose results were accepted.
    pub completed: Counter,
    /// Jobs put back in the queue (lease expired, result rejected, worker left).
    pub requeued: Counter,
    /// Results refused by verification (or failed by the worker).
    pub rejected: Counter,
    /// Jobs given up after their attempts.
    pub given_up: Counter,
    /// Leases that ran out.
    pub lease_expiries: Counter,
    /// Workers registered now.
    pub workers: Gauge,
    /// Workers dropped after two lease periods of silence.
    pub workers_lost: Counter,
    /// From a job's lease to its accepted result, in seconds.
    pub job_duration: Histogram,
    /// From a job's entering the queue to its lease, in seconds.
    pub dispatch_latency: Histogram,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics::new()
    }
}

impl Metrics {
    /// The metrics, each at its start value, registered under `eant_`.
    pub fn new() -> Self {
        let mut metrics = Metrics {
            registry: Registry::with_prefix("eant"),
            generation: Gauge::default(),
            generations_finished: Gauge::default(),
            best_error: RealGauge::default(),
            median_error: RealGauge::default(),
            heldout_error: RealGauge::default(),
            evaluations: Counter::default(),
            jobs: Family::default(),
            dispatched: Counter::default(),
            completed: Counter::default(),
            requeued: Counter::default(),
            rejected: Counter::default(),
            given_up: Counter::default(),
            lease_expiries: Counter::default(),
            workers: Gauge::default(),
            workers_lost: Counter::default(),
            // 1 ms to about 9 h: a job lasts from milliseconds (tests) to hours.
            job_duration: Histogram::new(exponential_buckets(0.001, 2.0, 25)),
            dispatch_latency: Histogram::new(exponential_buckets(0.0001, 2.0, 25)),
        };
        let r = &mut metrics.registry;
        r.register(
            "generation",
            "The generation running now (the last one once the run has ended)",
            metrics.generation.clone(),
        );
        r.register(
            "generations_finished",
            "Generations finished",
            metrics.generations_finished.clone(),
        );
        r.register(
            "best_error",
            "Error of the best individual of the last finished generation",
            metrics.best_error.clone(),
        );
        r.register(
            "median_error",
            "Median error of the last finished generation",
            metrics.median_error.clone(),
        );
        r.register(
            "heldout_error",
            "The champion's error on the poses it was not fitted to (servo tasks)",
            metrics.heldout_error.clone(),
        );
        r.register(
            "evaluations",
            "Fitness evaluations spent, the running generation's finished jobs included",
            metrics.evaluations.clone(),
        );
        r.register(
            "jobs",
            "The running generation's jobs by state",
            metrics.jobs.clone(),
        );
        r.register(
            "jobs_dispatched",
            "Jobs handed to workers (a re-queued job counts again)",
            metrics.dispatched.clone(),
        );
        r.register(
            "jobs_completed",
            "Jobs whose results were verified and accepted",
            metrics.completed.clone(),
        );
        r.register(
            "jobs_requeued",
            "Jobs put back in the queue: lease expired, result rejected, worker left",
            metrics.requeued.clone(),
        );
        r.register(
            "results_rejected",
            "Results refused by the master's verification or failed by the worker",
            metrics.rejected.clone(),
        );
        r.register(
            "jobs_given_up",
            "Jobs given up after their attempts",
            metrics.given_up.clone(),
        );
        r.register(
            "lease_expiries",
            "Leases that ran out before their job's result came",
            metrics.lease_expiries.clone(),
        );
        r.register("workers", "Workers registered now", metrics.workers.clone());
        r.register(
            "workers_lost",
            "Workers dropped after two lease periods of silence",
            metrics.workers_lost.clone(),
        );
        r.register_with_unit(
            "job_duration",
            "From a job's lease to its accepted result",
            Unit::Seconds,
            metrics.job_duration.clone(),
        );
        r.register_with_unit(
            "dispatch_latency",
            "From a job's entering the queue to its lease",
            Unit::Seconds,
            metrics.dispatch_latency.clone(),
        );
        metrics
    }

    /// Sets the running generation's job counts by state.
    pub fn set_jobs(&self, waiting: usize, leased: usize, done: usize, given_up: usize) {
        for (state, count) in [
            ("waiting", waiting),
            ("leased", leased),
            ("done", done),
            ("given_up", given_up),
        ] {
            self.jobs
                .get_or_create(&vec![("state".to_string(), state.to_string())])
                .set(count as i64);
        }
    }

    /// Raises the evaluation counter to `total` (it never goes down).
    pub fn evaluations_reach(&self, total: u64) {
        let now = self.evaluations.get();
        if total > now {
            self.evaluations.inc_by(total - now);
        }
    }

    /// The metrics in the Prometheus text format.
    pub fn text(&self) -> String {
        let mut text = String::new();
        // Writing to a String cannot fail.
        let _ = encode(&mut text, &self.registry);
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_names_every_metric_with_its_type() {
        let metrics = Metrics::new();
        metrics.set_jobs(3, 2, 1, 0);
        metrics.evaluations_reach(500);
        metrics.evaluations_reach(400);
        metrics.job_duration.observe(0.25);
        let text = metrics.text();
        for line in [
            "# TYPE eant_generation gauge",
            "# TYPE eant_evaluations counter",
            "eant_evaluations_total 500",
            "eant_jobs{state=\"waiting\"} 3",
            "eant_jobs{state=\"leased\"} 2",
            "# TYPE eant_job_duration_seconds histogram",
            "eant_job_duration_seconds_count 1",
            "# TYPE eant_dispatch_latency_seconds histogram",
            "# TYPE eant_lease_expiries counter",
            "# EOF",
        ] {
            assert!(text.contains(line), "no {line:?} in\n{text}");
        }
    }
}
