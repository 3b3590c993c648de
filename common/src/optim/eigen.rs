//! The symmetric eigendecomposition of C: Householder tridiagonalisation, then implicit QL
//! with Wilkinson shifts (the classic tred2/tql2 pair). Our own rather than nalgebra's
//! because at n ≥ 30 it is most of an iteration's cost: here every O(n³) loop runs down
//! contiguous columns and every dot product keeps eight partial sums, so the loops
//! vectorise (BENCHMARKS.md has the ratio). Sums have a fixed order, so the portable and
//! the vector copies give the same bits, and so does every machine of a cluster.

use crate::simd::kernel_fn;

/// QL sweeps allowed per eigenvalue before giving up (two or three are typical).
const MAX_SWEEPS: usize = 64;

/// Partial sums per dot product: one AVX-512 register, two AVX2 ones.
const LANES: usize = 8;

/// Buffers for one decomposition, kept between calls.
#[derive(Clone, Debug, Default)]
pub struct EigenWork {
    matrix: Vec<f64>,
    off_diagonal: Vec<f64>,
    betas: Vec<f64>,
    p: Vec<f64>,
    w: Vec<f64>,
}

/// Σ a_i·b_i with eight interleaved partial sums, added pairwise at the end.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let (a_chunks, b_chunks) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = a_chunks
        .remainder()
        .iter()
        .zip(b_chunks.remainder())
        .fold(0.0, |sum, (x, y)| sum + x * y);
    for (ca, cb) in a_chunks.zip(b_chunks) {
        for lane in 0..LANES {
            acc[lane] += ca[lane] * cb[lane];
        }
    }
    (((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))) + tail
}

/// √(a² + b²) from IEEE operations only (libm's `hypot` may differ between machines in
/// the last bit); squares directly, rescaling only where they would over- or underflow.
#[inline(always)]
fn hypot(a: f64, b: f64) -> f64 {
    let sum = a * a + b * b;
    if sum.is_normal() && sum < f64::MAX {
        return sum.sqrt();
    }
    let (a, b) = (a.abs(), b.abs());
    let (big, small) = if a > b { (a, b) } else { (b, a) };
    if big == 0.0 || !big.is_finite() {
        return big;
    }
    let ratio = small / big;
    big * (1.0 + ratio * ratio).sqrt()
}

/// Reduces the symmetric `a` (n×n, column-major, both triangles) to tridiagonal form
/// T = Qᵀ·A·Q: the diagonal goes to `diag`, the subdiagonal to `off[..n-1]`, and the
/// Householder vectors v_k (H_k = I − β_k·v_k·v_kᵀ) stay in column k below the diagonal.
#[inline(always)]
fn tridiagonalise(n: usize, a: &mut [f64], diag: &mut [f64], work: &mut EigenWork) {
    let (off, betas) = (&mut work.off_diagonal, &mut work.betas);
    for k in 0..n.saturating_sub(2) {
        let m = n - k - 1;
        let (head, tail) = a.split_at_mut((k + 1) * n);
        diag[k] = head[k * n + k];
        let v = &mut head[k * n + k + 1..];
        let norm2 = dot(v, v);
        if norm2 == 0.0 {
            off[k] = 0.0;
            betas[k] = 0.0;
            continue;
        }
        let alpha = norm2.sqrt();
        let x0 = v[0];
        let signed_alpha = if x0 >= 0.0 { alpha } else { -alpha };
        off[k] = -signed_alpha;
        v[0] = x0 + signed_alpha;
        // 2/(vᵀv), with vᵀv = 2α(α + |x₀|).
        let beta = 1.0 / (alpha * (alpha + x0.abs()));
        betas[k] = beta;

        // p = β·A₂₂·v over the trailing columns, then w = p − (β/2)(pᵀv)·v.
        let (p, w) = (&mut work.p[..m], &mut work.w[..m]);
        p.fill(0.0);
        for (column, &vj) in tail.chunks_exact(n).zip(v.iter()) {
            for (pi, &aij) in p.iter_mut().zip(&column[k + 1..]) {
                *pi += vj * aij;
            }
        }
        for pi in p.iter_mut() {
            *pi *= beta;
        }
        let half_k = 0.5 * beta * dot(p, v);
        for ((wi, &pi), &vi) in w.iter_mut().zip(p.iter()).zip(v.iter()) {
            *wi = pi - half_k * vi;
        }
        // A₂₂ ← A₂₂ − v·wᵀ − w·vᵀ; each element's two products are added before the
        // subtraction, so A₂₂ stays exactly symmetric.
        for ((column, &wj), &vj) in tail.chunks_exact_mut(n).zip(w.iter()).zip(v.iter()) {
            for ((aij, &vi), &wi) in column[k + 1..].iter_mut().zip(v.iter()).zip(w.iter()) {
                *aij -= wj * vi + vj * wi;
            }
        }
    }
    match n {
        0 => {}
        1 => {
            diag[0] = a[0];
            off[0] = 0.0;
        }
        _ => {
            diag[n - 2] = a[(n - 2) * n + n - 2];
            off[n - 2] = a[(n - 2) * n + n - 1];
            diag[n - 1] = a[(n - 1) * n + n - 1];
            off[n - 1] = 0.0;
        }
    }
}

/// Q = H_0·H_1·…·H_{n-3} into `q`, accumulated backwards so that each reflection only
/// touches the columns it changes.
#[inline(always)]
fn accumulate_reflections(n: usize, a: &[f64], betas: &[f64], q: &mut [f64]) {
    q.fill(0.0);
    for i in 0..n {
        q[i * n + i] = 1.0;
    }
    for k in (0..n.saturating_sub(2)).rev() {
        let beta = betas[k];
        if beta == 0.0 {
            continue;
        }
        let v = &a[k * n + k + 1..(k + 1) * n];
        for column in q[(k + 1) * n..].chunks_exact_mut(n) {
            let rows = &mut column[k + 1..];
            let r = beta * dot(v, rows);
            for (qi, &vi) in rows.iter_mut().zip(v) {
                *qi -= r * vi;
            }
        }
    }
}

/// Implicit QL on the tridiagonal (diag, off), rotating the columns of `z` along; false
/// if an eigenvalue has not converged after `MAX_SWEEPS` sweeps.
#[inline(always)]
fn ql_implicit(n: usize, diag: &mut [f64], off: &mut [f64], z: &mut [f64]) -> bool {
    for l in 0..n {
        let mut sweeps = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let scale = diag[m].abs() + diag[m + 1].abs();
                if off[m].abs() <= f64::EPSILON * scale {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            sweeps += 1;
            if sweeps > MAX_SWEEPS {
                return false;
            }
            let mut g = (diag[l + 1] - diag[l]) / (2.0 * off[l]);
            let mut r = hypot(g, 1.0);
            g = diag[m] - diag[l] + off[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut underflow = false;
            for i in (l..m).rev() {
                let f = s * off[i];
                let b = c * off[i];
                r = hypot(f, g);
                off[i + 1] = r;
                if r == 0.0 {
                    diag[i + 1] -= p;
                    off[m] = 0.0;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = diag[i + 1] - p;
                r = (diag[i] - g) * s + 2.0 * c * b;
                p = s * r;
                diag[i + 1] = g + p;
                g = c * r - b;
                let (left, right) = z.split_at_mut((i + 1) * n);
                for (zi, zj) in left[i * n..].iter_mut().zip(&mut right[..n]) {
                    let h = *zj;
                    *zj = s * *zi + c * h;
                    *zi = c * *zi - s * h;
                }
            }
            if !underflow {
                diag[l] -= p;
                off[l] = g;
                off[m] = 0.0;
            }
        }
    }
    true
}

kernel_fn! {
    /// Eigenvalues of the symmetric n×n column-major `a` (both triangles; left untouched)
    /// into `values` and orthonormal eigenvectors into the columns of `vectors`, in no
    /// particular order. False if QL did not converge (non-finite input).
    pub fn symmetric_eigen(
        a: &[f64],
        values: &mut [f64],
        vectors: &mut [f64],
        work: &mut EigenWork,
    ) -> bool {
        let n = values.len();
        work.matrix.clear();
        work.matrix.extend_from_slice(&a[..n * n]);
        for buffer in [&mut work.off_diagonal, &mut work.betas, &mut work.p, &mut work.w] {
            buffer.resize(n, 0.0);
        }
        let mut matrix = std::mem::take(&mut work.matrix);
        tridiagonalise(n, &mut matrix, values, work);
        accumulate_reflections(n, &matrix, &work.betas, vectors);
        work.matrix = matrix;
        ql_implicit(n, values, &mut work.off_diagonal, vectors)
    }
}

#[cfg(test)]
// Test statistics and matrices, no fitness: libm is fine here.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use crate::simd::Kernel;
    use nalgebra::DMatrix;

    /// A symmetric matrix with entries from a fixed integer hash, plus `shift` on the
    /// diagonal.
    fn symmetric(n: usize, seed: u64, shift: f64) -> Vec<f64> {
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..=j {
                let h = ((i * 31 + j * 17) as u64 + seed * 7919).wrapping_mul(2654435761) % 2000;
                let value = h as f64 / 1000.0 - 1.0 + if i == j { shift } else { 0.0 };
                a[j * n + i] = value;
                a[i * n + j] = value;
            }
        }
        a
    }

    fn decompose(a: &[f64], n: usize, kernel: Kernel) -> (Vec<f64>, Vec<f64>) {
        let (mut values, mut vectors) = (vec![0.0; n], vec![0.0; n * n]);
        let converged = symmetric_eigen(
            kernel,
            a,
            &mut values,
            &mut vectors,
            &mut EigenWork::default(),
        );
        assert!(converged);
        (values, vectors)
    }

    fn check_decomposition(a: &[f64], n: usize) {
        let (values, vectors) = decompose(a, n, Kernel::Auto);
        let norm = a.iter().map(|x| x.abs()).fold(1.0, f64::max);
        for j in 0..n {
            let v = &vectors[j * n..][..n];
            for i in 0..n {
                let av: f64 = (0..n).map(|k| a[k * n + i] * v[k]).sum();
                assert!(
                    (av - values[j] * v[i]).abs() < 1e-12 * norm * n as f64,
                    "A·v = λ·v"
                );
            }
            for k in 0..n {
                let vk = &vectors[k * n..][..n];
                let inner: f64 = v.iter().zip(vk).map(|(x, y)| x * y).sum();
                let want = if j == k { 1.0 } else { 0.0 };
                assert!(
                    (inner - want).abs() < 1e-13 * n as f64,
                    "orthonormal columns"
                );
            }
        }
        let mut ours = values.clone();
        ours.sort_by(f64::total_cmp);
        let reference = DMatrix::from_column_slice(n, n, a).symmetric_eigen();
        let mut theirs: Vec<f64> = reference.eigenvalues.iter().copied().collect();
        theirs.sort_by(f64::total_cmp);
        for (x, y) in ours.iter().zip(&theirs) {
            assert!(
                (x - y).abs() < 1e-12 * norm * n as f64,
                "{x} vs nalgebra's {y}"
            );
        }
    }

    #[test]
    fn matches_nalgebra_and_is_an_eigendecomposition() {
        for n in [1, 2, 3, 4, 7, 10, 17, 30, 64] {
            check_decomposition(&symmetric(n, n as u64, 0.0), n);
            check_decomposition(&symmetric(n, 3, n as f64), n);
        }
    }

    #[test]
    fn handles_identity_diagonal_and_ill_conditioned_matrices() {
        let n = 12;
        let mut identity = vec![0.0; n * n];
        let mut diagonal = vec![0.0; n * n];
        for i in 0..n {
            identity[i * n + i] = 1.0;
            diagonal[i * n + i] = 10f64.powf(6.0 * i as f64 / (n - 1) as f64);
        }
        check_decomposition(&identity, n);
        check_decomposition(&diagonal, n);
        let (values, _) = decompose(&identity, n, Kernel::Auto);
        assert!(values.iter().all(|&v| v == 1.0));
        // Rotate the ellipsoid's axes by a tridiagonal-free orthogonal similarity.
        let (_, basis) = decompose(&symmetric(n, 9, 0.0), n, Kernel::Auto);
        let mut rotated = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                rotated[j * n + i] = (0..n)
                    .map(|k| basis[k * n + i] * diagonal[k * n + k] * basis[k * n + j])
                    .sum();
            }
        }
        for j in 0..n {
            for i in 0..j {
                rotated[i * n + j] = rotated[j * n + i];
            }
        }
        let (mut values, _) = decompose(&rotated, n, Kernel::Auto);
        values.sort_by(f64::total_cmp);
        for (i, &v) in values.iter().enumerate() {
            let want = diagonal[i * n + i];
            assert!(
                (v - want).abs() < 1e-9 * want.max(1.0) * 1e3,
                "{v} vs {want}"
            );
        }
    }

    #[test]
    fn vector_kernels_give_the_portable_bits() {
        for n in [5, 13, 40] {
            let a = symmetric(n, 11, 0.5);
            for kernel in Kernel::supported() {
                assert_eq!(
                    decompose(&a, n, kernel),
                    decompose(&a, n, Kernel::Portable),
                    "{kernel}"
                );
            }
        }
    }

    #[test]
    fn non_finite_input_reports_no_convergence() {
        let n = 4;
        let mut a = symmetric(n, 2, 0.0);
        a[5] = f64::NAN;
        let (mut values, mut vectors) = (vec![0.0; n], vec![0.0; n * n]);
        let converged = symmetric_eigen(
            Kernel::Auto,
            &a,
            &mut values,
            &mut vectors,
            &mut EigenWork::default(),
        );
        assert!(!converged);
    }
}
