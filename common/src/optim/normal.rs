//! Standard normal numbers from a ChaCha8 stream by the ziggurat method (Marsaglia and
//! Tsang, 2000, in Doornik's 2005 form: 128 layers, the layer and the uniform drawn from
//! independent bits). About 99 % of draws cost one 64-bit word and a multiplication; the
//! rest use our own `exp`/`ln`, so every machine draws the same numbers. No state beyond
//! the generator, so a snapshot of the generator is a snapshot of the sampler.

use std::sync::OnceLock;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::detmath::{exp, ln};

const LAYERS: usize = 128;
/// Where the tail begins, and the area of each layer, for 128 layers.
const TAIL_START: f64 = 3.442_619_855_899;
const LAYER_AREA: f64 = 9.912_563_035_262_17e-3;

struct Tables {
    /// Layer i spans [0, x[i]) at heights between f(x[i]) and f(x[i+1]); x[0] is the
    /// bottom layer's width V/f(R), x[1] = R, x[128] = 0.
    x: [f64; LAYERS + 1],
    /// x[i+1]/x[i]: a uniform below it lies inside the layer's rectangle.
    inner: [f64; LAYERS],
}

fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let mut x = [0.0; LAYERS + 1];
        let mut f = exp(-0.5 * TAIL_START * TAIL_START);
        x[0] = LAYER_AREA / f;
        x[1] = TAIL_START;
        for i in 2..LAYERS {
            x[i] = (-2.0 * ln(LAYER_AREA / x[i - 1] + f)).sqrt();
            f = exp(-0.5 * x[i] * x[i]);
        }
        let mut inner = [0.0; LAYERS];
        for i in 0..LAYERS {
            inner[i] = x[i + 1] / x[i];
        }
        Tables { x, inner }
    })
}

/// A uniform number in (0, 1] with 53 random bits.
fn open_uniform(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A draw from the normal tail beyond `TAIL_START` (Marsaglia's exponential method).
fn tail(rng: &mut ChaCha8Rng, negative: bool) -> f64 {
    loop {
        let x = ln(open_uniform(rng)) / TAIL_START;
        let y = ln(open_uniform(rng));
        if -2.0 * y >= x * x {
            return if negative {
                x - TAIL_START
            } else {
                TAIL_START - x
            };
        }
    }
}

fn standard_normal(rng: &mut ChaCha8Rng, t: &Tables) -> f64 {
    loop {
        let bits = rng.next_u64();
        let layer = (bits & (LAYERS as u64 - 1)) as usize;
        // The top 53 bits, as a uniform in [-1, 1).
        // Through i64: the value fits, and the signed conversion is one instruction.
        let u = ((bits >> 11) as i64) as f64 * (1.0 / (1u64 << 52) as f64) - 1.0;
        if u.abs() < t.inner[layer] {
            return u * t.x[layer];
        }
        if layer == 0 {
            return tail(rng, u < 0.0);
        }
        let x = u * t.x[layer];
        let f0 = exp(-0.5 * (t.x[layer] * t.x[layer] - x * x));
        let f1 = exp(-0.5 * (t.x[layer + 1] * t.x[layer + 1] - x * x));
        if f1 + open_uniform(rng) * (f0 - f1) < 1.0 {
            return x;
        }
    }
}

/// Fills `out` with independent N(0, 1) numbers.
pub fn fill_standard_normal(rng: &mut ChaCha8Rng, out: &mut [f64]) {
    let t = tables();
    for z in out {
        *z = standard_normal(rng, t);
    }
}

#[cfg(test)]
// Test statistics and matrices, no fitness: libm is fine here.
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_layers_close_the_ziggurat() {
        // The recursion must land on the top of the curve: the last layer's area equals
        // the others' when x[127]·(1 − f(x[127])) = V.
        let t = tables();
        let top = t.x[LAYERS - 1];
        let area = top * (1.0 - exp(-0.5 * top * top));
        assert!((area - LAYER_AREA).abs() < 1e-9, "top layer area {area}");
        assert!(
            t.x.windows(2).skip(1).all(|w| w[1] < w[0]),
            "widths decrease"
        );
    }

    #[test]
    fn moments_and_tails_are_standard_normal() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut z = vec![0.0; 1_000_000];
        fill_standard_normal(&mut rng, &mut z);
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let skew = z.iter().map(|x| (x - mean).powi(3)).sum::<f64>() / n / var.powf(1.5);
        let kurt = z.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n / (var * var);
        assert!(mean.abs() < 0.005, "mean {mean}");
        assert!((var - 1.0).abs() < 0.005, "variance {var}");
        assert!(skew.abs() < 0.01, "skewness {skew}");
        assert!((kurt - 3.0).abs() < 0.03, "kurtosis {kurt}");
        // Two-sided tail probabilities at 1.96, 3 and beyond the ziggurat's tail start.
        for (cut, want) in [(1.959964, 0.05), (3.0, 0.0026998), (TAIL_START, 5.7613e-4)] {
            let freq = z.iter().filter(|x| x.abs() > cut).count() as f64 / n;
            let sd = (want * (1.0 - want) / n).sqrt();
            assert!(
                (freq - want).abs() < 5.0 * sd,
                "P(|z| > {cut}) = {freq}, want {want}"
            );
        }
        // Each decile of Φ holds a tenth of the draws.
        let deciles = [
            -1.28155, -0.84162, -0.52440, -0.25335, 0.0, 0.25335, 0.52440, 0.84162, 1.28155,
        ];
        let mut counts = [0usize; 10];
        for &x in &z {
            counts[deciles.iter().filter(|&&d| x > d).count()] += 1;
        }
        for (i, &c) in counts.iter().enumerate() {
            let freq = c as f64 / n;
            assert!((freq - 0.1).abs() < 0.0015, "decile {i}: {freq}");
        }
    }

    #[test]
    fn same_seed_same_numbers_on_every_machine() {
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut z = [0.0; 9];
            fill_standard_normal(&mut rng, &mut z);
            z
        };
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
        // A fingerprint of a long stream, pinned: any change to the sampler, its tables
        // or their exp/ln shows here (and would change every optimisation run). It moved
        // once, when detmath's exp and ln became faithfully rounded (their last bit moved).
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut z = vec![0.0; 100_000];
        fill_standard_normal(&mut rng, &mut z);
        let fingerprint = z.iter().fold(0xcbf29ce484222325u64, |h, x| {
            (h ^ x.to_bits()).wrapping_mul(0x100000001b3)
        });
        assert_eq!(
            fingerprint, 0xae78_dd30_c6e8_385a,
            "sampler fingerprint {fingerprint:016x}"
        );
    }
}
