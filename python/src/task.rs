//! A Python task object as the engine's [`Task`]: its evaluator calls the task's
//! `evaluate` through the adapter's checked `error`, and its [`TaskReport`] comes from the
//! task's optional `report`.
//!
//! Every call into Python takes the task's lock before it attaches to the interpreter
//! (never the other way round, so no thread holds the interpreter while it waits for the
//! lock): a task object's methods never run twice at once, whatever the engine's
//! threads, so a task may keep one environment and its counters on `self`.

use std::sync::{Arc, Mutex};

use eant_common::config::RunConfig;
use eant_common::driver::RunSummary;
use eant_common::genome::Genome;
use eant_common::optim::Candidates;
use eant_common::registry::{Evaluation, JsonMap, RunEnd, TaskReport};
use eant_common::task::{Evaluator, Fingerprint, SuccessRule, SuccessTest, Task, TaskError};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::error::exception_text;
use crate::network::{Compiled, Network};
use crate::registration::PyRegistration;

/// A Python task object, built from its settings and the run's seed.
pub struct PyTask {
    name: String,
    inputs: usize,
    outputs: usize,
    fingerprint: String,
    /// Whether the task has a `success_test`, which then stops a run it passes.
    tested: bool,
    /// The adapter's `Built`: `error(network)`, `success(network)` and `report(network)`.
    built: Py<PyAny>,
    lock: Mutex<()>,
}

impl PyTask {
    /// The adapter's task object for these settings and seed, or the reason it failed.
    pub(crate) fn build(
        py: Python<'_>,
        registration: &PyRegistration,
        settings: &str,
        seed: u64,
    ) -> Result<Self, String> {
        let adapter = registration.adapter.bind(py);
        let built = adapter
            .call_method1("build", (settings, seed))
            .map_err(|err| exception_text(py, &err))?;
        let read = |what: &str| -> Result<Bound<'_, PyAny>, String> {
            built.getattr(what).map_err(|err| exception_text(py, &err))
        };
        let inputs: usize = read("inputs")?
            .extract()
            .map_err(|e| format!("inputs: {e}"))?;
        let outputs: usize = read("outputs")?
            .extract()
            .map_err(|e| format!("outputs: {e}"))?;
        let own: String = read("fingerprint")?
            .extract()
            .map_err(|e| format!("fingerprint: {e}"))?;
        let tested: bool = read("tested")?
            .extract()
            .map_err(|e| format!("tested: {e}"))?;
        let fingerprint = Fingerprint::default()
            .str("eant-python-task/1")
            .str(&own)
            .u64(eant_common::detmath::fingerprint())
            .hex();
        Ok(PyTask {
            name: registration.name.clone(),
            inputs,
            outputs,
            fingerprint,
            tested,
            built: built.unbind(),
            lock: Mutex::new(()),
        })
    }

    /// Runs `f` with the interpreter, after the task's lock (see the module's doc).
    fn with_python<R>(&self, f: impl FnOnce(Python<'_>, &Bound<'_, PyAny>) -> R) -> R {
        let _alone = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        Python::attach(|py| f(py, self.built.bind(py)))
    }

    fn failed(&self, message: String) -> TaskError {
        TaskError::Failed {
            task: self.name.clone(),
            message,
        }
    }

    /// The task's error of `network`, from the adapter's checked `error`.
    fn error_of(
        &self,
        py: Python<'_>,
        built: &Bound<'_, PyAny>,
        structure: &Arc<Compiled>,
        params: &[f64],
    ) -> Result<f64, TaskError> {
        let network = Network::with_weights(Arc::clone(structure), params)
            .and_then(|n| Py::new(py, n))
            .map_err(|err| self.failed(exception_text(py, &err)))?;
        let value = built
            .call_method1("error", (network,))
            .map_err(|err| self.failed(exception_text(py, &err)))?;
        value.extract::<f64>().map_err(|_| {
            self.failed(format!(
                "evaluate gave {}, not a number",
                value.repr().map_or_else(|_| "?".into(), |r| r.to_string())
            ))
        })
    }

    /// The task's `success_test` of `network`: whether it passed and the env steps the
    /// test took.
    fn success_of(
        &self,
        structure: &Arc<Compiled>,
        params: &[f64],
    ) -> Result<Option<SuccessTest>, TaskError> {
        self.with_python(|py, built| {
            let network = Network::with_weights(Arc::clone(structure), params)
                .and_then(|n| Py::new(py, n))
                .map_err(|err| self.failed(exception_text(py, &err)))?;
            let outcome: Option<(bool, u64)> = built
                .call_method1("success", (network,))
                .and_then(|v| v.extract())
                .map_err(|err| self.failed(exception_text(py, &err)))?;
            // A candidate the task did not test is a test failed in no steps: the
            // engine's accounting counts one test per iteration.
            let (passed, steps) = outcome.unwrap_or((false, 0));
            Ok(Some(SuccessTest {
                long_test_steps: 0,
                generalization: None,
                passed,
                steps,
            }))
        })
    }

    /// What the task's `report` says of a genome, as JSON fields.
    fn report_of(&self, genome: &Genome) -> Result<JsonMap, TaskError> {
        self.with_python(|py, built| {
            let network = Network::of_genome(genome.clone())
                .and_then(|n| Py::new(py, n))
                .map_err(|err| self.failed(exception_text(py, &err)))?;
            let text = built
                .call_method1("report_json", (network,))
                .and_then(|v| v.cast_into::<PyString>().map_err(PyErr::from))
                .map_err(|err| self.failed(exception_text(py, &err)))?;
            let text = text.to_cow().map_err(|err| self.failed(err.to_string()))?;
            serde_json::from_str(&text).map_err(|e| self.failed(format!("report: {e}")))
        })
    }
}

impl Task for PyTask {
    fn name(&self) -> &str {
        &self.name
    }

    fn inputs(&self) -> usize {
        self.inputs
    }

    fn outputs(&self) -> usize {
        self.outputs
    }

    fn fingerprint(&self) -> String {
        self.fingerprint.clone()
    }

    fn evaluator<'t>(&'t self, genome: &Genome) -> Result<Box<dyn Evaluator + 't>, TaskError> {
        self.check_shape(genome)?;
        Ok(Box::new(PyEvaluator {
            task: self,
            structure: Compiled::new(genome.clone()),
        }))
    }
}

struct PyEvaluator<'t> {
    task: &'t PyTask,
    structure: Arc<Compiled>,
}

impl Evaluator for PyEvaluator<'_> {
    fn param_count(&self) -> usize {
        self.structure.net.param_count()
    }

    fn error(&mut self, params: &[f64]) -> Result<f64, TaskError> {
        eant_common::task::check_finite(params)?;
        self.task
            .with_python(|py, built| self.task.error_of(py, built, &self.structure, params))
    }

    fn success_rule(&self) -> SuccessRule {
        if self.task.tested {
            SuccessRule::Tested
        } else {
            SuccessRule::None
        }
    }

    fn success_test(&mut self, params: &[f64]) -> Result<Option<SuccessTest>, TaskError> {
        if !self.task.tested {
            return Ok(None);
        }
        self.task.success_of(&self.structure, params)
    }

    /// The whole batch in one visit to the interpreter.
    fn errors(&mut self, candidates: &Candidates, errors: &mut Vec<f64>) -> Result<(), TaskError> {
        errors.clear();
        for x in candidates.iter() {
            eant_common::task::check_finite(x)?;
        }
        self.task.with_python(|py, built| {
            for x in candidates.iter() {
                errors.push(self.task.error_of(py, built, &self.structure, x)?);
            }
            Ok(())
        })
    }
}

/// A Python task's report: its error and whatever its `report(network)` returns.
pub struct PyReport {
    task: Arc<PyTask>,
}

impl PyReport {
    pub(crate) fn new(task: Arc<PyTask>) -> Self {
        PyReport { task }
    }

    fn error(&self, genome: &Genome) -> Result<f64, TaskError> {
        self.task.evaluator(genome)?.error(&genome.weights())
    }
}

fn format_fields(fields: &JsonMap) -> String {
    fields
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl TaskReport for PyReport {
    fn champion(&self, genome: &Genome) -> Result<JsonMap, TaskError> {
        Ok(self
            .task
            .report_of(genome)?
            .into_iter()
            .map(|(k, v)| (format!("champion_{k}"), v))
            .collect())
    }

    fn eval(&self, genome: &Genome) -> Result<Evaluation, TaskError> {
        let error = self.error(genome)?;
        let fields = self.task.report_of(genome)?;
        let mut text = format!("on {}:\n  error  {error}\n", self.task.name);
        for (k, v) in &fields {
            text.push_str(&format!("  {k}  {v}\n"));
        }
        let mut json = fields;
        json.insert("task".into(), self.task.name.clone().into());
        json.insert("error".into(), error.into());
        Ok(Evaluation {
            text,
            json: serde_json::Value::Object(json),
        })
    }

    /// The champion's report; for a run its success test ended, the solver's too, and
    /// the solver itself in `solution.json` (the champion is the best by error, which a
    /// solver may only tie).
    fn run_end(&self, _config: &RunConfig, summary: &RunSummary) -> Result<RunEnd, TaskError> {
        let mut fields = self.task.report_of(&summary.champion.genome)?;
        let mut end = RunEnd::default();
        if !fields.is_empty() {
            end.lines
                .push(format!("champion: {}", format_fields(&fields)));
        }
        if let Some(solution) = &summary.solution {
            let solved = self.task.report_of(&solution.genome)?;
            end.lines.push(format!(
                "solution (generation {}): {}",
                solution.generation,
                format_fields(&solved)
            ));
            end.files
                .push(("solution.json".into(), solution.genome.to_json()));
            fields.insert("solution".into(), serde_json::Value::Object(solved));
        }
        if !fields.is_empty() {
            end.record = Some(serde_json::Value::Object(fields));
        }
        Ok(end)
    }
}
