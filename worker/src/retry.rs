//! How a worker waits for a master that is away: which errors mean "away for now", and
//! the spread-out, growing waits between tries.

use std::time::Duration;

/// Waits between retries while the master is away: doubling from 100 ms to 10 s, each
/// wait spread by ±25 % (from a stream seeded by the worker's name, not the clock) so
/// that workers which lost the same master do not come back in lock-step.
pub(crate) struct Backoff {
    delay: Duration,
    jitter: u64,
}

impl Backoff {
    const FIRST: Duration = Duration::from_millis(100);
    const CAP: Duration = Duration::from_secs(10);

    pub(crate) fn new(name: &str) -> Self {
        let seed = eant_common::task::Fingerprint::default().str(name).value();
        Backoff {
            delay: Self::FIRST,
            jitter: seed | 1,
        }
    }

    pub(crate) fn reset(&mut self) {
        self.delay = Self::FIRST;
    }

    /// The next wait, and the one after it doubled.
    pub(crate) fn next(&mut self) -> Duration {
        self.jitter ^= self.jitter << 13;
        self.jitter ^= self.jitter >> 7;
        self.jitter ^= self.jitter << 17;
        let spread = 0.75 + 0.5 * (self.jitter >> 11) as f64 / (1u64 << 53) as f64;
        let wait = self.delay.mul_f64(spread);
        self.delay = (self.delay * 2).min(Self::CAP);
        wait
    }
}

/// Errors that say the master (or the path to it) is away for now, not that it refuses.
pub(crate) fn is_transient(status: &tonic::Status) -> bool {
    matches!(
        status.code(),
        tonic::Code::Unavailable
            | tonic::Code::Unknown
            | tonic::Code::Cancelled
            | tonic::Code::DeadlineExceeded
            | tonic::Code::Internal
            | tonic::Code::ResourceExhausted
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_double_to_the_cap_spread_by_a_quarter_and_differ_between_workers() {
        let mut a = Backoff::new("a");
        let waits: Vec<Duration> = (0..10).map(|_| a.next()).collect();
        let nominal = [100, 200, 400, 800, 1600, 3200, 6400, 10_000, 10_000, 10_000];
        for (wait, ms) in waits.iter().zip(nominal) {
            let ms = Duration::from_millis(ms);
            assert!(
                *wait >= ms.mul_f64(0.75) && *wait <= ms.mul_f64(1.25),
                "{wait:?} vs {ms:?}"
            );
        }
        a.reset();
        assert!(a.next() <= Duration::from_millis(125));
        let b: Vec<Duration> = {
            let mut b = Backoff::new("b");
            (0..10).map(|_| b.next()).collect()
        };
        assert_ne!(waits, b, "two workers back off in step");
        let again: Vec<Duration> = {
            let mut a = Backoff::new("a");
            (0..10).map(|_| a.next()).collect()
        };
        assert_eq!(
            waits, again,
            "the spread depends on the name, not the clock"
        );
        assert!(is_transient(&tonic::Status::unavailable("down")));
        assert!(!is_transient(&tonic::Status::failed_precondition(
            "other task"
        )));
        assert!(!is_transient(&tonic::Status::unauthenticated("token")));
    }
}
