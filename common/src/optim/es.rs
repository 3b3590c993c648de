//! The original EANT's exploitation: a (μ,λ) evolution strategy with one self-adapted step
//! size per weight (Schwefel's log-normal rule), σ'ᵢ = σᵢ·exp(τ'·N(0,1) + τ·Nᵢ(0,1)),
//! τ' = 1/√(2n), τ = 1/√(2√n), wᵢ' = wᵢ + σ'ᵢ·Nᵢ(0,1), with a floor ε₀ on σ. Offspring k
//! descends from parent k mod μ; there is no recombination (the paper names none).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::normal::fill_standard_normal;
use super::{
    Best, Candidates, Limits, OptimError, Optimizer, Termination, check_fitness, check_start,
    positive, ranking,
};
use crate::detmath::exp;

/// What a self-adaptive ES run may be told: population, generations, step-size floor, stops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EsSettings {
    /// λ = population_factor·n offspring per generation (the paper: 7 or 14).
    pub population_factor: usize,
    /// μ, the parents (μ,λ) selection keeps; by default λ/7, Schwefel's ratio, at least 1.
    pub parents: Option<usize>,
    /// Generations to run (the paper: 15 or 30).
    pub generations: u64,
    /// ε₀, the smallest step size any weight may have.
    pub sigma_floor: f64,
    /// Stop before a generation that would take the evaluation count past this.
    pub max_fevals: Option<u64>,
    /// Stop once an evaluated fitness is at or below this.
    pub target_f: Option<f64>,
}

impl Default for EsSettings {
    fn default() -> Self {
        Self {
            population_factor: 7,
            parents: None,
            generations: 15,
            sigma_floor: 1e-6,
            max_fevals: None,
            target_f: None,
        }
    }
}

impl EsSettings {
    /// Checks every setting, naming the first that is out of range.
    pub fn validate(&self) -> Result<(), OptimError> {
        let setting = |name, reason: String| Err(OptimError::Setting { name, reason });
        if self.population_factor == 0 {
            return setting("population_factor", "must be at least 1".into());
        }
        if self.parents == Some(0) {
            return setting("parents", "must be at least 1".into());
        }
        if self.generations == 0 {
            return setting("generations", "must be at least 1".into());
        }
        if let Some(target) = self.target_f
            && !target.is_finite()
        {
            return setting("target_f", format!("must be finite, not {target}"));
        }
        positive("sigma_floor", self.sigma_floor)
    }
}

/// One run of the self-adaptive ES.
#[derive(Clone, Debug)]
pub struct SelfAdaptiveEs {
    settings: EsSettings,
    n: usize,
    lambda: usize,
    mu: usize,
    tau_global: f64,
    tau_local: f64,
    rng: ChaCha8Rng,
    /// μ parents, then their step sizes, n values each.
    parents: Vec<f64>,
    parent_sigmas: Vec<f64>,
    offspring: Candidates,
    offspring_sigmas: Vec<f64>,
    normals: Vec<f64>,
    order: Vec<usize>,
    asked: bool,
    iterations: u64,
    fevals: u64,
    best: Option<Best>,
    stopped: Option<Termination>,
}

impl SelfAdaptiveEs {
    /// Every parent starts at `x0` with every step size `sigma0`.
    pub fn new(
        x0: &[f64],
        sigma0: f64,
        settings: &EsSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, OptimError> {
        check_start(x0, sigma0)?;
        settings.validate()?;
        let n = x0.len();
        let lambda = settings.population_factor * n;
        let mu = settings.parents.unwrap_or(lambda / 7).clamp(1, lambda);
        if settings.parents.is_some_and(|p| p > lambda) {
            return Err(OptimError::Setting {
                name: "parents",
                reason: format!("must not exceed the {lambda} offspring"),
            });
        }
        let nf = n as f64;
        Ok(Self {
            settings: settings.clone(),
            n,
            lambda,
            mu,
            tau_global: 1.0 / (2.0 * nf).sqrt(),
            tau_local: 1.0 / (2.0 * nf.sqrt()).sqrt(),
            rng,
            parents: x0.repeat(mu),
            parent_sigmas: vec![sigma0.max(settings.sigma_floor); mu * n],
            offspring: Candidates::new(n, lambda),
            offspring_sigmas: vec![0.0; lambda * n],
            normals: vec![0.0; lambda * (2 * n + 1)],
            order: Vec::with_capacity(lambda),
            asked: false,
            iterations: 0,
            fevals: 0,
            best: None,
            stopped: None,
        })
    }

    /// λ, offspring per generation.
    pub fn population(&self) -> usize {
        self.lambda
    }

    /// μ, the parents each generation's selection keeps.
    pub fn parents(&self) -> usize {
        self.mu
    }

    /// The step sizes of the best parent.
    pub fn best_parent_sigmas(&self) -> &[f64] {
        &self.parent_sigmas[..self.n]
    }

    fn termination(&self) -> Option<Termination> {
        let limits = Limits {
            target_f: self.settings.target_f,
            max_fevals: self.settings.max_fevals,
            max_iterations: Some(self.settings.generations),
        };
        limits.reached(
            self.best.as_ref(),
            self.fevals,
            self.lambda,
            self.iterations,
        )
    }
}

impl Optimizer for SelfAdaptiveEs {
    fn dim(&self) -> usize {
        self.n
    }

    fn ask(&mut self) -> Result<&Candidates, OptimError> {
        if let Some(reason) = self.stopped {
            return Err(OptimError::Stopped(reason));
        }
        if !self.asked {
            let n = self.n;
            fill_standard_normal(&mut self.rng, &mut self.normals);
            for k in 0..self.lambda {
                let parent = k % self.mu;
                let draws = &self.normals[k * (2 * n + 1)..][..2 * n + 1];
                let global = self.tau_global * draws[0];
                let x = &self.parents[parent * n..][..n];
                let sigma = &self.parent_sigmas[parent * n..][..n];
                let child_sigma = &mut self.offspring_sigmas[k * n..][..n];
                let child = self.offspring.get_mut(k);
                for i in 0..n {
                    let s = (sigma[i] * exp(global + self.tau_local * draws[1 + i]))
                        .max(self.settings.sigma_floor);
                    child_sigma[i] = s;
                    child[i] = x[i] + s * draws[1 + n + i];
                }
            }
            self.asked = true;
        }
        Ok(&self.offspring)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError> {
        if !self.asked {
            return Err(OptimError::TellWithoutAsk);
        }
        check_fitness(fitness, self.lambda)?;
        Best::offer(&mut self.best, &self.offspring, fitness);
        ranking(fitness, &mut self.order);
        let n = self.n;
        for (slot, &k) in self.order[..self.mu].iter().enumerate() {
            self.parents[slot * n..][..n].copy_from_slice(self.offspring.get(k));
            self.parent_sigmas[slot * n..][..n]
                .copy_from_slice(&self.offspring_sigmas[k * n..][..n]);
        }
        self.iterations += 1;
        self.fevals += self.lambda as u64;
        self.asked = false;
        self.stopped = self.termination();
        Ok(())
    }

    fn stopped(&self) -> Option<Termination> {
        self.stopped
    }

    fn best(&self) -> Option<&Best> {
        self.best.as_ref()
    }

    fn fevals(&self) -> u64 {
        self.fevals
    }

    fn iterations(&self) -> u64 {
        self.iterations
    }

    fn lambda(&self) -> usize {
        self.lambda
    }
}
