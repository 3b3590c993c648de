//! The canonical pole-balancing benchmarks (the project's pole specification): the single
//! pole (a smoke test), double pole with velocities (DPV) and without (DPNV), behind the
//! same [`Task`] trait as the servo task. Episodes are stateful: the network is reset
//! before each one and keeps its recurrent state across its steps.

mod definition;
mod episode;
mod lanes;
pub mod outcome;
pub mod physics;
pub mod robust;
pub mod seeds;
pub mod table;
mod tools;

pub use definition::PoleDefinition;
pub use episode::{
    BIAS_INPUT, Controller, Episode, GENERALIZATION_PASS, GENERALIZATION_WIN, GRUAU_STEPS,
    JIGGLE_WINDOW, LONG_STEPS, LinearTanh, Observe, generalization_starts, gruau_fitness,
    run_episode, success_test,
};
pub use lanes::{Batch, SideBySide};
pub use physics::{Physics, STANDARD_START, State, force_from_output};

use serde::{Deserialize, Serialize};

use eant_common::genome::Genome;
use eant_common::network::{CompiledNetwork, Interpreter, Workspace};
use eant_common::optim::Candidates;
use eant_common::simd::Kernel;
use eant_common::task::{
    Evaluator, Fingerprint, SuccessRule, SuccessTest, Task, TaskError, check_finite,
};

/// Which benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PoleKind {
    /// Single pole, Wieland/RK4: fitness = steps balanced, solved at 100,000.
    Sp,
    /// Double pole with velocities: fitness = steps balanced, solved at 100,000.
    Dpv,
    /// Double pole without velocities: Gruau's fitness; solved by the success test.
    Dpnv,
}

impl PoleKind {
    /// The benchmark's registered name: `sp`, `dpv` or `dpnv`.
    pub fn name(self) -> &'static str {
        match self {
            PoleKind::Sp => "sp",
            PoleKind::Dpv => "dpv",
            PoleKind::Dpnv => "dpnv",
        }
    }

    /// The benchmark of a registered name.
    pub fn from_name(name: &str) -> Option<Self> {
        [PoleKind::Sp, PoleKind::Dpv, PoleKind::Dpnv]
            .into_iter()
            .find(|k| k.name() == name)
    }

    /// What the benchmark's controller observes of the state.
    pub fn observe(self) -> Observe {
        match self {
            PoleKind::Sp => Observe::SinglePole,
            PoleKind::Dpv => Observe::Dpv,
            PoleKind::Dpnv => Observe::Dpnv,
        }
    }
}

/// The switches of docs/pole.md, sections 7, 8.5 and 10.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, documented::DocumentedFields,
)]
#[serde(deny_unknown_fields, default)]
pub struct PoleSettings {
    /// Coulomb friction on the cart (Shark and the printed equations); off: the NEAT
    /// code behind NEAT's published counts. Never compare fitness across the two.
    pub cart_friction: bool,
    /// Append the NEAT code's constant 0.5 input.
    pub bias_input: bool,
    /// DPNV: test the best candidate of every CMA-ES iteration (a variant, not the spec's
    /// protocol). Off, the spec's: once per generation, after all of its jobs, the
    /// generation's best by Gruau fitness takes the test.
    pub test_each_iteration: bool,
    /// DPV and DPNV: the success test also requires the 100,000-step balance from the
    /// first K of the 12 nudged starts (each state component moved by 1e-9 of its scale,
    /// up then down), so that a controller a rounding topples does not count (a variant,
    /// not the spec's protocol). Makes DPV's success a test of each generation's best, as
    /// DPNV's. 0, the spec's: the standard start alone.
    #[serde(skip_serializing_if = "is_zero")]
    pub robust_success: u32,
}

fn is_zero(k: &u32) -> bool {
    *k == 0
}

/// Everything reported about one controller on a pole task.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Assessment {
    /// Steps balanced in the fitness episode (up to 100,000 for SP and DPV, 1,000 for DPNV).
    pub steps: u64,
    /// Steps balanced (SP, DPV) or Gruau's fitness (DPNV); higher is better.
    pub fitness: f64,
    /// The error the method minimises.
    pub error: f64,
    /// Whether it solves the task: the success test passed (DPNV), or every step of
    /// the fitness episode balanced (SP, DPV).
    pub solved: bool,
    /// DPNV only: the success test.
    pub long_test_steps: Option<u64>,
    /// DPNV only: generalisation starts succeeded; none when the long test failed.
    pub generalization: Option<u32>,
}

/// A pole-balancing task.
pub struct PoleTask {
    kind: PoleKind,
    settings: PoleSettings,
    physics: Physics,
    /// DPNV's generalisation starts.
    starts: Vec<State>,
    fingerprint: String,
}

/// Gruau fitness of one balanced step (B = 1), the floor of the DPNV error's 1/f.
const MIN_GRUAU: f64 = 1e-4;

impl PoleTask {
    /// The benchmark `kind` with `settings`: its physics, DPNV's generalisation starts and
    /// the task's fingerprint.
    pub fn new(kind: PoleKind, settings: PoleSettings) -> Self {
        let physics = match kind {
            PoleKind::Sp => Physics::single_pole(),
            PoleKind::Dpv | PoleKind::Dpnv => Physics::double_pole(settings.cart_friction),
        };
        let starts = match kind {
            PoleKind::Dpnv => generalization_starts(),
            _ => Vec::new(),
        };
        let mut h = Fingerprint::default();
        // A fixed label of the task's definition: changing it changes every fingerprint.
        h.str("eant pole_spec v1").str(kind.name());
        h.u64(eant_common::detmath::fingerprint());
        h.u64(settings.cart_friction as u64)
            .u64(settings.bias_input as u64);
        // Only the variant is hashed, so the spec's protocol keeps the fingerprints that
        // were pinned before the switch existed (older workers are refused by version).
        if settings.test_each_iteration && kind == PoleKind::Dpnv {
            h.str("test each iteration");
        }
        if settings.robust_success > 0 {
            h.str("robust success").u64(settings.robust_success.into());
            h.f64(robust::NUDGE);
        }
        for v in [
            physics::CART_MASS,
            physics::M1,
            physics::L1,
            physics::M2,
            physics::L2,
            physics::G,
            physics::MU_POLE,
            physics::MU_CART,
            physics::FORCE_MAG,
            physics::TAU,
            physics::TRACK_LIMIT,
            physics::POLE_FAILURE_ANGLE,
            physics::START_ANGLE,
            physics::SINGLE_POLE_FAILURE_ANGLE,
            physics::RK4_STEPS_PER_ACTION as f64,
            LONG_STEPS as f64,
            GRUAU_STEPS as f64,
            GENERALIZATION_PASS as f64,
            GENERALIZATION_WIN as f64,
            JIGGLE_WINDOW as f64,
            BIAS_INPUT,
        ] {
            h.f64(v);
        }
        for s in &starts {
            s.iter().for_each(|&v| {
                h.f64(v);
            });
        }
        PoleTask {
            kind,
            settings,
            physics,
            starts,
            fingerprint: h.hex(),
        }
    }

    /// Which benchmark this is.
    pub fn kind(&self) -> PoleKind {
        self.kind
    }

    /// The switches the task was made with.
    pub fn settings(&self) -> PoleSettings {
        self.settings
    }

    /// The cart-pole system the task simulates.
    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    /// The fitness episode's length.
    pub fn max_steps(&self) -> u64 {
        match self.kind {
            PoleKind::Sp | PoleKind::Dpv => LONG_STEPS,
            PoleKind::Dpnv => GRUAU_STEPS,
        }
    }

    fn inputs_buffer(&self) -> Vec<f64> {
        vec![0.0; self.inputs()]
    }

    /// The fitness episode of `controller`.
    pub fn episode(&self, controller: &mut dyn Controller) -> Episode {
        run_episode(
            &self.physics,
            self.kind.observe(),
            &mut self.inputs_buffer(),
            controller,
            &STANDARD_START,
            self.max_steps(),
            self.kind == PoleKind::Dpnv,
        )
    }

    /// The episode's fitness (higher is better) and error (lower is better, ≥ 0).
    pub fn fitness_and_error(&self, episode: &Episode) -> (f64, f64) {
        match self.kind {
            PoleKind::Sp | PoleKind::Dpv => (
                episode.balanced as f64,
                (LONG_STEPS - episode.balanced) as f64,
            ),
            PoleKind::Dpnv => {
                let f = gruau_fitness(episode);
                (f, 1.0 / f.max(MIN_GRUAU))
            }
        }
    }

    /// Whether the success test is a test of each generation's best (DPNV under the
    /// spec's protocol; DPV and DPNV with `robust_success`).
    fn tests_generations(&self) -> bool {
        match self.kind {
            PoleKind::Sp => false,
            PoleKind::Dpv => self.settings.robust_success > 0,
            PoleKind::Dpnv => !self.settings.test_each_iteration,
        }
    }

    /// The success test of `controller`: DPNV's, and DPV's with `robust_success`; none for
    /// the others, whose success is the fitness episode's.
    pub fn success_test(&self, controller: &mut dyn Controller) -> Option<SuccessTest> {
        let nudges = self.settings.robust_success as usize;
        let generalization = match self.kind {
            PoleKind::Sp => return None,
            PoleKind::Dpv if nudges == 0 => return None,
            PoleKind::Dpv => None,
            PoleKind::Dpnv => Some(self.starts.as_slice()),
        };
        Some(success_test(
            &self.physics,
            self.kind.observe(),
            &mut self.inputs_buffer(),
            controller,
            nudges,
            generalization,
        ))
    }

    /// Everything about `controller` on this task.
    pub fn assess(&self, controller: &mut dyn Controller) -> Assessment {
        let episode = self.episode(controller);
        let (fitness, error) = self.fitness_and_error(&episode);
        let test = self.success_test(controller);
        Assessment {
            steps: episode.balanced,
            fitness,
            error,
            solved: match test {
                Some(t) => t.passed,
                None => episode.balanced == LONG_STEPS,
            },
            long_test_steps: test.map(|t| t.long_test_steps),
            generalization: test.and_then(|t| t.generalization),
        }
    }

    /// The normative assessment of a genome: the reference interpreter as the controller.
    pub fn assess_genome(&self, genome: &Genome) -> Result<Assessment, TaskError> {
        self.check_shape(genome)?;
        let mut controller = InterpretedController {
            net: Interpreter::new(genome),
        };
        Ok(self.assess(&mut controller))
    }
}

/// A genome run by the reference interpreter.
pub struct InterpretedController<'g> {
    net: Interpreter<'g>,
}

impl Controller for InterpretedController<'_> {
    fn reset(&mut self) {
        self.net.reset();
    }

    fn act(&mut self, inputs: &[f64]) -> f64 {
        // The task checked the genome's shape, so the input length is right.
        self.net.step(inputs).map(|o| o[0]).unwrap_or(0.0)
    }
}

/// A compiled network with one weight vector, one lane.
pub struct CompiledController<'n> {
    net: &'n CompiledNetwork,
    ws: Workspace,
}

impl<'n> CompiledController<'n> {
    /// `net` with the weights `params` on one lane; refused when `params` does not fit it.
    pub fn new(net: &'n CompiledNetwork, params: &[f64]) -> Result<Self, TaskError> {
        let mut ws = Workspace::new(net, 1);
        net.prepare(params, &mut ws)?;
        Ok(CompiledController { net, ws })
    }
}

impl Controller for CompiledController<'_> {
    fn reset(&mut self) {
        self.ws.reset();
    }

    fn act(&mut self, inputs: &[f64]) -> f64 {
        // The shapes were checked when the weights were prepared.
        if self.ws.set_inputs(inputs).is_err() || self.net.evaluate_prepared(&mut self.ws).is_err()
        {
            return 0.0;
        }
        self.net.output(&self.ws, 0)[0]
    }
}

struct PoleEvaluator<'t> {
    task: &'t PoleTask,
    net: CompiledNetwork,
    side_by_side: SideBySide,
    kernel: Kernel,
}

impl PoleEvaluator<'_> {
    fn controller(&self, params: &[f64]) -> Result<CompiledController<'_>, TaskError> {
        check_finite(params)?;
        CompiledController::new(&self.net, params)
    }

    /// Fitness episodes of `candidates` side by side; under ZeroError up to the first
    /// that balances. Candidates must be finite and of the right length.
    fn episodes(
        &mut self,
        candidates: &Candidates,
        count: usize,
    ) -> Result<Vec<Episode>, TaskError> {
        let batch = Batch {
            physics: &self.task.physics,
            max_steps: self.task.max_steps(),
            track_jiggle: self.task.kind == PoleKind::Dpnv,
            stop_at_first_solver: self.success_rule() == SuccessRule::ZeroError,
            kernel: self.kernel,
        };
        let job = |k: usize| (candidates.get(k), &STANDARD_START);
        Ok(self.side_by_side.run(&self.net, &batch, count, job)?)
    }
}

impl Evaluator for PoleEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.net.param_count()
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        let episode = self.task.episode(&mut self.controller(params)?);
        Ok(self.task.fitness_and_error(&episode).1)
    }

    /// The candidates' episodes run side by side, each with its one-by-one bits.
    fn errors(&mut self, candidates: &Candidates, errors: &mut Vec<f64>) -> Result<(), TaskError> {
        errors.clear();
        if candidates.is_empty() {
            return Ok(());
        }
        if candidates.dim() != self.param_count() {
            // The one-by-one path names the first candidate's fault.
            return self.error(candidates.get(0)).map(|_| ());
        }
        // A one-by-one loop fails at the first bad candidate, unless one before it solved.
        let bad = candidates.iter().position(|x| check_finite(x).is_err());
        let episodes = self.episodes(candidates, bad.unwrap_or(candidates.len()))?;
        errors.extend(episodes.iter().map(|e| self.task.fitness_and_error(e).1));
        let solved = self.success_rule() == SuccessRule::ZeroError && errors.last() == Some(&0.0);
        match bad {
            Some(k) if !solved => check_finite(candidates.get(k)),
            _ => Ok(()),
        }
    }

    fn success_rule(&self) -> SuccessRule {
        match self.task.kind {
            // Runs never test when the generation does.
            _ if self.task.tests_generations() => SuccessRule::None,
            PoleKind::Sp | PoleKind::Dpv => SuccessRule::ZeroError,
            PoleKind::Dpnv => SuccessRule::Tested,
        }
    }

    fn success_test(&mut self, params: &[f64]) -> Result<Option<SuccessTest>, TaskError> {
        let nudges = self.task.settings.robust_success as usize;
        match self.task.kind {
            PoleKind::Sp => return Ok(None),
            PoleKind::Dpv if nudges == 0 => return Ok(None),
            PoleKind::Dpv => {
                let mut controller = self.controller(params)?;
                return Ok(self.task.success_test(&mut controller));
            }
            PoleKind::Dpnv => {}
        }
        check_finite(params)?;
        // Borrowed field by field, so the lanes can be borrowed beside the controller.
        let mut controller = CompiledController::new(&self.net, params)?;
        // The 625 generalisation starts side by side, one weight vector in every lane.
        let batch = Batch {
            physics: &self.task.physics,
            max_steps: GRUAU_STEPS,
            track_jiggle: false,
            stop_at_first_solver: false,
            kernel: self.kernel,
        };
        let (net, side_by_side, starts) = (&self.net, &mut self.side_by_side, &self.task.starts);
        let side_by_side = |_: &mut dyn Controller, _: &mut [f64]| {
            side_by_side.run(net, &batch, starts.len(), |k| (params, &starts[k]))
        };
        let test = episode::success_test_with(
            &self.task.physics,
            self.task.kind.observe(),
            &mut self.task.inputs_buffer(),
            &mut controller,
            nudges,
            Some(side_by_side),
        )?;
        Ok(Some(test))
    }
}

impl PoleTask {
    /// [`Task::evaluator`] with its side-by-side episodes on a chosen SIMD kernel (every
    /// kernel gives the same bits; this is for tests and benchmarks).
    pub fn evaluator_on<'t>(
        &'t self,
        genome: &Genome,
        kernel: Kernel,
    ) -> Result<Box<dyn Evaluator + 't>, TaskError> {
        self.check_shape(genome)?;
        let net = CompiledNetwork::new(genome);
        let side_by_side = SideBySide::new(&net, self.kind.observe(), self.settings.bias_input)?;
        Ok(Box::new(PoleEvaluator {
            task: self,
            net,
            side_by_side,
            kernel,
        }))
    }
}

impl Task for PoleTask {
    fn name(&self) -> &str {
        match self.kind {
            PoleKind::Sp => "pole/sp",
            PoleKind::Dpv => "pole/dpv",
            PoleKind::Dpnv => "pole/dpnv",
        }
    }

    fn inputs(&self) -> usize {
        self.kind.observe().width() + self.settings.bias_input as usize
    }

    fn outputs(&self) -> usize {
        1
    }

    fn fingerprint(&self) -> String {
        self.fingerprint.clone()
    }

    fn evaluator<'t>(&'t self, genome: &Genome) -> Result<Box<dyn Evaluator + 't>, TaskError> {
        self.evaluator_on(genome, Kernel::Auto)
    }

    /// DPNV under the spec's protocol, and DPV and DPNV with `robust_success`: each
    /// generation's best takes the success test.
    fn tests_each_generation(&self) -> bool {
        self.tests_generations()
    }
}
