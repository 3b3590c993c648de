//! The O(n²) loops of a CMA-ES iteration, written as sums of scaled columns (axpy form)
//! so that they vectorise across rows without reordering any sum: the AVX2 and portable
//! copies give the same bits, and so does every machine of a cluster.

use crate::simd::kernel_fn;

/// Scaled vectors added to `y` per pass over it: one load and store of `y` per group.
const GROUP: usize = 4;

#[inline(always)]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `y += Σ a_k·x_k` over the terms in order; every element sees the same additions in
/// the same order as one axpy per term would give.
#[inline(always)]
fn add_scaled_columns<'a>(terms: impl Iterator<Item = (f64, &'a [f64])>, y: &mut [f64]) {
    let len = y.len();
    let mut group: [(f64, &[f64]); GROUP] = [(0.0, &[]); GROUP];
    let mut filled = 0;
    for (a, x) in terms {
        group[filled] = (a, &x[..len]);
        filled += 1;
        if filled == GROUP {
            let [(a0, x0), (a1, x1), (a2, x2), (a3, x3)] = group;
            for i in 0..len {
                y[i] = (((y[i] + a0 * x0[i]) + a1 * x1[i]) + a2 * x2[i]) + a3 * x3[i];
            }
            filled = 0;
        }
    }
    for &(a, x) in &group[..filled] {
        axpy(a, x, y);
    }
}

kernel_fn! {
    /// `out = B·v` for the n×n column-major `b`.
    pub fn mat_vec(b: &[f64], v: &[f64], out: &mut [f64]) {
        let n = v.len();
        out.fill(0.0);
        for (column, &vj) in b.chunks_exact(n).zip(v) {
            axpy(vj, column, out);
        }
    }
}

kernel_fn! {
    /// For every candidate k: `y_k = B·(d ∘ z_k)` and `x_k = mean + σ·y_k`; `z`, `y` and
    /// `x` hold the candidates' vectors one after another. Columns of B are added in
    /// order, GROUP per pass; each group serves every candidate while it is in L1 cache
    /// (B itself outgrows L1 from n ≈ 60).
    pub fn sample(
        b: &[f64],
        d: &[f64],
        mean: &[f64],
        sigma: f64,
        z: &[f64],
        y: &mut [f64],
        x: &mut [f64],
    ) {
        let n = mean.len();
        y.fill(0.0);
        for first in (0..n).step_by(GROUP) {
            let columns = first..(first + GROUP).min(n);
            for (zk, yk) in z.chunks_exact(n).zip(y.chunks_exact_mut(n)) {
                let terms = columns.clone().map(|j| (d[j] * zk[j], &b[j * n..][..n]));
                add_scaled_columns(terms, yk);
            }
        }
        for (xk, yk) in x.chunks_exact_mut(n).zip(y.chunks_exact(n)) {
            for ((xi, &mi), &yi) in xk.iter_mut().zip(mean).zip(yk) {
                *xi = mi + sigma * yi;
            }
        }
    }
}

kernel_fn! {
    /// The covariance update on the upper triangle of the n×n column-major `c`:
    /// `C ← decay·C + c_1·p_c·p_cᵀ + Σ_k coefs_k·y_{order_k}·y_{order_k}ᵀ`, terms added in
    /// that order. The lower triangle is left alone and mirrored before decomposition.
    pub fn update_covariance(
        c: &mut [f64],
        decay: f64,
        c_1: f64,
        p_c: &[f64],
        y: &[f64],
        order: &[usize],
        coefs: &[f64],
    ) {
        let n = p_c.len();
        for (j, column) in c.chunks_exact_mut(n).enumerate() {
            let upper = &mut column[..=j];
            for cij in upper.iter_mut() {
                *cij *= decay;
            }
            axpy(c_1 * p_c[j], &p_c[..=j], upper);
            let terms = order.iter().zip(coefs).map(|(&k, &coef)| {
                let yk = &y[k * n..][..n];
                (coef * yk[j], &yk[..=j])
            });
            add_scaled_columns(terms, upper);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::Kernel;

    fn pseudo(len: usize, seed: u64) -> Vec<f64> {
        (0..len as u64)
            .map(|i| (((i + 1) * 2654435761 + seed * 97) % 1000) as f64 / 500.0 - 1.0)
            .collect()
    }

    #[test]
    fn kernels_match_plain_formulas_and_each_other() {
        let n = 7;
        let b = pseudo(n * n, 1);
        let v = pseudo(n, 2);
        let mut out = vec![0.0; n];
        mat_vec(Kernel::Auto, &b, &v, &mut out);
        for i in 0..n {
            let want: f64 = (0..n).map(|j| b[j * n + i] * v[j]).sum();
            assert!((out[i] - want).abs() < 1e-12);
        }

        let lambda = 5;
        let (d, mean, z) = (pseudo(n, 3), pseudo(n, 4), pseudo(n * lambda, 5));
        let run = |kernel| {
            let (mut y, mut x) = (vec![0.0; n * lambda], vec![0.0; n * lambda]);
            sample(kernel, &b, &d, &mean, 0.5, &z, &mut y, &mut x);
            let mut c = pseudo(n * n, 6);
            let coefs = [0.3, 0.2, -0.1];
            update_covariance(kernel, &mut c, 0.9, 0.05, &v, &y, &[4, 0, 2], &coefs);
            (y, x, c)
        };
        let (y, x, c) = run(Kernel::Auto);
        assert_eq!((y.clone(), x.clone(), c.clone()), run(Kernel::Portable));
        for i in 0..n {
            let want: f64 = (0..n).map(|j| b[j * n + i] * d[j] * z[n + j]).sum();
            assert!((y[n + i] - want).abs() < 1e-12);
            assert!((x[n + i] - (mean[i] + 0.5 * want)).abs() < 1e-12);
        }
        let c0 = pseudo(n * n, 6);
        let (i, j) = (2, 5);
        let want = 0.9 * c0[j * n + i]
            + 0.05 * v[i] * v[j]
            + 0.3 * y[4 * n + i] * y[4 * n + j]
            + 0.2 * y[i] * y[j]
            - 0.1 * y[2 * n + i] * y[2 * n + j];
        assert!((c[j * n + i] - want).abs() < 1e-12);
        assert_eq!(
            c[i * n + j],
            c0[i * n + j],
            "the lower triangle is untouched"
        );
    }
}
