//! The O(n²) loops of a CMA-ES iteration, written as sums of scaled columns (axpy form)
//! so that they vectorise across rows without reordering any sum: the AVX2 and portable
//! copies give the same bits, and so does every machine of a cluster.

use crate::simd::kernel_fn;

#[inline(always)]
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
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

/// Rows per register block: two AVX2 or one AVX-512 register per accumulator row.
const ROWS: usize = 16;
/// Candidates (or covariance columns) per register block: each loaded row block serves
/// this many accumulators.
const WIDE: usize = 4;

/// `acc[k][r] += scale[k][j]·col_j[row0 + r]` for j = 0..len in order, where `col_j` is
/// column j of the column-major `m` (leading dimension `ld`) and `scale[k]` is
/// `scales[(first + k)·ld_s..]`: the additions one axpy per column would make, in order.
#[inline(always)]
// Plain slices and offsets keep the loop transparent to the vectoriser.
#[allow(clippy::too_many_arguments)]
fn block_product<const R: usize, const K: usize>(
    mut acc: [[f64; R]; K],
    m: &[f64],
    ld: usize,
    len: usize,
    row0: usize,
    scales: &[f64],
    ld_s: usize,
    first: usize,
) -> [[f64; R]; K] {
    let scale: [&[f64]; K] = std::array::from_fn(|k| &scales[(first + k) * ld_s..][..len]);
    for j in 0..len {
        let column: &[f64; R] = m[j * ld + row0..][..R].try_into().expect("R rows");
        for (acc_k, scale_k) in acc.iter_mut().zip(&scale) {
            let a = scale_k[j];
            for (acc_kr, &mr) in acc_k.iter_mut().zip(column) {
                *acc_kr += a * mr;
            }
        }
    }
    acc
}

/// `y_k[rows] = B[rows, ·]·dz_k` for candidates `first..first+K`, all rows in blocks.
#[inline(always)]
fn sample_candidates<const K: usize>(b: &[f64], n: usize, dz: &[f64], first: usize, y: &mut [f64]) {
    let mut row0 = 0;
    macro_rules! rows {
        ($r:expr) => {
            while n - row0 >= $r {
                let acc = block_product::<$r, K>([[0.0; $r]; K], b, n, n, row0, dz, n, first);
                for (k, acc_k) in acc.iter().enumerate() {
                    y[(first + k) * n + row0..][..$r].copy_from_slice(acc_k);
                }
                row0 += $r;
            }
        };
    }
    rows!(ROWS);
    rows!(8);
    rows!(4);
    rows!(1);
}

kernel_fn! {
    /// For every candidate k: `y_k = B·(d ∘ z_k)` and `x_k = mean + σ·y_k`; `z`, `y` and
    /// `x` hold the candidates' vectors one after another. Register-blocked: each load of
    /// a block of B serves four candidates, and each y element's sum runs over the columns
    /// in order, exactly as one axpy per column would add it.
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
        let lambda = z.len() / n;
        // x holds d ∘ z_k until the candidates are written.
        for (xk, zk) in x.chunks_exact_mut(n).zip(z.chunks_exact(n)) {
            for ((xi, &zi), &di) in xk.iter_mut().zip(zk).zip(d) {
                *xi = di * zi;
            }
        }
        let mut first = 0;
        while first + WIDE <= lambda {
            sample_candidates::<WIDE>(b, n, x, first, y);
            first += WIDE;
        }
        while first < lambda {
            sample_candidates::<1>(b, n, x, first, y);
            first += 1;
        }
        for (xk, yk) in x.chunks_exact_mut(n).zip(y.chunks_exact(n)) {
            for ((xi, &mi), &yi) in xk.iter_mut().zip(mean).zip(yk) {
                *xi = mi + sigma * yi;
            }
        }
    }
}

/// The terms of a covariance update, gathered: `ys[k·n + i]` = y_{order_k}[i] and
/// `scales[j·t + k]` = coefs_k·y_{order_k}[j].
struct Terms<'a> {
    n: usize,
    t: usize,
    decay: f64,
    c_1: f64,
    p_c: &'a [f64],
    ys: &'a [f64],
    scales: &'a [f64],
}

impl Terms<'_> {
    /// One element's update, in the kernel's order.
    #[inline(always)]
    fn element(&self, c: f64, i: usize, j: usize) -> f64 {
        let mut acc = c * self.decay + (self.c_1 * self.p_c[j]) * self.p_c[i];
        for (k, &a) in self.scales[j * self.t..][..self.t].iter().enumerate() {
            acc += a * self.ys[k * self.n + i];
        }
        acc
    }

    /// Rows row0..row0+R of columns j0..j0+W; only the upper-triangle part is stored
    /// (a block that crosses the diagonal is computed whole).
    #[inline(always)]
    fn block<const R: usize, const W: usize>(&self, c: &mut [f64], j0: usize, row0: usize) {
        let n = self.n;
        let mut start = [[0.0; R]; W];
        for (w, start_w) in start.iter_mut().enumerate() {
            let j = j0 + w;
            let a_pc = self.c_1 * self.p_c[j];
            for (r, start_wr) in start_w.iter_mut().enumerate() {
                *start_wr = c[j * n + row0 + r] * self.decay + a_pc * self.p_c[row0 + r];
            }
        }
        // The terms play the columns here: ys_k's rows scaled by coefs_k·ys_k[j].
        let acc = block_product::<R, W>(start, self.ys, n, self.t, row0, self.scales, self.t, j0);
        for (w, acc_w) in acc.iter().enumerate() {
            let j = j0 + w;
            let upper = (j + 1).saturating_sub(row0).min(R);
            c[j * n + row0..][..upper].copy_from_slice(&acc_w[..upper]);
        }
    }

    /// Columns j0..j0+W, rows 0..=j of each, in the largest row blocks that fit.
    #[inline(always)]
    fn columns<const W: usize>(&self, c: &mut [f64], j0: usize) {
        let n = self.n;
        let last = j0 + W - 1;
        let mut row0 = 0;
        macro_rules! rows {
            ($r:expr) => {
                while row0 <= last && n - row0 >= $r {
                    self.block::<$r, W>(c, j0, row0);
                    row0 += $r;
                }
            };
        }
        rows!(ROWS);
        rows!(8);
        rows!(4);
        for j in j0..=last {
            for i in row0..=j {
                c[j * n + i] = self.element(c[j * n + i], i, j);
            }
        }
    }
}

kernel_fn! {
    /// The covariance update on the upper triangle of the n×n column-major `c`:
    /// `C ← decay·C + c_1·p_c·p_cᵀ + Σ_k coefs_k·y_{order_k}·y_{order_k}ᵀ`, terms added in
    /// that order. The lower triangle is left alone and mirrored before decomposition.
    /// Register-blocked over four columns and eight rows, each element's additions in the
    /// order above; `work` holds the per-column scales coefs_k·y_{order_k}[j].
    pub fn update_covariance(
        c: &mut [f64],
        decay: f64,
        c_1: f64,
        p_c: &[f64],
        y: &[f64],
        order: &[usize],
        coefs: &[f64],
        work: &mut Vec<f64>,
    ) {
        let n = p_c.len();
        let t = order.len();
        // Gathered terms: ys[k·n + i] = y_{order_k}[i], scales[j·t + k] = coefs_k·ys_k[j].
        work.clear();
        work.resize(t * n + n * t, 0.0);
        let (ys, scales) = work.split_at_mut(t * n);
        for (k, &src) in order.iter().enumerate() {
            ys[k * n..][..n].copy_from_slice(&y[src * n..][..n]);
        }
        for j in 0..n {
            for k in 0..t {
                scales[j * t + k] = coefs[k] * ys[k * n + j];
            }
        }
        let terms = Terms { n, t, decay, c_1, p_c, ys, scales };
        let mut j0 = 0;
        while j0 + WIDE <= n {
            terms.columns::<WIDE>(c, j0);
            j0 += WIDE;
        }
        for j in j0..n {
            terms.columns::<1>(c, j);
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
        // Sizes that exercise every register block and every remainder path.
        for (n, lambda) in [(7, 5), (21, 9), (34, 14)] {
            check_kernels(n, lambda);
        }
    }

    fn check_kernels(n: usize, lambda: usize) {
        let b = pseudo(n * n, 1);
        let v = pseudo(n, 2);
        let mut out = vec![0.0; n];
        mat_vec(Kernel::Auto, &b, &v, &mut out);
        for i in 0..n {
            let want: f64 = (0..n).map(|j| b[j * n + i] * v[j]).sum();
            assert!((out[i] - want).abs() < 1e-12);
        }

        let (d, mean, z) = (pseudo(n, 3), pseudo(n, 4), pseudo(n * lambda, 5));
        let order = [4, 0, 2, 3, 1];
        let coefs = [0.3, 0.2, 0.15, -0.1, -0.05];
        let run = |kernel| {
            let (mut y, mut x) = (vec![0.0; n * lambda], vec![0.0; n * lambda]);
            sample(kernel, &b, &d, &mean, 0.5, &z, &mut y, &mut x);
            let mut c = pseudo(n * n, 6);
            update_covariance(
                kernel,
                &mut c,
                0.9,
                0.05,
                &v,
                &y,
                &order,
                &coefs,
                &mut Vec::new(),
            );
            (y, x, c)
        };
        let (y, x, c) = run(Kernel::Portable);
        for kernel in Kernel::supported() {
            assert_eq!((y.clone(), x.clone(), c.clone()), run(kernel), "{kernel}");
        }
        // Every sum runs in the documented order, so the plain loops give the same bits.
        for k in 0..lambda {
            for i in 0..n {
                let want = (0..n).fold(0.0, |acc, j| acc + (d[j] * z[k * n + j]) * b[j * n + i]);
                assert_eq!(y[k * n + i], want, "y[{k}][{i}]");
                assert_eq!(x[k * n + i], mean[i] + 0.5 * want);
            }
        }
        let c0 = pseudo(n * n, 6);
        for j in 0..n {
            for i in 0..n {
                if i > j {
                    assert_eq!(
                        c[j * n + i],
                        c0[j * n + i],
                        "the lower triangle is untouched"
                    );
                    continue;
                }
                let start = c0[j * n + i] * 0.9 + (0.05 * v[j]) * v[i];
                let want = order.iter().zip(&coefs).fold(start, |acc, (&t, &coef)| {
                    acc + (coef * y[t * n + j]) * y[t * n + i]
                });
                assert_eq!(c[j * n + i], want, "C[{i}][{j}]");
            }
        }
    }
}
