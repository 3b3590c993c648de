//! Episodes (docs/pole.md, section 8): read the inputs, activate the controller once, apply one
//! control step, test for failure. The fitness of DPV and SP is the steps balanced; DPNV's
//! is Gruau's damping fitness; DPNV's success test is the long test and the 625
//! generalisation starts.

use super::physics::{Physics, STANDARD_START, State};
use eant_common::task::SuccessTest;

/// A controller's view of the cart: which state components it reads, and whether the
/// constant 0.5 bias input follows them (docs/pole.md, section 7).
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
        self.sources().len()
    }

    /// Input k is `s[i] / d` for the k-th `(i, d)`. Divisions, not reciprocals, as the
    /// spec's fixtures have them.
    pub fn sources(self) -> &'static [(usize, f64)] {
        match self {
            Observe::Dpv => &[(0, 4.8), (1, 2.0), (2, 0.52), (3, 2.0), (4, 0.52), (5, 2.0)],
            Observe::Dpnv => &[(0, 4.8), (2, 0.52), (4, 0.52)],
            Observe::SinglePole => &[(0, 4.8), (1, 2.0), (2, 0.52), (3, 2.0)],
        }
    }

    /// Writes the inputs for `s` into `out` (its length says whether the bias follows).
    #[inline]
    pub fn write(self, s: &State, out: &mut [f64]) {
        for (x, &(i, d)) in out.iter_mut().zip(self.sources()) {
            *x = s[i] / d;
        }
        if let Some(bias) = out.get_mut(self.width()) {
            *bias = BIAS_INPUT;
        }
    }
}

/// A policy with memory: `reset` before every episode, then one `act` per step.
pub trait Controller {
    /// Called before every episode: forgets any state (a recurrent network's) from the last.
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
        eant_common::detmath::tanh(net)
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
    let mut progress = Progress {
        state: *start,
        balanced: 0,
        window: [0.0; JIGGLE_WINDOW],
    };
    continue_episode(
        physics,
        observe,
        inputs,
        controller,
        &mut progress,
        max_steps,
        track_jiggle,
    )
}

/// Where an episode stands between steps.
pub(super) struct Progress {
    pub state: State,
    pub balanced: u64,
    pub window: [f64; JIGGLE_WINDOW],
}

/// Runs an episode on from `progress` (with `controller` in the matching state) to its end.
pub(super) fn continue_episode(
    physics: &Physics,
    observe: Observe,
    inputs: &mut [f64],
    controller: &mut dyn Controller,
    progress: &mut Progress,
    max_steps: u64,
    track_jiggle: bool,
) -> Episode {
    let Progress {
        state,
        balanced,
        window,
    } = progress;
    while *balanced < max_steps {
        observe.write(state, inputs);
        let y = controller.act(inputs);
        physics.control_step((y + 1.0) / 2.0, state);
        if physics.failed(state) {
            break;
        }
        if track_jiggle {
            window[(*balanced % JIGGLE_WINDOW as u64) as usize] = jiggle_of(state);
        }
        *balanced += 1;
    }
    let jiggle = if track_jiggle {
        window_sum(window, *balanced)
    } else {
        0.0
    };
    Episode {
        balanced: *balanced,
        jiggle,
    }
}

/// Gruau's jiggle of one step's state: |x| + |ẋ| + |θ₁| + |θ̇₁|, in that order.
#[inline(always)]
pub(super) fn jiggle_of(s: &State) -> f64 {
    ((s[0].abs() + s[1].abs()) + s[2].abs()) + s[3].abs()
}

/// The jiggle window's sum after `balanced` steps, oldest first (0 below a full window).
pub(super) fn window_sum(window: &[f64; JIGGLE_WINDOW], balanced: u64) -> f64 {
    let mut jiggle = 0.0;
    if balanced >= JIGGLE_WINDOW as u64 {
        // Oldest first: the slot after the newest.
        let newest = ((balanced - 1) % JIGGLE_WINDOW as u64) as usize;
        for k in 1..=JIGGLE_WINDOW {
            jiggle += window[(newest + k) % JIGGLE_WINDOW];
        }
    }
    jiggle
}

/// Gruau's fitness (docs/pole.md, section 8.3): 0.1·B/1000, plus 0.9·0.75/J once B > 100.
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

/// The 625 generalisation starts (docs/pole.md, section 8.4), x outermost and θ̇₁ innermost.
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

/// The long test from the standard start and from the first `nudges` nudged starts,
/// then, if they pass, the generalisation test on `starts` (DPNV), or none (DPV with
/// `robust_success`).
pub fn success_test(
    physics: &Physics,
    observe: Observe,
    inputs: &mut [f64],
    controller: &mut dyn Controller,
    nudges: usize,
    starts: Option<&[State]>,
) -> SuccessTest {
    let one_by_one = starts.map(|starts| {
        move |controller: &mut dyn Controller, inputs: &mut [f64]| {
            let episodes = starts.iter().map(|start| {
                run_episode(
                    physics,
                    observe,
                    inputs,
                    controller,
                    start,
                    GRUAU_STEPS,
                    false,
                )
            });
            Ok::<_, std::convert::Infallible>(episodes.collect())
        }
    });
    match success_test_with(physics, observe, inputs, controller, nudges, one_by_one) {
        Ok(test) => test,
        Err(never) => match never {},
    }
}

/// The long test (from the standard start, then from the first `nudges` nudged starts),
/// then, if it passes, the generalisation episodes that `generalization` runs (one by one
/// or side by side), scored against the pass and win thresholds; without
/// `generalization`, the long test alone decides.
pub(super) fn success_test_with<E, G>(
    physics: &Physics,
    observe: Observe,
    inputs: &mut [f64],
    controller: &mut dyn Controller,
    nudges: usize,
    generalization: Option<G>,
) -> Result<SuccessTest, E>
where
    G: FnOnce(&mut dyn Controller, &mut [f64]) -> Result<Vec<Episode>, E>,
{
    let long = run_episode(
        physics,
        observe,
        inputs,
        controller,
        &STANDARD_START,
        LONG_STEPS,
        false,
    );
    // An episode simulates its balanced steps and the failing one, if any.
    let simulated = |e: &Episode, max: u64| (e.balanced + 1).min(max);
    let mut steps = simulated(&long, LONG_STEPS);
    let failed = |steps| SuccessTest {
        long_test_steps: long.balanced,
        generalization: None,
        passed: false,
        steps,
    };
    if long.balanced < LONG_STEPS {
        return Ok(failed(steps));
    }
    for k in 0..nudges {
        let start = super::robust::nudged_start(k);
        let nudged = run_episode(
            physics, observe, inputs, controller, &start, LONG_STEPS, false,
        );
        steps += simulated(&nudged, LONG_STEPS);
        if nudged.balanced < LONG_STEPS {
            return Ok(failed(steps));
        }
    }
    let Some(generalization) = generalization else {
        return Ok(SuccessTest {
            long_test_steps: long.balanced,
            generalization: None,
            passed: true,
            steps,
        });
    };
    let episodes = generalization(controller, inputs)?;
    let score = episodes
        .iter()
        .filter(|e| e.balanced >= GENERALIZATION_PASS)
        .count() as u32;
    let generalization_steps: u64 = episodes.iter().map(|e| simulated(e, GRUAU_STEPS)).sum();
    Ok(SuccessTest {
        long_test_steps: long.balanced,
        generalization: Some(score),
        passed: score >= GENERALIZATION_WIN,
        steps: steps + generalization_steps,
    })
}
