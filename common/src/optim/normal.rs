//! Standard normal numbers from a ChaCha8 stream by Marsaglia's polar method: no state
//! beyond the generator (pairs are never cached across calls), so a snapshot of the
//! generator is a snapshot of the sampler.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A uniform number in [-1, 1) with 53 random bits.
fn symmetric_uniform(rng: &mut ChaCha8Rng) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 52) as f64;
    (rng.next_u64() >> 11) as f64 * SCALE - 1.0
}

/// Fills `out` with independent N(0, 1) numbers; an odd tail discards its pair's twin.
pub fn fill_standard_normal(rng: &mut ChaCha8Rng, out: &mut [f64]) {
    let mut pairs = out.chunks_mut(2);
    for pair in &mut pairs {
        let (u, v, s) = loop {
            let u = symmetric_uniform(rng);
            let v = symmetric_uniform(rng);
            let s = u * u + v * v;
            if s < 1.0 && s > 0.0 {
                break (u, v, s);
            }
        };
        let factor = (-2.0 * s.ln() / s).sqrt();
        pair[0] = u * factor;
        if let Some(second) = pair.get_mut(1) {
            *second = v * factor;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn moments_are_standard_normal() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut z = vec![0.0; 200_001];
        fill_standard_normal(&mut rng, &mut z);
        let n = z.len() as f64;
        let mean = z.iter().sum::<f64>() / n;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let kurt = z.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n / (var * var);
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.05, "kurtosis {kurt}");
        let tail = z.iter().filter(|x| x.abs() > 1.959964).count() as f64 / n;
        assert!((tail - 0.05).abs() < 0.002, "two-sided 5 % tail {tail}");
    }

    #[test]
    fn same_seed_same_numbers() {
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut z = [0.0; 9];
            fill_standard_normal(&mut rng, &mut z);
            z
        };
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
    }
}
