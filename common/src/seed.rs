//! Every random stream of a run, derived from the run seed, a purpose and the ids of what
//! it is for (docs/engine.md, section 5). SplitMix64 mixes them into a 256-bit ChaCha8 key, so a
//! stream depends on nothing else: not the clock, not the thread, not the worker, not the
//! order in which jobs ran. Nothing else in the project creates a generator.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a stream is for, with the ids that make it unique.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// The structural mutations that make generation `generation`'s children.
    Explore {
        /// The generation whose children the mutations make.
        generation: u32,
    },
    /// Optimisation run `run` of individual `individual`, made in `generation`.
    Exploit {
        /// The generation in which the individual was made.
        generation: u32,
        /// The id of the individual whose weights are optimised.
        individual: u64,
        /// Which of the individual's optimisation runs.
        run: u32,
    },
}

impl Purpose {
    /// A fixed tag per purpose (so streams of different purposes never share a key) and
    /// the ids in a fixed order.
    fn words(self) -> [u64; 4] {
        match self {
            Purpose::Explore { generation } => [0x6578_706c_6f72_6500, generation.into(), 0, 0],
            Purpose::Exploit {
                generation,
                individual,
                run,
            } => [
                0x6578_706c_6f69_7400,
                generation.into(),
                individual,
                run.into(),
            ],
        }
    }
}

/// One step of SplitMix64 (Steele, Lea and Flood, 2014): a bijective, well-mixing map.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The 256-bit key of the stream for `purpose` in the run seeded with `run_seed`.
pub fn key(run_seed: u64, purpose: Purpose) -> [u8; 32] {
    let mut state = run_seed;
    for word in purpose.words() {
        state = splitmix64(&mut state) ^ word;
    }
    let mut key = [0u8; 32];
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    key
}

/// The generator for `purpose` in the run seeded with `run_seed`.
pub fn stream(run_seed: u64, purpose: Purpose) -> ChaCha8Rng {
    ChaCha8Rng::from_seed(key(run_seed, purpose))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    fn first(run_seed: u64, purpose: Purpose) -> u64 {
        stream(run_seed, purpose).next_u64()
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let exploit = |generation, individual, run| Purpose::Exploit {
            generation,
            individual,
            run,
        };
        let base = first(7, exploit(2, 5, 1));
        assert_eq!(base, first(7, exploit(2, 5, 1)));
        let others = [
            first(8, exploit(2, 5, 1)),
            first(7, exploit(3, 5, 1)),
            first(7, exploit(2, 6, 1)),
            first(7, exploit(2, 5, 2)),
            first(7, Purpose::Explore { generation: 2 }),
            // Swapped ids must not collide.
            first(7, exploit(5, 2, 1)),
        ];
        for other in others {
            assert_ne!(base, other);
        }
        let mut all: Vec<u64> = (0..20)
            .flat_map(|g| (0..20).map(move |i| first(1, exploit(g, i, 0))))
            .collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 400);
    }

    #[test]
    fn keys_are_pinned() {
        // The derivation is part of the reproducibility contract: a change here changes
        // every run's results, so it must be deliberate.
        let key = key(1, Purpose::Explore { generation: 0 });
        assert_eq!(
            u64::from_le_bytes(key[..8].try_into().unwrap()),
            0x621a_4b85_8768_7130
        );
    }
}
