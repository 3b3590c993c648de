//! CMA-ES strategy parameters, derived from the dimension and λ as in Hansen's tutorial
//! ("The CMA Evolution Strategy: A Tutorial", Table 1, with negative weights for active
//! covariance updates). Where the tutorial and pycma 4.x differ, we take pycma's values,
//! since pycma's evaluation counts are the reference we are measured against:
//! c_σ = (μ_eff + 2)/(n + μ_eff + 3) (the tutorial: … + 5), and
//! c_μ's numerator α_cov·(1/4 + μ_eff + 1/μ_eff − 2).

use crate::detmath::ln;

/// The fixed numbers of one CMA-ES run.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub n: usize,
    pub lambda: usize,
    pub mu: usize,
    /// One weight per rank: positive for the μ best, then zero or negative.
    pub weights: Vec<f64>,
    pub weight_sum: f64,
    pub mu_eff: f64,
    pub c_sigma: f64,
    pub d_sigma: f64,
    pub c_c: f64,
    pub c_1: f64,
    pub c_mu: f64,
    /// E‖N(0, I)‖.
    pub chi_n: f64,
    /// Iterations between eigendecompositions of C.
    pub eigen_interval: u64,
    /// Length of the best-fitness window of the tol_fun criterion.
    pub tol_fun_window: usize,
}

/// x², written once so the parameter formulas read like the tutorial's.
fn square(x: f64) -> f64 {
    x * x
}

/// The tutorial's default population size for n coordinates, 4 + ⌊3 ln n⌋.
pub fn default_lambda(n: usize) -> usize {
    4 + (3.0 * ln(n as f64)).floor() as usize
}

impl Params {
    /// `lazy_factor` stretches the tutorial's eigendecomposition interval
    /// 1/((c_1 + c_μ)·n·10) iterations.
    pub fn new(n: usize, lambda: usize, lazy_factor: f64) -> Self {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| ln((lambda as f64 + 1.0) / 2.0) - ln(i as f64))
            .collect();
        let (positive, negative) = raw.split_at(mu);
        let sum_pos: f64 = positive.iter().sum();
        let mu_eff = sum_pos * sum_pos / positive.iter().map(|w| w * w).sum::<f64>();
        let neg: Vec<f64> = negative.iter().copied().filter(|w| *w < 0.0).collect();
        let sum_neg: f64 = neg.iter().map(|w| -w).sum();
        let mu_eff_neg = if neg.is_empty() {
            0.0
        } else {
            sum_neg * sum_neg / neg.iter().map(|w| w * w).sum::<f64>()
        };

        let alpha_cov = 2.0;
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 3.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = alpha_cov / (square(nf + 1.3) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (0.25 + mu_eff + 1.0 / mu_eff - 2.0)
                / (square(nf + 2.0) + alpha_cov * mu_eff / 2.0),
        );

        // Negative weights sum to −α⁻, the tutorial's min(α_μ⁻, α_μeff⁻, α_posdef⁻).
        let alpha_neg = (1.0 + c_1 / c_mu)
            .min(1.0 + 2.0 * mu_eff_neg / (mu_eff + 2.0))
            .min((1.0 - c_1 - c_mu) / (nf * c_mu));
        let weights: Vec<f64> = raw
            .iter()
            .map(|&w| {
                if w >= 0.0 {
                    w / sum_pos
                } else {
                    alpha_neg * w / sum_neg
                }
            })
            .collect();
        let weight_sum = weights.iter().sum();

        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let tutorial_interval = 1.0 / ((c_1 + c_mu) * nf * 10.0);
        let eigen_interval = (lazy_factor * tutorial_interval).ceil().max(1.0) as u64;
        let tol_fun_window = 10 + (30.0 * nf / lambda as f64).ceil() as usize;
        Self {
            n,
            lambda,
            mu,
            weights,
            weight_sum,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            eigen_interval,
            tol_fun_window,
        }
    }
}

#[cfg(test)]
// Test statistics and matrices, no fitness: libm is fine here.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, digits: i32) -> bool {
        (a - b).abs() < 0.5 * 10f64.powi(-digits)
    }

    #[test]
    fn hansen_defaults_at_n_10() {
        let p = Params::new(10, default_lambda(10), 1.0);
        assert_eq!((p.lambda, p.mu), (10, 5));
        assert!(close(p.mu_eff, 3.1673, 4), "mu_eff {}", p.mu_eff);
        assert!(close(p.c_1, 0.015284, 6), "c_1 {}", p.c_1);
        assert!(close(p.c_mu, 0.023552, 6), "c_mu {}", p.c_mu);
        assert!(close(p.c_c, 0.29499, 5), "c_c {}", p.c_c);
        // pycma's c_σ; the tutorial's (μ_eff + 2)/(n + μ_eff + 5) would be 0.28443.
        assert!(close(p.c_sigma, 0.3196, 4), "c_sigma {}", p.c_sigma);
        assert_eq!(p.tol_fun_window, 40);
    }

    #[test]
    fn weights_are_normalised_and_ordered() {
        for n in [2, 10, 30, 100] {
            let p = Params::new(n, default_lambda(n), 1.0);
            let pos: f64 = p.weights[..p.mu].iter().sum();
            assert!((pos - 1.0).abs() < 1e-12);
            assert!(p.weights.windows(2).all(|w| w[0] >= w[1]));
            assert!(p.weights[p.mu..].iter().all(|w| *w <= 0.0));
            let neg: f64 = p.weights[p.mu..].iter().sum();
            // Active updates may not remove more than positive definiteness allows.
            assert!(-neg <= (1.0 - p.c_1 - p.c_mu) / (n as f64 * p.c_mu) + 1e-12);
        }
    }

    #[test]
    fn lazy_factor_stretches_the_eigen_interval() {
        let tutorial = Params::new(100, default_lambda(100), 1.0).eigen_interval;
        let lazy = Params::new(100, default_lambda(100), 5.0).eigen_interval;
        assert_eq!(tutorial, 2);
        assert_eq!(lazy, 6);
    }
}
