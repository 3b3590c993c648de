//! A ChaCha8 generator's exact position, as data: seed, stream and word position say
//! everything about it, so a resumed optimiser draws the very numbers it would have drawn.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::OptimError;

/// A ChaCha8 generator's exact position: its seed, stream and word position.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 32-byte key, as 64 hexadecimal digits.
    pub seed: String,
    /// The generator's stream number.
    pub stream: u64,
    /// Position in 32-bit words, as a decimal string (it is a u128, beyond JSON numbers).
    pub word_pos: String,
}

impl RngState {
    /// The position of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// A generator at this position; refuses a malformed seed or word position.
    pub fn restore(&self) -> Result<ChaCha8Rng, OptimError> {
        let corrupt = |what: &str| OptimError::CorruptSnapshot(format!("rng {what}"));
        if self.seed.len() != 64 || !self.seed.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(corrupt("seed is not 64 hexadecimal digits"));
        }
        let mut seed = [0u8; 32];
        for (k, byte) in seed.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&self.seed[2 * k..2 * k + 2], 16)
                .map_err(|_| corrupt("seed is not hexadecimal"))?;
        }
        let word_pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| corrupt("word_pos is not a decimal integer"))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(word_pos);
        Ok(rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn restored_generator_continues_the_sequence() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        rng.set_stream(7);
        for _ in 0..13 {
            rng.next_u32();
        }
        let state = RngState::of(&rng);
        let json = serde_json::to_string(&state).unwrap();
        let mut resumed = serde_json::from_str::<RngState>(&json)
            .unwrap()
            .restore()
            .unwrap();
        for _ in 0..100 {
            assert_eq!(rng.next_u64(), resumed.next_u64());
        }
    }

    #[test]
    fn corrupt_states_are_refused() {
        let good = RngState::of(&ChaCha8Rng::seed_from_u64(1));
        let short = RngState {
            seed: "abc".into(),
            ..good.clone()
        };
        assert!(short.restore().is_err());
        let bad_pos = RngState {
            word_pos: "-1".into(),
            ..good
        };
        assert!(
            bad_pos
                .restore()
                .unwrap_err()
                .to_string()
                .contains("word_pos")
        );
    }
}
