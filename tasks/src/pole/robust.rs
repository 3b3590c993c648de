//! How robust a pole solution is: its 100,000-step balance repeated under perturbations no
//! real pole would notice. A controller that balances only to the last bit (a rounding
//! topples it) passes the spec's protocol but would not hold a real pole.
//!
//! Two perturbations, each deterministic:
//! * **nudged starts**: the standard start with one state component moved by 1e-9 of its
//!   scale (the track's and the poles' failure bounds for x, θ₁ and θ₂; the observation's
//!   divisor, 2, for each velocity), up and then down, component by component: 12 starts;
//! * **float32 inputs**: every input the network reads rounded to single precision.

use super::episode::{Controller, LONG_STEPS, Observe, run_episode};
use super::physics::{POLE_FAILURE_ANGLE, STANDARD_START, State, TRACK_LIMIT};
use super::{PoleKind, PoleTask};
use eant_common::task::Task;

/// A nudge's size, as a fraction of the component's scale.
pub const NUDGE: f64 = 1e-9;
/// The nudged starts: each of the six components up, then down.
pub const NUDGED_STARTS: usize = 12;
/// Each state component's scale: x, ẋ, θ₁, θ̇₁, θ₂, θ̇₂.
const SCALES: [f64; 6] = [
    TRACK_LIMIT,
    2.0,
    POLE_FAILURE_ANGLE,
    2.0,
    POLE_FAILURE_ANGLE,
    2.0,
];

/// The `k`-th nudged start (`k` < [`NUDGED_STARTS`]): component k/2 moved up (k even) or
/// down (k odd) by [`NUDGE`] of its scale.
pub fn nudged_start(k: usize) -> State {
    let component = (k / 2) % SCALES.len();
    let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
    let mut start = STANDARD_START;
    start[component] += sign * NUDGE * SCALES[component];
    start
}

/// A controller that reads its inputs rounded to single precision.
struct Float32Inputs<'c> {
    inner: &'c mut dyn Controller,
    rounded: Vec<f64>,
}

impl Controller for Float32Inputs<'_> {
    fn reset(&mut self) {
        self.inner.reset();
    }

    fn act(&mut self, inputs: &[f64]) -> f64 {
        self.rounded.clear();
        self.rounded
            .extend(inputs.iter().map(|&x| f64::from(x as f32)));
        self.inner.act(&self.rounded)
    }
}

/// Steps balanced (of [`LONG_STEPS`]) from the standard start and under each perturbation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Robustness {
    /// From the standard start, as the protocol runs it.
    pub standard: u64,
    /// From each nudged start, in [`nudged_start`] order.
    pub nudged: [u64; NUDGED_STARTS],
    /// From the standard start, the inputs rounded to single precision.
    pub float32: u64,
}

impl Robustness {
    /// Nudged starts that balanced every step.
    pub fn nudged_passed(&self) -> usize {
        self.nudged.iter().filter(|&&b| b == LONG_STEPS).count()
    }

    /// Whether the float32 run balanced every step.
    pub fn float32_passed(&self) -> bool {
        self.float32 == LONG_STEPS
    }
}

impl PoleTask {
    /// The long balance of `controller` (DPV's fitness episode, DPNV's long test) from the
    /// standard start and under each perturbation. Not for the single pole.
    pub fn robustness(&self, controller: &mut dyn Controller) -> Robustness {
        debug_assert!(self.kind() != PoleKind::Sp);
        let observe: Observe = self.kind().observe();
        let mut inputs = self.inputs_buffer();
        let mut balanced = |controller: &mut dyn Controller, start: &State| {
            run_episode(
                self.physics(),
                observe,
                &mut inputs,
                controller,
                start,
                LONG_STEPS,
                false,
            )
            .balanced
        };
        let standard = balanced(controller, &STANDARD_START);
        let nudged = std::array::from_fn(|k| balanced(controller, &nudged_start(k)));
        let mut rounded = Float32Inputs {
            inner: controller,
            rounded: Vec::new(),
        };
        let float32 = balanced(&mut rounded, &STANDARD_START);
        Robustness {
            standard,
            nudged,
            float32,
        }
    }
}

impl PoleTask {
    /// [`PoleTask::robustness`] of `genome`, run by the reference interpreter.
    pub fn genome_robustness(
        &self,
        genome: &eant_common::genome::Genome,
    ) -> Result<Robustness, eant_common::task::TaskError> {
        self.check_shape(genome)?;
        let mut controller = super::InterpretedController {
            net: eant_common::network::Interpreter::new(genome),
        };
        Ok(self.robustness(&mut controller))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nudged_starts_move_one_component_each_way_by_a_billionth_of_its_scale() {
        let starts: Vec<State> = (0..NUDGED_STARTS).map(nudged_start).collect();
        for (k, start) in starts.iter().enumerate() {
            let moved: Vec<usize> = (0..6).filter(|&i| start[i] != STANDARD_START[i]).collect();
            assert_eq!(moved, [k / 2], "start {k}: {start:?}");
            let delta = start[k / 2] - STANDARD_START[k / 2];
            assert!(
                (delta.abs() / SCALES[k / 2] - NUDGE).abs() < 1e-6 * NUDGE,
                "{delta}"
            );
            assert_eq!(delta > 0.0, k.is_multiple_of(2));
        }
    }
}
