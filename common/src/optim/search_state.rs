//! A CMA-ES run's search distribution at its end (step size and covariance), so that a
//! child structure can start where its parent's run left off instead of from an
//! isotropic σ₀: the covariance took most of the parent's evaluations to learn.

use serde::{Deserialize, Serialize};

use crate::simd::Kernel;

/// The largest structure whose search distribution is kept and inherited: its
/// covariance, 1024 · 1025 / 2 numbers (4 MiB), fits a wire message with room to spare.
/// A larger child starts isotropic, as without inheritance.
pub const MAX_INHERITED_WEIGHTS: usize = 1024;

/// The step size σ and covariance C of a search distribution over n weights; its
/// mean is the individual's weights, kept elsewhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchState {
    /// The step size σ.
    pub sigma: f64,
    /// C's upper triangle, column by column: C\[i\]\[j\] for i ≤ j, j = 0, 1, …, n − 1;
    /// n(n + 1)/2 numbers.
    pub covariance: Vec<f64>,
}

/// Where the packed upper triangle keeps C\[i\]\[j\] (i ≤ j).
fn packed(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

impl SearchState {
    /// An isotropic distribution: C = I with step `sigma`.
    pub fn isotropic(n: usize, sigma: f64) -> Self {
        let mut covariance = vec![0.0; n * (n + 1) / 2];
        for i in 0..n {
            covariance[packed(i, i)] = 1.0;
        }
        SearchState { sigma, covariance }
    }

    /// From a full n×n C (column-major; only its upper triangle is read).
    pub fn from_upper(n: usize, sigma: f64, cov: &[f64]) -> Self {
        let mut covariance = Vec::with_capacity(n * (n + 1) / 2);
        for j in 0..n {
            covariance.extend((0..=j).map(|i| cov[j * n + i]));
        }
        SearchState { sigma, covariance }
    }

    /// C\[i\]\[j\], either order.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
        self.covariance[packed(lo, hi)]
    }

    /// The full symmetric C, n×n column-major.
    pub fn full(&self, n: usize) -> Vec<f64> {
        let mut cov = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..=j {
                let c = self.covariance[packed(i, j)];
                cov[j * n + i] = c;
                cov[i * n + j] = c;
            }
        }
        cov
    }

    /// Why this is not a distribution over `n` weights, if it is not: the triangle's
    /// length, a step size that is not a positive finite number, a non-finite entry or a
    /// diagonal entry that is not positive. (Positive definiteness is checked where C is
    /// decomposed, by the optimiser that starts from it.)
    pub fn check(&self, n: usize) -> Result<(), String> {
        let expected = n * (n + 1) / 2;
        if self.covariance.len() != expected {
            return Err(format!(
                "its covariance has {} entries; {n} weights need {expected}",
                self.covariance.len()
            ));
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(format!("its step size {} is not positive", self.sigma));
        }
        if let Some(k) = self.covariance.iter().position(|c| !c.is_finite()) {
            return Err(format!("covariance entry {k} is not finite"));
        }
        if let Some(i) = (0..n).find(|&i| self.get(i, i) <= 0.0) {
            return Err(format!("covariance diagonal entry {i} is not positive"));
        }
        Ok(())
    }

    /// The median over the weights of their steps σ·√Cᵢᵢ (n ≥ 1 weights).
    pub fn median_step(&self, n: usize) -> f64 {
        let mut steps: Vec<f64> = (0..n).map(|i| self.sigma * self.get(i, i).sqrt()).collect();
        steps.sort_by(f64::total_cmp);
        steps[n / 2]
    }

    /// This distribution with σ raised, when needed, so that its median step is at least
    /// `step`; C, and so the distribution's shape, unchanged. A run that stalled ends
    /// with steps far below any useful restart's, and a child that kept them would only
    /// polish its parent's optimum.
    pub fn with_median_step_at_least(&self, n: usize, step: f64) -> SearchState {
        let median = self.median_step(n);
        let sigma = if median < step {
            self.sigma * (step / median)
        } else {
            self.sigma
        };
        SearchState {
            sigma,
            covariance: self.covariance.clone(),
        }
    }

    /// This distribution with C's eigenvalues raised, where needed, to at least the
    /// largest over `max_condition`, its eigenvectors kept; unchanged (bit for bit) when
    /// C is already that well conditioned. None if C has a non-finite entry or no
    /// positive eigenvalue.
    pub fn with_condition_at_most(&self, n: usize, max_condition: f64) -> Option<SearchState> {
        let cov = self.full(n);
        let (mut values, mut vectors) = (vec![0.0; n], vec![0.0; n * n]);
        let mut work = super::eigen::EigenWork::default();
        if !super::eigen::symmetric_eigen(Kernel::Auto, &cov, &mut values, &mut vectors, &mut work)
        {
            return None;
        }
        let largest = values.iter().copied().fold(0.0f64, f64::max);
        if largest <= 0.0 {
            return None;
        }
        let floor = largest / max_condition;
        if values.iter().all(|&v| v >= floor) {
            return Some(self.clone());
        }
        let raised: Vec<f64> = values.iter().map(|&v| v.max(floor)).collect();
        // C = Σ_k λ_k b_k b_kᵀ, packed column by column.
        let mut covariance = Vec::with_capacity(n * (n + 1) / 2);
        for j in 0..n {
            for i in 0..=j {
                let c: f64 = (0..n)
                    .map(|k| raised[k] * vectors[k * n + i] * vectors[k * n + j])
                    .sum();
                covariance.push(c);
            }
        }
        Some(SearchState {
            sigma: self.sigma,
            covariance,
        })
    }

    /// The distribution a child starts from, whose weight k is the parent's weight
    /// `from_parent[k]` or new (`None`): the parent's σ, and its covariance among the
    /// kept weights (a principal submatrix, so still positive definite); a new weight
    /// gets variance (`new_step` / σ)², so its step is `new_step`, uncorrelated. Weights
    /// the child dropped are left out.
    pub fn for_child(&self, from_parent: &[Option<usize>], new_step: f64) -> SearchState {
        let n = from_parent.len();
        let ratio = new_step / self.sigma;
        let new_variance = ratio * ratio;
        let mut covariance = Vec::with_capacity(n * (n + 1) / 2);
        for (j, pj) in from_parent.iter().enumerate() {
            for (i, pi) in from_parent[..=j].iter().enumerate() {
                covariance.push(match (pi, pj) {
                    (Some(a), Some(b)) => self.get(*a, *b),
                    _ if i == j => new_variance,
                    _ => 0.0,
                });
            }
        }
        SearchState {
            sigma: self.sigma,
            covariance,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three() -> SearchState {
        // C = [[4, 1, 0.5], [1, 9, 2], [0.5, 2, 16]]
        SearchState {
            sigma: 0.5,
            covariance: vec![4.0, 1.0, 9.0, 0.5, 2.0, 16.0],
        }
    }

    #[test]
    fn the_packed_triangle_reads_and_unpacks_symmetrically() {
        let s = three();
        assert_eq!(s.get(0, 2), 0.5);
        assert_eq!(s.get(2, 0), 0.5);
        assert_eq!(s.get(1, 1), 9.0);
        let full = s.full(3);
        assert_eq!(SearchState::from_upper(3, 0.5, &full), s);
        assert_eq!(full[2 * 3 + 1], 2.0);
        assert_eq!(full[3 + 2], 2.0);
    }

    #[test]
    fn a_child_keeps_its_kept_weights_covariance_and_gives_new_ones_their_step() {
        // Child weights: parent 2, new, parent 0 (parent weight 1 was removed).
        let child = three().for_child(&[Some(2), None, Some(0)], 0.1);
        assert_eq!(child.sigma, 0.5);
        assert_eq!(child.get(0, 0), 16.0);
        assert_eq!(child.get(2, 2), 4.0);
        assert_eq!(child.get(0, 2), 0.5);
        // σ · √C₁₁ is the new weight's step.
        assert!((child.sigma * child.get(1, 1).sqrt() - 0.1).abs() < 1e-15);
        assert_eq!(child.get(0, 1), 0.0);
        assert_eq!(child.get(1, 2), 0.0);
        assert_eq!(child.check(3), Ok(()));
    }

    #[test]
    fn a_floor_on_the_median_step_rescales_sigma_and_keeps_the_shape() {
        // Steps 0.5 · (2, 3, 4): median 1.5.
        let s = three();
        assert_eq!(s.median_step(3), 1.5);
        let raised = s.with_median_step_at_least(3, 6.0);
        assert_eq!(raised.sigma, 2.0);
        assert_eq!(raised.covariance, s.covariance);
        assert_eq!(raised.median_step(3), 6.0);
        assert_eq!(s.with_median_step_at_least(3, 1.5), s);
        assert_eq!(s.with_median_step_at_least(3, 0.1), s);
    }

    #[test]
    fn an_ill_conditioned_or_rounding_indefinite_covariance_is_raised_to_the_limit() {
        let s = three();
        assert_eq!(
            s.with_condition_at_most(3, 1e10),
            Some(s.clone()),
            "untouched"
        );
        // Eigenvalues 1, 1e-16 and -1e-17 (rounded indefinite) along a rotated basis.
        let (c, si) = (0.6, 0.8);
        let basis = [[c, si, 0.0], [-si, c, 0.0], [0.0, 0.0, 1.0]];
        let values = [1.0, 1e-16, -1e-17];
        let mut full = vec![0.0; 9];
        for j in 0..3 {
            for i in 0..3 {
                full[j * 3 + i] = (0..3).map(|k| values[k] * basis[k][i] * basis[k][j]).sum();
            }
        }
        let bad = SearchState::from_upper(3, 0.5, &full);
        let fixed = bad.with_condition_at_most(3, 1e10).unwrap();
        assert_eq!(fixed.sigma, 0.5);
        // The largest eigenvalue's direction keeps its variance, the others get 1e-10.
        let along = |s: &SearchState, v: [f64; 3]| -> f64 {
            (0..3)
                .map(|i| (0..3).map(|j| v[i] * s.get(i, j) * v[j]).sum::<f64>())
                .sum()
        };
        assert!((along(&fixed, basis[0]) - 1.0).abs() < 1e-12);
        for k in [1, 2] {
            assert!((along(&fixed, basis[k]) - 1e-10).abs() < 1e-13, "{k}");
        }
        let mut nan = three();
        nan.covariance[1] = f64::NAN;
        assert_eq!(nan.with_condition_at_most(3, 1e10), None);
    }

    #[test]
    fn malformed_states_are_named() {
        assert!(three().check(4).unwrap_err().contains("10"));
        let mut s = three();
        s.sigma = f64::NAN;
        assert!(s.check(3).unwrap_err().contains("step size"));
        let mut s = three();
        s.covariance[4] = f64::INFINITY;
        assert!(s.check(3).unwrap_err().contains("entry 4"));
        let mut s = three();
        s.covariance[2] = 0.0;
        assert!(s.check(3).unwrap_err().contains("diagonal entry 1"));
        assert_eq!(SearchState::isotropic(3, 1.0).check(3), Ok(()));
    }
}
