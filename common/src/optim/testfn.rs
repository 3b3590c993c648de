//! The reference test functions of the optimiser benchmark and tests (minimum 0).
//! They are written as the reference protocol (pycma's) writes them, with libm: they
//! score no task and decide no evolved weight, so detmath's rule does not reach them.
#![allow(clippy::disallowed_methods)]

use std::f64::consts::PI;

/// A reference test function; each has its minimum 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Function {
    /// f = Σ xᵢ².
    Sphere,
    /// Condition 1e6: fᵢ = 10^(6(i−1)/(n−1))·xᵢ².
    Ellipsoid,
    /// f = Σ 100(xᵢ₊₁ − xᵢ²)² + (1 − xᵢ)², minimal at x = (1, …, 1).
    Rosenbrock,
    /// f = 10n + Σ (xᵢ² − 10 cos 2πxᵢ), with a grid of local minima.
    Rastrigin,
}

impl Function {
    /// Every function, in declaration order.
    pub const ALL: [Function; 4] = [
        Function::Sphere,
        Function::Ellipsoid,
        Function::Rosenbrock,
        Function::Rastrigin,
    ];

    /// The function's lower-case name, e.g. `sphere`.
    pub fn name(self) -> &'static str {
        match self {
            Function::Sphere => "sphere",
            Function::Ellipsoid => "ellipsoid",
            Function::Rosenbrock => "rosenbrock",
            Function::Rastrigin => "rastrigin",
        }
    }
}

/// The value of `function` at `x`.
pub fn evaluate(function: Function, x: &[f64]) -> f64 {
    let n = x.len();
    match function {
        Function::Sphere => x.iter().map(|v| v * v).sum(),
        Function::Ellipsoid => {
            let exponent = |i: usize| {
                if n > 1 {
                    6.0 * i as f64 / (n - 1) as f64
                } else {
                    0.0
                }
            };
            x.iter()
                .enumerate()
                .map(|(i, v)| 10f64.powf(exponent(i)) * v * v)
                .sum()
        }
        Function::Rosenbrock => x
            .windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum(),
        Function::Rastrigin => {
            10.0 * n as f64
                + x.iter()
                    .map(|v| v * v - 10.0 * (2.0 * PI * v).cos())
                    .sum::<f64>()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        assert_eq!(evaluate(Function::Sphere, &[1.0, 2.0]), 5.0);
        assert_eq!(evaluate(Function::Ellipsoid, &[1.0, 1.0]), 1.0 + 1e6);
        assert_eq!(evaluate(Function::Rosenbrock, &[1.0, 1.0, 1.0]), 0.0);
        assert_eq!(evaluate(Function::Rosenbrock, &[0.0, 0.0]), 1.0);
        assert!(evaluate(Function::Rastrigin, &[0.0; 5]).abs() < 1e-12);
        assert!((evaluate(Function::Rastrigin, &[0.5]) - 20.25).abs() < 1e-12);
    }
}
