//! CMA-ES with active (negative-weight) covariance updates, after Hansen's tutorial;
//! ask/tell, seeded, resumable bit for bit.

mod kernels;
mod params;
mod settings;
mod snapshot;
mod stop;

pub use params::default_lambda;
pub use settings::CmaesSettings;
pub use snapshot::CmaesSnapshot;

use std::collections::VecDeque;

use rand_chacha::ChaCha8Rng;

use super::eigen::{EigenWork, symmetric_eigen};
use super::normal::fill_standard_normal;
use super::{
    Best, Candidates, OptimError, Optimizer, Termination, check_fitness, check_start, ranking,
};
use crate::detmath::exp;
use crate::optim::SearchState;
use crate::simd::Kernel;
use params::Params;

/// One CMA-ES run. Matrices are n×n, column-major.
#[derive(Clone, Debug)]
pub struct Cmaes {
    settings: CmaesSettings,
    params: Params,
    kernel: Kernel,
    rng: ChaCha8Rng,
    sigma0: f64,
    mean: Vec<f64>,
    sigma: f64,
    /// Only the upper triangle is updated; it is mirrored at each decomposition.
    cov: Vec<f64>,
    /// Eigenvectors of C (columns) and the square roots of its eigenvalues, as of the last
    /// decomposition.
    b: Vec<f64>,
    d: Vec<f64>,
    condition: f64,
    p_c: Vec<f64>,
    p_sigma: Vec<f64>,
    iterations: u64,
    fevals: u64,
    last_eigen: u64,
    best_history: VecDeque<f64>,
    best: Option<Best>,
    stopped: Option<Termination>,
    scratch: Scratch,
}

/// Buffers reused by every iteration; not part of the state.
#[derive(Clone, Debug, Default)]
struct Scratch {
    asked: bool,
    z: Vec<f64>,
    y: Vec<f64>,
    candidates: Candidates,
    order: Vec<usize>,
    update_order: Vec<usize>,
    update_coefs: Vec<f64>,
    z_w: Vec<f64>,
    y_w: Vec<f64>,
    bz_w: Vec<f64>,
    eigenvalues: Vec<f64>,
    eigenvectors: Vec<f64>,
    eigen: EigenWork,
    cov_terms: Vec<f64>,
}

impl Scratch {
    fn new(n: usize, lambda: usize) -> Self {
        Self {
            asked: false,
            z: vec![0.0; n * lambda],
            y: vec![0.0; n * lambda],
            candidates: Candidates::new(n, lambda),
            order: Vec::with_capacity(lambda),
            update_order: Vec::with_capacity(lambda),
            update_coefs: Vec::with_capacity(lambda),
            z_w: vec![0.0; n],
            y_w: vec![0.0; n],
            bz_w: vec![0.0; n],
            eigenvalues: vec![0.0; n],
            eigenvectors: vec![0.0; n * n],
            eigen: EigenWork::default(),
            cov_terms: Vec::new(),
        }
    }
}

impl Cmaes {
    /// Starts at `x0` (e.g. an individual's current weights) with step size `sigma0`,
    /// drawing every random number from `rng`.
    pub fn new(
        x0: &[f64],
        sigma0: f64,
        settings: &CmaesSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, OptimError> {
        check_start(x0, sigma0)?;
        settings.validate()?;
        let n = x0.len();
        let params = Self::params_for(n, settings);
        let mut identity = vec![0.0; n * n];
        for i in 0..n {
            identity[i * n + i] = 1.0;
        }
        Ok(Self {
            settings: settings.clone(),
            kernel: Kernel::Auto,
            rng,
            sigma0,
            mean: x0.to_vec(),
            sigma: sigma0,
            cov: identity.clone(),
            b: identity,
            d: vec![1.0; n],
            condition: 1.0,
            p_c: vec![0.0; n],
            p_sigma: vec![0.0; n],
            iterations: 0,
            fevals: 0,
            last_eigen: 0,
            best_history: VecDeque::with_capacity(params.tol_fun_window + 1),
            best: None,
            stopped: None,
            scratch: Scratch::new(n, params.lambda),
            params,
        })
    }

    fn params_for(n: usize, settings: &CmaesSettings) -> Params {
        let lambda = settings.population.unwrap_or_else(|| default_lambda(n));
        Params::new(n, lambda, settings.lazy_eigen_factor)
    }

    /// Starts from `state`'s step size and covariance instead of σ₀ and C = I (a child
    /// continuing its parent's search); before the first `ask`. Refused unless the
    /// state fits the start point and its covariance is positive definite.
    pub fn start_from(mut self, state: &SearchState) -> Result<Self, OptimError> {
        let n = self.params.n;
        state.check(n).map_err(OptimError::BadSearchState)?;
        if self.iterations > 0 || self.scratch.asked {
            return Err(OptimError::BadSearchState(
                "a run takes its start distribution before its first iteration".into(),
            ));
        }
        self.sigma = state.sigma;
        self.sigma0 = state.sigma;
        self.cov = state.full(n);
        self.decompose();
        if self.condition == f64::MAX {
            return Err(OptimError::BadSearchState(
                "its covariance is not positive definite".into(),
            ));
        }
        Ok(self)
    }

    /// Runs the portable loops instead of the widest this CPU has (same results; tests).
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// λ, the candidates of each iteration.
    pub fn population(&self) -> usize {
        self.params.lambda
    }

    /// The settings the run was started with.
    pub fn settings(&self) -> &CmaesSettings {
        &self.settings
    }

    /// The current step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The current mean of the search distribution.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The generator after the last draw, e.g. to continue it in a restart.
    pub fn rng(&self) -> &ChaCha8Rng {
        &self.rng
    }

    /// Mirrors C's upper triangle and refreshes B, D and the condition number.
    fn decompose(&mut self) {
        let n = self.params.n;
        for j in 0..n {
            for i in j + 1..n {
                self.cov[j * n + i] = self.cov[i * n + j];
            }
        }
        let s = &mut self.scratch;
        let converged = symmetric_eigen(
            self.kernel,
            &self.cov,
            &mut s.eigenvalues,
            &mut s.eigenvectors,
            &mut s.eigen,
        );
        if !converged {
            // Only a non-finite C gets here: keep the last B and D, and let the condition
            // test stop the run.
            self.condition = f64::MAX;
            self.last_eigen = self.iterations;
            return;
        }
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for (d, &ev) in self.d.iter_mut().zip(&s.eigenvalues) {
            lo = lo.min(ev);
            hi = hi.max(ev);
            // A rounding-negative eigenvalue keeps a tiny axis; the condition test stops it.
            *d = ev.max(f64::MIN_POSITIVE).sqrt();
        }
        // f64::MAX rather than infinity keeps snapshots valid JSON.
        self.condition = if lo > 0.0 {
            (hi / lo).min(f64::MAX)
        } else {
            f64::MAX
        };
        std::mem::swap(&mut self.b, &mut s.eigenvectors);
        self.last_eigen = self.iterations;
    }

    /// The weighted means of the μ best steps, z_w in the isotropic and y_w in the
    /// sampled coordinates.
    fn weighted_steps(&mut self) {
        let n = self.params.n;
        let s = &mut self.scratch;
        s.z_w.fill(0.0);
        s.y_w.fill(0.0);
        for (&k, &w) in s.order.iter().zip(&self.params.weights[..self.params.mu]) {
            for i in 0..n {
                s.z_w[i] += w * s.z[k * n + i];
                s.y_w[i] += w * s.y[k * n + i];
            }
        }
    }

    /// The rank-μ terms: weights c_μ·w_i, a negative one scaled by n/‖C^-½·y_i‖², where
    /// C^-½·y_i = B·z_i, so the norm is ‖z_i‖.
    fn rank_mu_terms(&mut self) {
        let n = self.params.n;
        let s = &mut self.scratch;
        s.update_order.clear();
        s.update_coefs.clear();
        for (&k, &w) in s.order.iter().zip(&self.params.weights) {
            if w == 0.0 {
                continue;
            }
            let scale = if w > 0.0 {
                1.0
            } else {
                let z = &s.z[k * n..][..n];
                n as f64 / z.iter().map(|v| v * v).sum::<f64>()
            };
            s.update_order.push(k);
            s.update_coefs.push(self.params.c_mu * w * scale);
        }
    }
}

impl Optimizer for Cmaes {
    fn dim(&self) -> usize {
        self.params.n
    }

    fn ask(&mut self) -> Result<&Candidates, OptimError> {
        if let Some(reason) = self.stopped {
            return Err(OptimError::Stopped(reason));
        }
        let s = &mut self.scratch;
        if !s.asked {
            fill_standard_normal(&mut self.rng, &mut s.z);
            kernels::sample(
                self.kernel,
                &self.b,
                &self.d,
                &self.mean,
                self.sigma,
                &s.z,
                &mut s.y,
                &mut s.candidates.points,
            );
            s.asked = true;
        }
        Ok(&self.scratch.candidates)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError> {
        if !self.scratch.asked {
            return Err(OptimError::TellWithoutAsk);
        }
        let p = &self.params;
        check_fitness(fitness, p.lambda)?;
        let n = p.n;
        let nf = n as f64;
        Best::offer(&mut self.best, &self.scratch.candidates, fitness);
        ranking(fitness, &mut self.scratch.order);
        self.best_history.push_back(fitness[self.scratch.order[0]]);
        if self.best_history.len() > p.tol_fun_window {
            self.best_history.pop_front();
        }

        self.weighted_steps();
        let (p, s) = (&self.params, &mut self.scratch);
        for (m, &yw) in self.mean.iter_mut().zip(&s.y_w) {
            *m += self.sigma * yw;
        }

        kernels::mat_vec(self.kernel, &self.b, &s.z_w, &mut s.bz_w);
        let k_sigma = (p.c_sigma * (2.0 - p.c_sigma) * p.mu_eff).sqrt();
        for (ps, &bz) in self.p_sigma.iter_mut().zip(&s.bz_w) {
            *ps = (1.0 - p.c_sigma) * *ps + k_sigma * bz;
        }
        let ps_norm = self.p_sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
        // (1 − c_σ)^(2g) by repeated squaring, cheaper than powf; it is 0 long before
        // the exponent saturates.
        let exponent = (2 * (self.iterations + 1)).min(u64::from(u32::MAX)) as u32;
        let h_sigma = ps_norm / (1.0 - crate::detmath::powi(1.0 - p.c_sigma, exponent)).sqrt()
            < (1.4 + 2.0 / (nf + 1.0)) * p.chi_n;

        let k_c = if h_sigma {
            (p.c_c * (2.0 - p.c_c) * p.mu_eff).sqrt()
        } else {
            0.0
        };
        for (pc, &yw) in self.p_c.iter_mut().zip(&s.y_w) {
            *pc = (1.0 - p.c_c) * *pc + k_c * yw;
        }

        let delta = if h_sigma { 0.0 } else { p.c_c * (2.0 - p.c_c) };
        let decay = 1.0 + p.c_1 * delta - p.c_1 - p.c_mu * p.weight_sum;
        self.rank_mu_terms();
        let (p, s) = (&self.params, &mut self.scratch);
        kernels::update_covariance(
            self.kernel,
            &mut self.cov,
            decay,
            p.c_1,
            &self.p_c,
            &s.y,
            &s.update_order,
            &s.update_coefs,
            &mut s.cov_terms,
        );

        self.sigma *= exp((p.c_sigma / p.d_sigma * (ps_norm / p.chi_n - 1.0)).min(1.0));
        self.iterations += 1;
        self.fevals += p.lambda as u64;
        s.asked = false;
        if self.iterations - self.last_eigen >= p.eigen_interval {
            self.decompose();
        }
        self.stopped = self.termination(fitness);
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
        self.params.lambda
    }

    fn search_state(&self) -> Option<SearchState> {
        Some(SearchState::from_upper(
            self.params.n,
            self.sigma,
            &self.cov,
        ))
    }
}
