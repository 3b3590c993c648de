//! Ask/tell optimisers for the exploitation loop: CMA-ES (the paper's method, with optional
//! IPOP restarts) and the original EANT's self-adaptive evolution strategy. As in argmin,
//! the optimiser holds state and does one step per `tell`; the driver (`minimise`, or a
//! worker that evaluates candidates elsewhere) stays outside. Lower fitness is better.

pub mod cmaes;
pub mod eigen;
pub mod es;
pub mod ipop;
mod normal;
mod rng_state;
pub mod search_state;
pub mod testfn;

pub use cmaes::{Cmaes, CmaesSettings, CmaesSnapshot};
pub use es::{EsSettings, SelfAdaptiveEs};
pub use ipop::{Ipop, IpopSettings};
pub use rng_state::RngState;
pub use search_state::{MAX_INHERITED_WEIGHTS, SearchState};

use serde::{Deserialize, Serialize};

/// Why an optimisation stopped; each criterion has its own name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The next iteration would exceed the evaluation budget.
    MaxFevals,
    /// The iteration count reached `max_iterations`.
    MaxIterations,
    /// An evaluated point reached the target fitness.
    TargetF,
    /// The best fitness of the recent iterations, and the current one's spread, are flat.
    TolFun,
    /// Every coordinate's step size and evolution path are below `tol_x`.
    TolX,
    /// The step size σ·√max(diag C) shrank below `sigma_collapse`·σ₀.
    SigmaCollapse,
    /// The condition number of C exceeds `max_condition`.
    ConditionCov,
    /// A step of 0.1 standard deviations along a principal axis leaves the mean unchanged.
    NoEffectAxis,
    /// A step of 0.2 standard deviations in a coordinate leaves the mean unchanged.
    NoEffectCoord,
    /// A candidate solved the task (its success rule), which ends the run early.
    Solved,
}

impl Termination {
    /// The criterion's name, as serialised (e.g. `max_fevals`).
    pub fn name(self) -> &'static str {
        match self {
            Self::MaxFevals => "max_fevals",
            Self::MaxIterations => "max_iterations",
            Self::TargetF => "target_f",
            Self::TolFun => "tol_fun",
            Self::TolX => "tol_x",
            Self::SigmaCollapse => "sigma_collapse",
            Self::ConditionCov => "condition_cov",
            Self::NoEffectAxis => "no_effect_axis",
            Self::NoEffectCoord => "no_effect_coord",
            Self::Solved => "solved",
        }
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What an optimiser refuses.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OptimError {
    /// A setting is out of range.
    #[error("invalid setting {name}: {reason}")]
    Setting {
        /// The setting's name.
        name: &'static str,
        /// Why it was refused: what the value must be.
        reason: String,
    },
    /// The start point has no coordinates.
    #[error("the start point must have at least one coordinate")]
    EmptyStart,
    /// A coordinate of the start point is NaN or infinite.
    #[error("coordinate {index} of the start point is not finite")]
    NonFiniteStart {
        /// The coordinate's position.
        index: usize,
    },
    /// `tell` was given a different number of fitness values than candidates asked.
    #[error("tell expects {expected} fitness values, one per asked candidate, got {found}")]
    FitnessCount {
        /// Candidates asked.
        expected: usize,
        /// Fitness values given.
        found: usize,
    },
    /// A fitness value given to `tell` is NaN or infinite.
    #[error("fitness {index} is {value}, not a finite number")]
    NonFiniteFitness {
        /// The candidate's position in the iteration.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// `tell` was called with no candidates asked.
    #[error("tell was called without a preceding ask")]
    TellWithoutAsk,
    /// `ask` was called after the optimiser stopped, for the reason given.
    #[error("the optimiser has stopped ({0}); it asks no more candidates")]
    Stopped(Termination),
    /// A snapshot was asked for while asked candidates await `tell`.
    #[error("a snapshot is taken between iterations, not while asked candidates await tell")]
    PendingAsk,
    /// A snapshot to resume has parts that are malformed or do not fit together.
    #[error("corrupt optimiser snapshot: {0}")]
    CorruptSnapshot(String),
    /// An inherited search distribution does not fit the start point, or its covariance
    /// is not positive definite.
    #[error("the inherited search distribution is unusable: {0}")]
    BadSearchState(String),
}

/// The candidates of one iteration: `len()` points of `dim()` coordinates, in one buffer
/// reused across iterations.
#[derive(Clone, Debug, Default)]
pub struct Candidates {
    dim: usize,
    points: Vec<f64>,
}

impl Candidates {
    fn new(dim: usize, count: usize) -> Self {
        Self {
            dim,
            points: vec![0.0; dim * count],
        }
    }

    /// A fixed set of points laid end to end, `dim` coordinates each (to evaluate them
    /// outside an optimiser); none when the length is not a multiple of `dim`.
    pub fn from_points(dim: usize, points: Vec<f64>) -> Option<Self> {
        (dim > 0 && points.len().is_multiple_of(dim)).then_some(Self { dim, points })
    }

    /// Coordinates of each point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len() / self.dim.max(1)
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Point `k`; panics when there is no such point.
    pub fn get(&self, k: usize) -> &[f64] {
        &self.points[k * self.dim..][..self.dim]
    }

    fn get_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.points[k * self.dim..][..self.dim]
    }

    /// Every point, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[f64]> {
        self.points.chunks_exact(self.dim)
    }
}

/// The best point evaluated so far and its fitness.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    /// The point.
    pub x: Vec<f64>,
    /// Its fitness.
    pub f: f64,
}

impl Best {
    /// Keeps the first of equal fitnesses, so the result does not depend on tie order.
    fn offer(best: &mut Option<Best>, candidates: &Candidates, fitness: &[f64]) {
        for (k, &f) in fitness.iter().enumerate() {
            if best.as_ref().is_none_or(|b| f < b.f) {
                *best = Some(Best {
                    x: candidates.get(k).to_vec(),
                    f,
                });
            }
        }
    }
}

/// One step at a time: `ask` for candidates, evaluate them anywhere, `tell` their fitness.
pub trait Optimizer {
    /// Coordinates of each candidate: the dimension of the search space.
    fn dim(&self) -> usize;
    /// The next iteration's candidates. Fails once the optimiser has stopped.
    fn ask(&mut self) -> Result<&Candidates, OptimError>;
    /// The fitness of each asked candidate, in order; one iteration of the update.
    fn tell(&mut self, fitness: &[f64]) -> Result<(), OptimError>;
    /// Why the optimiser stopped, once it has.
    fn stopped(&self) -> Option<Termination>;
    /// The best point evaluated so far; none before the first `tell`.
    fn best(&self) -> Option<&Best>;
    /// Evaluations told so far.
    fn fevals(&self) -> u64;
    /// Iterations completed, one per `tell`.
    fn iterations(&self) -> u64;
    /// Candidates the next `ask` returns.
    fn lambda(&self) -> usize;
    /// The current search distribution's step size and covariance, for optimisers that
    /// have one (CMA-ES); a child structure can start from it.
    fn search_state(&self) -> Option<SearchState> {
        None
    }
}

/// Checks a `tell` before any state changes.
fn check_fitness(fitness: &[f64], expected: usize) -> Result<(), OptimError> {
    if fitness.len() != expected {
        return Err(OptimError::FitnessCount {
            expected,
            found: fitness.len(),
        });
    }
    match fitness.iter().position(|f| !f.is_finite()) {
        Some(index) => Err(OptimError::NonFiniteFitness {
            index,
            value: fitness[index],
        }),
        None => Ok(()),
    }
}

/// The stop criteria every optimiser shares, in their order of precedence: the target,
/// then the evaluation budget (never exceeded: stop before an iteration of `lambda` more
/// would pass it), then the iteration count.
struct Limits {
    target_f: Option<f64>,
    max_fevals: Option<u64>,
    max_iterations: Option<u64>,
}

impl Limits {
    fn reached(
        &self,
        best: Option<&Best>,
        fevals: u64,
        lambda: usize,
        iterations: u64,
    ) -> Option<Termination> {
        if let (Some(target), Some(best)) = (self.target_f, best)
            && best.f <= target
        {
            return Some(Termination::TargetF);
        }
        if self
            .max_fevals
            .is_some_and(|max| fevals + lambda as u64 > max)
        {
            return Some(Termination::MaxFevals);
        }
        if self.max_iterations.is_some_and(|max| iterations >= max) {
            return Some(Termination::MaxIterations);
        }
        None
    }
}

/// Checks a start point and step size.
fn check_start(x0: &[f64], sigma0: f64) -> Result<(), OptimError> {
    if x0.is_empty() {
        return Err(OptimError::EmptyStart);
    }
    if let Some(index) = x0.iter().position(|x| !x.is_finite()) {
        return Err(OptimError::NonFiniteStart { index });
    }
    positive("sigma0", sigma0)
}

fn positive(name: &'static str, value: f64) -> Result<(), OptimError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(OptimError::Setting {
            name,
            reason: format!("must be a positive finite number, not {value}"),
        })
    }
}

/// Ranks `fitness` best first; equal values keep their candidate order.
fn ranking(fitness: &[f64], order: &mut Vec<usize>) {
    order.clear();
    order.extend(0..fitness.len());
    order.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
}

/// The result of a finished optimisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The best point evaluated.
    pub x: Vec<f64>,
    /// Its fitness.
    pub f: f64,
    /// Evaluations spent.
    pub fevals: u64,
    /// Iterations run.
    pub iterations: u64,
    /// Why the optimisation stopped.
    pub termination: Termination,
}

/// Why `minimise` could not finish.
#[derive(Debug, thiserror::Error)]
pub enum MinimiseError<E> {
    /// The optimiser refused a call.
    #[error(transparent)]
    Optim(#[from] OptimError),
    /// The objective function returned an error for a candidate.
    #[error("the objective failed: {0}")]
    Objective(E),
}

/// Runs `optimizer` to its termination, evaluating candidates in order with `objective`.
pub fn minimise<O, E>(
    optimizer: &mut O,
    mut objective: impl FnMut(&[f64]) -> Result<f64, E>,
) -> Result<Outcome, MinimiseError<E>>
where
    O: Optimizer + ?Sized,
{
    let mut fitness = Vec::new();
    while optimizer.stopped().is_none() {
        fitness.clear();
        for x in optimizer.ask()?.iter() {
            fitness.push(objective(x).map_err(MinimiseError::Objective)?);
        }
        optimizer.tell(&fitness)?;
    }
    let termination = optimizer
        .stopped()
        .expect("the loop ends only once stopped");
    let best = optimizer
        .best()
        .expect("an optimiser stops only after evaluating candidates");
    Ok(Outcome {
        x: best.x.clone(),
        f: best.f,
        fevals: optimizer.fevals(),
        iterations: optimizer.iterations(),
        termination,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranking_is_stable_on_ties() {
        let mut order = Vec::new();
        ranking(&[3.0, 1.0, 3.0, 1.0, 0.5], &mut order);
        assert_eq!(order, [4, 1, 3, 0, 2]);
    }

    #[test]
    fn bad_fitness_is_named() {
        assert_eq!(
            check_fitness(&[1.0, 2.0], 3),
            Err(OptimError::FitnessCount {
                expected: 3,
                found: 2
            })
        );
        let err = check_fitness(&[1.0, f64::NAN], 2).unwrap_err();
        assert!(matches!(err, OptimError::NonFiniteFitness { index: 1, .. }));
        assert_eq!(check_fitness(&[1.0, -2.0], 2), Ok(()));
    }

    #[test]
    fn bad_starts_are_named() {
        assert_eq!(check_start(&[], 1.0), Err(OptimError::EmptyStart));
        assert_eq!(
            check_start(&[0.0, f64::INFINITY], 1.0),
            Err(OptimError::NonFiniteStart { index: 1 })
        );
        assert!(matches!(
            check_start(&[0.0], 0.0),
            Err(OptimError::Setting { name: "sigma0", .. })
        ));
    }
}
