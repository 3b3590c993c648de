//! The whole state of a CMA-ES run as data, so that a checkpointed run resumes exactly.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{Cmaes, CmaesSettings, Scratch};
use crate::optim::{Best, OptimError, RngState, Termination};
use crate::simd::Kernel;

pub const FORMAT: &str = "eant-cmaes/1";

/// Taken between iterations; the derived parameters are recomputed on resume.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CmaesSnapshot {
    /// The snapshot format, `eant-cmaes/1`; any other is refused on resume.
    pub format: String,
    /// The run's settings.
    pub settings: CmaesSettings,
    /// The random generator's position after its last draw.
    pub rng: RngState,
    /// The initial step size σ₀.
    pub sigma0: f64,
    /// The mean of the search distribution.
    pub mean: Vec<f64>,
    /// The current step size σ.
    pub sigma: f64,
    /// The covariance matrix C, n×n column-major (only its upper triangle is current).
    pub cov: Vec<f64>,
    /// Eigenvectors of C (columns) as of the last decomposition, n×n column-major.
    pub b: Vec<f64>,
    /// Square roots of C's eigenvalues as of the last decomposition.
    pub d: Vec<f64>,
    /// The condition number of C as of the last decomposition.
    pub condition: f64,
    /// The evolution path of the covariance update.
    pub p_c: Vec<f64>,
    /// The evolution path of the step-size update.
    pub p_sigma: Vec<f64>,
    /// Iterations completed.
    pub iterations: u64,
    /// Evaluations told so far.
    pub fevals: u64,
    /// The iteration of the last decomposition of C.
    pub last_eigen: u64,
    /// The best fitness of each recent iteration, oldest first (the tol_fun window).
    pub best_history: VecDeque<f64>,
    /// The best point evaluated so far; none before the first `tell`.
    pub best: Option<Best>,
    /// Why the run stopped, once it has.
    pub stopped: Option<Termination>,
}

impl Cmaes {
    /// The run's whole state, to resume with `from_snapshot`; refused while asked
    /// candidates await `tell`.
    pub fn snapshot(&self) -> Result<CmaesSnapshot, OptimError> {
        if self.scratch.asked {
            return Err(OptimError::PendingAsk);
        }
        Ok(CmaesSnapshot {
            format: FORMAT.to_string(),
            settings: self.settings.clone(),
            rng: RngState::of(&self.rng),
            sigma0: self.sigma0,
            mean: self.mean.clone(),
            sigma: self.sigma,
            cov: self.cov.clone(),
            b: self.b.clone(),
            d: self.d.clone(),
            condition: self.condition,
            p_c: self.p_c.clone(),
            p_sigma: self.p_sigma.clone(),
            iterations: self.iterations,
            fevals: self.fevals,
            last_eigen: self.last_eigen,
            best_history: self.best_history.clone(),
            best: self.best.clone(),
            stopped: self.stopped,
        })
    }

    /// Resumes a snapshot, refusing one whose parts do not fit together.
    pub fn from_snapshot(snap: &CmaesSnapshot) -> Result<Self, OptimError> {
        let corrupt = |what: String| Err(OptimError::CorruptSnapshot(what));
        if snap.format != FORMAT {
            return corrupt(format!("format is {:?}, expected {FORMAT:?}", snap.format));
        }
        snap.settings.validate()?;
        let n = snap.mean.len();
        if n == 0 {
            return corrupt("the mean is empty".into());
        }
        for (name, len, want) in [
            ("cov", snap.cov.len(), n * n),
            ("b", snap.b.len(), n * n),
            ("d", snap.d.len(), n),
            ("p_c", snap.p_c.len(), n),
            ("p_sigma", snap.p_sigma.len(), n),
        ] {
            if len != want {
                return corrupt(format!("{name} has {len} values, expected {want}"));
            }
        }
        let vectors = [
            ("mean", &snap.mean),
            ("cov", &snap.cov),
            ("b", &snap.b),
            ("d", &snap.d),
            ("p_c", &snap.p_c),
            ("p_sigma", &snap.p_sigma),
        ];
        for (name, values) in vectors {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return corrupt(format!("{name}[{i}] is not finite"));
            }
        }
        if !(snap.sigma.is_finite() && snap.sigma > 0.0 && snap.sigma0 > 0.0) {
            return corrupt("sigma and sigma0 must be positive".into());
        }
        if snap.d.iter().any(|d| *d <= 0.0) {
            return corrupt("d must be positive".into());
        }
        if snap.last_eigen > snap.iterations {
            return corrupt("last_eigen is after the current iteration".into());
        }
        if let Some(best) = &snap.best
            && (best.x.len() != n || !best.f.is_finite())
        {
            return corrupt("the best point does not fit the dimension".into());
        }
        let params = Self::params_for(n, &snap.settings);
        if snap.best_history.len() > params.tol_fun_window {
            return corrupt("best_history is longer than the tol_fun window".into());
        }
        Ok(Self {
            settings: snap.settings.clone(),
            kernel: Kernel::Auto,
            rng: snap.rng.restore()?,
            sigma0: snap.sigma0,
            mean: snap.mean.clone(),
            sigma: snap.sigma,
            cov: snap.cov.clone(),
            b: snap.b.clone(),
            d: snap.d.clone(),
            condition: snap.condition,
            p_c: snap.p_c.clone(),
            p_sigma: snap.p_sigma.clone(),
            iterations: snap.iterations,
            fevals: snap.fevals,
            last_eigen: snap.last_eigen,
            best_history: snap.best_history.clone(),
            best: snap.best.clone(),
            stopped: snap.stopped,
            scratch: Scratch::new(n, params.lambda),
            params,
        })
    }
}
