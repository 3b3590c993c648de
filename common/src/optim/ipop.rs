//! IPOP-CMA-ES (Auger & Hansen 2005): when a run stops for any reason but reaching the
//! target, restart from the same start point with the population multiplied by
//! `population_growth`, continuing the same random stream.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::cmaes::default_lambda;
use super::{Best, Candidates, Cmaes, CmaesSettings, OptimError, Optimizer, Termination};

/// How IPOP restarts; each run's own settings are a `CmaesSettings`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpopSettings {
    /// The most restarts after the first run.
    pub max_restarts: u32,
    /// The factor by which each restart multiplies the population (at least 2).
    pub population_growth: usize,
    /// A budget over all restarts; each restart also keeps its own `max_fevals`.
    pub max_total_fevals: Option<u64>,
}

impl Default for IpopSettings {
    fn default() -> Self {
        Self {
            max_restarts: 9,
            population_growth: 2,
            max_total_fevals: None,
        }
    }
}

/// One finished restart.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RestartSummary {
    /// λ, that run's candidates per iteration.
    pub population: usize,
    /// Evaluations that run spent.
    pub fevals: u64,
    /// That run's best fitness (infinite if it has none).
    pub best_f: f64,
    /// Why that run stopped.
    pub termination: Termination,
}

/// CMA-ES with restarts; the same ask/tell interface.
#[derive(Clone, Debug)]
pub struct Ipop {
    x0: Vec<f64>,
    sigma0: f64,
    base: CmaesSettings,
    ipop: IpopSettings,
    current: Cmaes,
    finished: Vec<RestartSummary>,
    fevals_before: u64,
    iterations_before: u64,
    best: Option<Best>,
    stopped: Option<Termination>,
}

impl Ipop {
    /// IPOP from `x0` with step size `sigma0`, drawing from `rng`; the first run takes
    /// `settings` as given. Fails when `population_growth` is below 2 or that run cannot start.
    pub fn new(
        x0: &[f64],
        sigma0: f64,
        settings: &CmaesSettings,
        ipop: &IpopSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, OptimError> {
        if ipop.population_growth < 2 {
            return Err(OptimError::Setting {
                name: "population_growth",
                reason: format!("must be at least 2, not {}", ipop.population_growth),
            });
        }
        Ok(Self {
            current: Cmaes::new(x0, sigma0, settings, rng)?,
            x0: x0.to_vec(),
            sigma0,
            base: settings.clone(),
            ipop: ipop.clone(),
            finished: Vec::new(),
            fevals_before: 0,
            iterations_before: 0,
            best: None,
            stopped: None,
        })
    }

    /// The restarts that have ended, in order.
    pub fn restarts(&self) -> &[RestartSummary] {
        &self.finished
    }

    fn restart(&mut self) -> Result<(), OptimError> {
        let base_lambda = self
            .base
            .population
            .unwrap_or_else(|| default_lambda(self.x0.len()));
        let growth = self.ipop.population_growth.pow(self.finished.len() as u32);
        let settings = CmaesSettings {
            population: Some(base_lambda * growth),
            ..self.base.clone()
        };
        let rng = self.current.rng().clone();
        self.fevals_before += self.current.fevals();
        self.iterations_before += self.current.iterations();
        self.current = Cmaes::new(&self.x0, self.sigma0, &settings, rng)?;
        Ok(())
    }
}

impl Optimizer for Ipop {
    fn dim(&self) -> usize {
        self.x0.len()
    }

    fn ask(&mut self) -> Result<&Candidates, OptimError> {
        if let Some(reason) = self.stopped {
            return Err(OptimError::Stopped(reason));
        }
        self.current.ask()
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError> {
        self.current.tell(fitness)?;
        if let Some(run_best) = self.current.best()
            && self.best.as_ref().is_none_or(|b| run_best.f < b.f)
        {
            self.best = Some(run_best.clone());
        }
        let Some(reason) = self.current.stopped() else {
            return Ok(());
        };
        self.finished.push(RestartSummary {
            population: self.current.population(),
            fevals: self.current.fevals(),
            best_f: self.current.best().map_or(f64::INFINITY, |b| b.f),
            termination: reason,
        });
        let next_lambda = self.current.population() * self.ipop.population_growth;
        let out_of_budget = self
            .ipop
            .max_total_fevals
            .is_some_and(|max| self.fevals() + next_lambda as u64 > max);
        if reason == Termination::TargetF
            || self.finished.len() > self.ipop.max_restarts as usize
            || out_of_budget
        {
            self.stopped = Some(if out_of_budget && reason != Termination::TargetF {
                Termination::MaxFevals
            } else {
                reason
            });
            return Ok(());
        }
        self.restart()
    }

    fn stopped(&self) -> Option<Termination> {
        self.stopped
    }

    fn best(&self) -> Option<&Best> {
        self.best.as_ref()
    }

    fn fevals(&self) -> u64 {
        self.fevals_before + self.current.fevals()
    }

    fn iterations(&self) -> u64 {
        self.iterations_before + self.current.iterations()
    }

    fn lambda(&self) -> usize {
        self.current.lambda()
    }
}
