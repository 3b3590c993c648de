//! What a CMA-ES run may be told: population size, budgets and stop tolerances.

use serde::{Deserialize, Serialize};

use crate::optim::{OptimError, positive};

/// Every setting has pycma's or the tutorial's default; `None` switches a criterion off.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CmaesSettings {
    /// λ, candidates per iteration; by default 4 + ⌊3 ln n⌋.
    pub population: Option<usize>,
    /// Stop before an iteration that would take the evaluation count past this.
    pub max_fevals: Option<u64>,
    /// Stop once this many iterations are done.
    pub max_iterations: Option<u64>,
    /// Stop once an evaluated fitness is at or below this.
    pub target_f: Option<f64>,
    /// Stop when the best fitness of the last 10 + ⌈30n/λ⌉ iterations, and the fitness of
    /// the current one, each range over less than this (pycma's default 1e-11).
    pub tol_fun: Option<f64>,
    /// Stop when σ·|p_c,i| and σ·√C_ii are below this in every coordinate (pycma: 1e-11).
    pub tol_x: Option<f64>,
    /// Stop when σ·√max(diag C) falls below this times σ₀ (the tutorial's TolX, 1e-12).
    pub sigma_collapse: Option<f64>,
    /// Stop when the condition number of C exceeds this (1e14).
    pub max_condition: Option<f64>,
    /// Stop when a step of 0.1 standard deviations along a principal axis, or of 0.2 in a
    /// coordinate, no longer changes the mean.
    pub no_effect: bool,
    /// Decompose C this many times less often than the tutorial's 1/((c_1+c_μ)·n·10)
    /// iterations. The decomposition dominates an iteration's cost from n ≈ 30 on, and
    /// 15× fewer cost no evaluations on the reference functions at n = 10, 30 and 100
    /// (BENCHMARKS.md, which also has the figures for 1×, 5× and 30×).
    pub lazy_eigen_factor: f64,
}

impl Default for CmaesSettings {
    fn default() -> Self {
        Self {
            population: None,
            max_fevals: None,
            max_iterations: None,
            target_f: None,
            tol_fun: Some(1e-11),
            tol_x: Some(1e-11),
            sigma_collapse: Some(1e-12),
            max_condition: Some(1e14),
            no_effect: true,
            lazy_eigen_factor: 15.0,
        }
    }
}

impl CmaesSettings {
    /// Checks every setting, naming the first that is out of range.
    pub fn validate(&self) -> Result<(), OptimError> {
        if let Some(lambda) = self.population
            && lambda < 2
        {
            return Err(OptimError::Setting {
                name: "population",
                reason: format!("must be at least 2, not {lambda}"),
            });
        }
        if let Some(target) = self.target_f
            && !target.is_finite()
        {
            return Err(OptimError::Setting {
                name: "target_f",
                reason: format!("must be finite, not {target}"),
            });
        }
        for (name, value) in [
            ("tol_fun", self.tol_fun),
            ("tol_x", self.tol_x),
            ("sigma_collapse", self.sigma_collapse),
        ] {
            if let Some(value) = value {
                positive(name, value)?;
            }
        }
        if let Some(limit) = self.max_condition
            && !(limit.is_finite() && limit > 1.0)
        {
            return Err(OptimError::Setting {
                name: "max_condition",
                reason: format!("must be a finite number above 1, not {limit}"),
            });
        }
        if !(self.lazy_eigen_factor.is_finite() && self.lazy_eigen_factor >= 1.0) {
            return Err(OptimError::Setting {
                name: "lazy_eigen_factor",
                reason: format!("must be at least 1, not {}", self.lazy_eigen_factor),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_settings_are_named() {
        assert_eq!(CmaesSettings::default().validate(), Ok(()));
        let cases = [
            (
                CmaesSettings {
                    population: Some(1),
                    ..Default::default()
                },
                "population",
            ),
            (
                CmaesSettings {
                    tol_fun: Some(-1.0),
                    ..Default::default()
                },
                "tol_fun",
            ),
            (
                CmaesSettings {
                    target_f: Some(f64::NAN),
                    ..Default::default()
                },
                "target_f",
            ),
            (
                CmaesSettings {
                    max_condition: Some(0.5),
                    ..Default::default()
                },
                "max_condition",
            ),
            (
                CmaesSettings {
                    lazy_eigen_factor: 0.0,
                    ..Default::default()
                },
                "lazy_eigen_factor",
            ),
        ];
        for (settings, key) in cases {
            match settings.validate() {
                Err(OptimError::Setting { name, .. }) => assert_eq!(name, key),
                other => panic!("{key}: {other:?}"),
            }
        }
    }

    #[test]
    fn unknown_keys_are_refused() {
        let err = serde_json::from_str::<CmaesSettings>(r#"{"tolfun": 1e-9}"#).unwrap_err();
        assert!(err.to_string().contains("tolfun"), "{err}");
    }
}
