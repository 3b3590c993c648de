//! Episodes (spec section 8): read the inputs, activate the controller once, apply one
//! control step, test for failure. The fitness of DPV and SP is the steps balanced; DPNV's
//! is Gruau's damping fitness; DPNV's success test is the long test and the 625
//! generalisation starts.

use super::physics::{Physics, STANDARD_START, State};
use crate::task::SuccessTest;

/// A controller's view of the cart: which state components it reads, and whether the
/// constant 0.5 bias input follows them (spec section 7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observe {
    /// x/4.8, ẋ/2, θ₁/0.52, θ̇₁/2, θ₂/0.52, θ̇₂/2.
    Dpv,
    /// x/4.8, θ₁/0.52, θ₂/0.52.
    Dpnv,
    /// x/4.8, ẋ/2, θ/0.52, θ̇/2.
    SinglePole,
}

/// The NEAT code's constant bias input.
pub const BIAS_INPUT: f64 = 0.5;

impl Observe {
    /// Inputs without the bias.
    pub fn width(self) -> usize {
        match self {
            Observe::Dpv => 6,
            Observe::Dpnv => 3,
            Observe::SinglePole => 4,
        }
    }

    /// Writes the inputs for `s` into `out` (its length says whether the bias follows).
    /// Divisions, not reciprocals, as the spec's fixtures have them.
    #[inline]
    pub fn write(self, s: &State, out: &mut [f64]) {
        match self {
            Observe::Dpv => {
                out[0] = s[0] / 4.8;
                out[1] = s[1] / 2.0;
                out[2] = s[2] / 0.52;
                out[3] = s[3] / 2.0;
                out[4] = s[4] / 0.52;
                out[5] = s[5] / 2.0;
            }
            Observe::Dpnv => {
                out[0] = s[0] / 4.8;
                out[1] = s[2] / 0.52;
                out[2] = s[4] / 0.52;
            }
            Observe::SinglePole => {
                out[0] = s[0] / 4.8;
                out[1] = s[1] / 2.0;
                out[2] = s[2] / 0.52;
                out[3] = s[3] / 2.0;
            }
        }
        if let Some(bias) = out.get_mut(self.width()) {
            *bias = BIAS_INPUT;
        }
    }
}

/// A policy with memory: `reset` before every episode, then one `act` per step.
pub trait Controller {
    fn reset(&mut self);
    /// The network's output y for these inputs; the task maps it to o = (y + 1)/2.
    fn act(&mut self, inputs: &[f64]) -> f64;
}

/// y = tanh(w · inputs), summed from 0.0 in input order: the spec's reference
/// controller (`LinearTanh` in its fixtures), a network written out by hand.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearTanh(pub Vec<f64>);

impl Controller for LinearTanh {
    fn reset(&mut self) {}

    fn act(&mut self, inputs: &[f64]) -> f64 {
        let net = self
            .0
            .iter()
            .zip(inputs)
            .fold(0.0, |acc, (w, x)| acc + w * x);
        crate::detmath::tanh(net)
    }
}

/// What one episode did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Control steps after which the state was still inside the bounds.
    pub balanced: u64,
    /// Gruau's J: the jiggle |x| + |ẋ| + |θ₁| + |θ̇₁| summed over the last 100 balanced
    /// steps, oldest first (only when asked for).
    pub jiggle: f64,
}

/// The jiggle window of Gruau's fitness.
pub const JIGGLE_WINDOW: usize = 100;

/// Runs one episode of at most `max_steps` from `start`, after resetting `controller`.
pub fn run_episode(
    physics: &Physics,
    observe: Observe,
    inputs: &mut [f64],
    controller: &mut dyn Controller,
    start: &State,
    max_steps: u64,
    track_jiggle: bool,
) -> Episode {
    controller.reset();
    let mut state = *start;
    let mut window = [0.0; JIGGLE_WINDOW];
    let mut balanced = 0u64;
    while balanced < max_steps {
        observe.write(&state, inputs);
        let y = controller.act(inputs);
        physics.control_step((y + 1.0) / 2.0, &mut state);
        if physics.failed(&state) {
            break;
        }
        if track_jiggle {
            window[(balanced % JIGGLE_WINDOW as u64) as usize] =
                ((state[0].abs() + state[1].abs()) + state[2].abs()) + state[3].abs();
        }
        balanced += 1;
    }
    let mut jiggle = 0.0;
    if track_jiggle && balanced >= JIGGLE_WINDOW as u64 {
        // Oldest first: the slot after the newest.
        let newest = ((balanced - 1) % JIGGLE_WINDOW as u64) as usize;
        for k in 1..=JIGGLE_WINDOW {
            jiggle += window[(newest + k) % JIGGLE_WINDOW];
        }
    }
    Episode { balanced, jiggle }
}

/// Gruau's fitness (spec section 8.3): 0.1·B/1000, plus 0.9·0.75/J once B > 100.
pub fn gruau_fitness(episode: &Episode) -> f64 {
    let b = episode.balanced as f64;
    if episode.balanced > JIGGLE_WINDOW as u64 {
        (0.1 * (b / 1000.0)) + (0.9 * (0.75 / episode.jiggle))
    } else {
        0.1 * (b / 1000.0)
    }
}

/// Steps of the DPV episode and of DPNV's long test.
pub const LONG_STEPS: u64 = 100_000;
/// Steps of a Gruau episode and of each generalisation start.
pub const GRUAU_STEPS: u64 = 1_000;
/// A generalisation start succeeds at this many balanced steps: the NEAT code's ≥ 999,
/// which also passes a failure on the last step.
pub const GENERALIZATION_PASS: u64 = 999;
/// Successes of 625 a champion needs to win.
pub const GENERALIZATION_WIN: u32 = 200;

/// The 625 generalisation starts (spec section 8.4), x outermost and θ̇₁ innermost.
pub fn generalization_starts() -> Vec<State> {
    const K: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];
    let mut starts = Vec::with_capacity(625);
    for kx in K {
        for kv in K {
            for kt in K {
                for kw in K {
                    starts.push([
                        kx * 4.32 - 2.16,
                        kv * 2.70 - 1.35,
                        kt * 0.12566304 - 0.06283152,
                        kw * 0.30019504 - 0.15009752,
                        0.0,
                        0.0,
                    ]);
                }
            }
        }
    }
    starts
}

/// The long test, then, if it passes, the generalisation test.
pub fn success_test(
    physics: &Physics,
    observe: Observe,
    inputs: &mut [f64],
    controller: &mut dyn Controller,
    starts: &[State],
) -> SuccessTest {
    let long = run_episode(
        physics,
        observe,
        inputs,
        controller,
        &STANDARD_START,
        LONG_STEPS,
        false,
    );
    if long.balanced < LONG_STEPS {
        return SuccessTest {
            long_test_steps: long.balanced,
            generalization: None,
            passed: false,
        };
    }
    let score = starts
        .iter()
        .filter(|start| {
            run_episode(
                physics,
                observe,
                inputs,
                controller,
                start,
                GRUAU_STEPS,
                false,
            )
            .balanced
                >= GENERALIZATION_PASS
        })
        .count() as u32;
    SuccessTest {
        long_test_steps: long.balanced,
        generalization: Some(score),
        passed: score >= GENERALIZATION_WIN,
    }
}
