//! What a fitness task offers the method: its shape, a fingerprint that proves two
//! processes simulate the same task, and the error of a genome's compiled network for any
//! weight vector (lower is better; fitness is its negative).

use crate::genome::Genome;
use crate::network::NetworkError;
use crate::optim::Candidates;

/// Why a task cannot evaluate a controller.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// The genome's numbers of inputs and outputs are not the task's.
    #[error(
        "the task {task} needs a genome with {inputs} inputs and {outputs} outputs, not {found_inputs} and {found_outputs}"
    )]
    Shape {
        /// The task's name.
        task: String,
        /// Inputs the task needs.
        inputs: usize,
        /// Outputs the task needs.
        outputs: usize,
        /// The genome's inputs.
        found_inputs: usize,
        /// The genome's outputs.
        found_outputs: usize,
    },
    /// A weight is NaN or infinite.
    #[error("parameter {position} is not finite")]
    NonFiniteParameter {
        /// The weight's position in the weight vector.
        position: usize,
    },
    /// The network refused the buffers it was given.
    #[error(transparent)]
    Network(#[from] NetworkError),
    /// The task's own code failed (a Python task's exception, with its traceback), or
    /// gave an error that is not a number.
    #[error("task {task}: {message}")]
    Failed {
        /// The task's name.
        task: String,
        /// What failed, as the task's code said it.
        message: String,
    },
}

/// How a task decides that a controller solves it, which is when an optimisation stops
/// early and a run ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SuccessRule {
    /// No criterion beyond the error (the servo task).
    None,
    /// An evaluation with error 0 solves the task (DPV: 100,000 steps balanced).
    ZeroError,
    /// The best candidate of each optimiser iteration takes the task's success test,
    /// which is not counted as evaluations (DPNV: the long and generalisation tests).
    Tested,
}

/// The outcome of a task's success test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SuccessTest {
    /// Steps balanced in the long test.
    pub long_test_steps: u64,
    /// Generalisation starts succeeded; none when the long test failed.
    pub generalization: Option<u32>,
    /// Whether the controller passed the test, and so solves the task.
    pub passed: bool,
    /// Control steps the test simulated: the long test's and every generalisation
    /// episode's (none of them counted as evaluations, so reported beside them).
    #[serde(default)]
    pub steps: u64,
}

/// Evaluates one genome's structure for many weight vectors, reusing its buffers. An
/// error depends on the weights alone, not on earlier calls: a run may build several
/// evaluators of one structure and give each a share of its candidates.
pub trait Evaluator {
    /// Number of weights `error` expects (the genome's optimisable weights).
    fn param_count(&self) -> usize;
    /// The task's error e(N) of the network with weights `params`.
    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError>;
    /// The errors of an optimiser iteration's `candidates`, in order, into `errors`
    /// (cleared first). Under [`SuccessRule::ZeroError`] it stops after the first error
    /// of 0, so `errors.len()` is the evaluations a one-by-one loop would count. Tasks
    /// that run several candidates side by side override it with the same results; this
    /// default calls [`error`](Self::error) on each.
    fn errors(&mut self, candidates: &Candidates, errors: &mut Vec<f64>) -> Result<(), TaskError> {
        let stop_at_zero = self.success_rule() == SuccessRule::ZeroError;
        errors.clear();
        for x in candidates.iter() {
            let error = self.error(x)?;
            errors.push(error);
            if stop_at_zero && error == 0.0 {
                break;
            }
        }
        Ok(())
    }
    /// How the task decides that a controller solves it; by default, no rule.
    fn success_rule(&self) -> SuccessRule {
        SuccessRule::None
    }
    /// The success test of a `SuccessRule::Tested` task; none for other tasks.
    fn success_test(&mut self, _params: &[f64]) -> Result<Option<SuccessTest>, TaskError> {
        Ok(None)
    }
}

/// A fitness task.
pub trait Task: Send + Sync {
    /// The task's name.
    fn name(&self) -> &str;
    /// Inputs a network for the task reads.
    fn inputs(&self) -> usize;
    /// Outputs a network for the task gives.
    fn outputs(&self) -> usize;
    /// A stable hash of the task's constants and data, equal across runs and machines.
    fn fingerprint(&self) -> String;
    /// An evaluator for `genome`'s structure.
    fn evaluator<'t>(&'t self, genome: &Genome) -> Result<Box<dyn Evaluator + 't>, TaskError>;

    /// Whether each generation ends with the success test of its best candidate (DPNV
    /// under the spec's protocol); a pass solves the task.
    fn tests_each_generation(&self) -> bool {
        false
    }

    /// Checks that `genome` fits this task.
    fn check_shape(&self, genome: &Genome) -> Result<(), TaskError> {
        if genome.inputs() == self.inputs() && genome.outputs() == self.outputs() {
            return Ok(());
        }
        Err(TaskError::Shape {
            task: self.name().to_string(),
            inputs: self.inputs(),
            outputs: self.outputs(),
            found_inputs: genome.inputs(),
            found_outputs: genome.outputs(),
        })
    }
}

/// Why a run's first structure cannot be made for its task.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// `initial_self_loop` was asked for on a task without exactly one output.
    #[error("initial_self_loop needs a task with one output; {task} has {outputs}")]
    SelfLoopOutputs {
        /// The task's name.
        task: String,
        /// The task's outputs.
        outputs: usize,
    },
    /// `initial_self_loop` was asked for with an output activation other than tanh.
    #[error("initial_self_loop's output is tanh; output_activation is {0:?}")]
    SelfLoopActivation(crate::genome::Activation),
    /// The first genome could not be made.
    #[error(transparent)]
    Genome(#[from] crate::genome::GenomeError),
}

/// A run's first structure for `task`: the minimal one, the one-hidden-layer network of
/// `initial_hidden`, or the self-loop of `initial_self_loop`, with the configured output
/// neurons.
pub fn initial_genome(
    task: &dyn Task,
    config: &crate::config::RunConfig,
) -> Result<Genome, StartError> {
    use crate::genome::Activation;
    let (inputs, outputs) = (task.inputs(), task.outputs());
    if config.initial_self_loop {
        if outputs != 1 {
            return Err(StartError::SelfLoopOutputs {
                task: task.name().to_string(),
                outputs,
            });
        }
        if config.output_activation != Activation::Tanh {
            return Err(StartError::SelfLoopActivation(config.output_activation));
        }
        return Ok(Genome::self_loop(inputs)?);
    }
    Ok(match config.initial_hidden {
        None => Genome::minimal_with(inputs, outputs, config.output_activation)?,
        Some(hidden) => Genome::one_hidden_layer_recurrent(
            inputs,
            hidden,
            outputs,
            config.output_activation,
            config.initial_recurrence,
        )?,
    })
}

/// Refuses NaN and infinite weights before they reach a simulator.
pub fn check_finite(params: &[f64]) -> Result<(), TaskError> {
    match params.iter().position(|p| !p.is_finite()) {
        Some(position) => Err(TaskError::NonFiniteParameter { position }),
        None => Ok(()),
    }
}

/// FNV-1a, 64 bit: a fixed, portable hash for fingerprints (not for adversaries: a
/// master re-evaluates what workers return anyway).
#[derive(Clone, Debug)]
pub struct Fingerprint(u64);

impl Default for Fingerprint {
    fn default() -> Self {
        Fingerprint(0xcbf2_9ce4_8422_2325)
    }
}

impl Fingerprint {
    /// Hashes `bytes` in order.
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    /// Hashes `s`'s length, then its bytes, so that consecutive strings cannot run together.
    pub fn str(&mut self, s: &str) -> &mut Self {
        self.u64(s.len() as u64).bytes(s.as_bytes())
    }

    /// Hashes `v` as its eight little-endian bytes.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Hashes `v`'s bit pattern.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.u64(v.to_bits())
    }

    /// The hash so far, as 16 hexadecimal digits.
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }

    /// The hash so far, as a number.
    pub fn value(&self) -> u64 {
        self.0
    }
}

/// A cheap stand-in task for testing the method's plumbing (exploration, selection, the
/// drivers): e = Σ (wᵢ − 0.25)² + 0.01 · (number of weights), so every structure has a
/// known optimum and larger structures cost a little more. It never runs the network.
#[derive(Clone, Debug)]
pub struct QuadraticTask {
    /// The task's number of inputs (it never runs the network).
    pub inputs: usize,
    /// The task's number of outputs.
    pub outputs: usize,
}

struct QuadraticEvaluator {
    weights: usize,
}

impl Evaluator for QuadraticEvaluator {
    fn param_count(&self) -> usize {
        self.weights
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        check_finite(params)?;
        let fit: f64 = params.iter().map(|w| (w - 0.25) * (w - 0.25)).sum();
        Ok(fit + 0.01 * params.len() as f64)
    }
}

impl Task for QuadraticTask {
    fn name(&self) -> &str {
        "quadratic"
    }

    fn inputs(&self) -> usize {
        self.inputs
    }

    fn outputs(&self) -> usize {
        self.outputs
    }

    fn fingerprint(&self) -> String {
        Fingerprint::default()
            .str("quadratic")
            .u64(self.inputs as u64)
            .u64(self.outputs as u64)
            .hex()
    }

    fn evaluator<'t>(&'t self, genome: &Genome) -> Result<Box<dyn Evaluator + 't>, TaskError> {
        self.check_shape(genome)?;
        Ok(Box::new(QuadraticEvaluator {
            weights: genome.weight_count(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fingerprint_is_fnv1a_and_sensitive_to_every_bit() {
        // FNV-1a 64 of "a" is a published test vector.
        assert_eq!(Fingerprint::default().bytes(b"a").hex(), "af63dc4c8601ec8c");
        let a = Fingerprint::default().f64(1.0).hex();
        let b = Fingerprint::default()
            .f64(f64::from_bits(1.0f64.to_bits() + 1))
            .hex();
        assert_ne!(a, b);
    }

    #[test]
    fn non_finite_parameters_are_named() {
        assert_eq!(check_finite(&[1.0, 2.0]), Ok(()));
        assert_eq!(
            check_finite(&[1.0, f64::NAN]),
            Err(TaskError::NonFiniteParameter { position: 1 })
        );
    }
}
