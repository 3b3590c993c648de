//! The stop criteria, tested after every iteration in a fixed order, so that when several
//! hold at once the same one is always reported.

use super::Cmaes;
use crate::optim::{Limits, Termination};

fn spread(values: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    hi - lo
}

impl Cmaes {
    pub(super) fn termination(&self, fitness: &[f64]) -> Option<Termination> {
        let s = &self.settings;
        let n = self.params.n;
        let diag = |i: usize| self.cov[i * n + i];
        let limits = Limits {
            target_f: s.target_f,
            max_fevals: s.max_fevals,
            max_iterations: s.max_iterations,
        };
        let lambda = self.params.lambda;
        if let Some(reason) =
            limits.reached(self.best.as_ref(), self.fevals, lambda, self.iterations)
        {
            return Some(reason);
        }
        if s.max_condition.is_some_and(|max| self.condition > max) {
            return Some(Termination::ConditionCov);
        }
        if let Some(tol) = s.tol_fun
            && self.best_history.len() >= self.params.tol_fun_window
            && spread(self.best_history.iter().copied()) < tol
            && spread(fitness.iter().copied()) < tol
        {
            return Some(Termination::TolFun);
        }
        if let Some(tol) = s.tol_x
            && self.p_c.iter().all(|pc| self.sigma * pc.abs() < tol)
            && (0..n).all(|i| self.sigma * diag(i).sqrt() < tol)
        {
            return Some(Termination::TolX);
        }
        let max_sd = (0..n).map(diag).fold(0.0, f64::max).sqrt();
        if s.sigma_collapse
            .is_some_and(|factor| self.sigma * max_sd < factor * self.sigma0)
        {
            return Some(Termination::SigmaCollapse);
        }
        if s.no_effect {
            // One principal axis per iteration, in turn, as the tutorial suggests.
            let axis = (self.iterations % n as u64) as usize;
            let step = 0.1 * self.sigma * self.d[axis];
            let column = &self.b[axis * n..][..n];
            if self
                .mean
                .iter()
                .zip(column)
                .all(|(&m, &b)| m + step * b == m)
            {
                return Some(Termination::NoEffectAxis);
            }
            if (0..n).any(|i| self.mean[i] + 0.2 * self.sigma * diag(i).sqrt() == self.mean[i]) {
                return Some(Termination::NoEffectCoord);
            }
        }
        None
    }
}
