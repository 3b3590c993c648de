//! A Python task as the engine sees it: a [`Registration`] whose settings are read and
//! checked by the Python adapter (`eant/_adapter.py`), a [`Task`] whose evaluator calls
//! the task's `evaluate`, and a [`TaskReport`] from its optional `report`.
//!
//! Every call into Python takes the task's lock before it attaches to the interpreter
//! (never the other way round, so no thread holds the interpreter while it waits for the
//! lock): a task object's methods never run twice at once, whatever the engine's
//! threads, so a task may keep one environment and its counters on `self`.

use std::sync::{Arc, Mutex};

use eant_common::config::{ConfigError, RunConfig, overlay};
use eant_common::driver::RunSummary;
use eant_common::genome::Genome;
use eant_common::optim::Candidates;
use eant_common::registry::{Evaluation, JsonMap, Registration, RegistryError, RunEnd, TaskReport};
use eant_common::task::{Evaluator, Fingerprint, Task, TaskError};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::network::{Compiled, Network};

/// The text of a Python exception: its last line first (what a truncated log keeps),
/// then the traceback as the user's code raised it. The package's own `TaskError` (a
/// value that is not a finite number) is its message alone.
pub fn exception_text(py: Python<'_>, err: &PyErr) -> String {
    if err.is_instance_of::<crate::error::TaskError>(py) {
        return err.value(py).to_string();
    }
    let formatted = py.import("traceback").and_then(|tb| {
        let only: Vec<String> = tb
            .call_method1("format_exception_only", (err.get_type(py), err.value(py)))?
            .extract()?;
        let whole: Vec<String> = tb
            .call_method1(
                "format_exception",
                (err.get_type(py), err.value(py), err.traceback(py)),
            )?
            .extract()?;
        Ok::<_, PyErr>(format!(
            "{}\n{}",
            only.concat().trim_end(),
            whole.concat().trim_end()
        ))
    });
    formatted.unwrap_or_else(|_| err.to_string())
}

fn build_error(task: &str, text: String) -> RegistryError {
    RegistryError::Build {
        task: task.into(),
        source: text.into(),
    }
}

/// A Python task class, registered: its adapter answers the registry's questions.
pub struct PyRegistration {
    name: String,
    about: String,
    settings_version: u32,
    setting_docs: Vec<(String, String)>,
    preset: RunConfig,
    adapter: Py<PyAny>,
    /// The task built for the last settings asked for, shared by `build` and `report`,
    /// so that a run's task and its report are one Python object.
    built: Mutex<Option<(String, Arc<PyTask>)>>,
}

impl PyRegistration {
    /// The registration of an `eant._adapter.TaskAdapter`; its preset is checked now.
    pub fn new(adapter: Bound<'_, PyAny>) -> PyResult<Self> {
        let name: String = adapter.getattr("name")?.extract()?;
        let about: String = adapter.getattr("about")?.extract()?;
        let settings_version: u32 = adapter.getattr("settings_version")?.extract()?;
        let setting_docs: Vec<(String, String)> = adapter
            .call_method0("setting_docs")?
            .extract::<std::collections::BTreeMap<String, String>>()?
            .into_iter()
            .collect();
        let preset_json: String = adapter.call_method0("preset_json")?.extract()?;
        let defaults_json: String = adapter.call_method0("default_settings_json")?.extract()?;
        let preset = preset_config(&name, &preset_json, &defaults_json)
            .map_err(|e| crate::error::ConfigError::new_err(format!("task {name}: {e}")))?;
        Ok(PyRegistration {
            name,
            about,
            settings_version,
            setting_docs,
            preset,
            adapter: adapter.unbind(),
            built: Mutex::new(None),
        })
    }

    /// The task's settings from a config, checked by the adapter: canonical JSON.
    fn settings_json(&self, config: &RunConfig) -> Result<String, ConfigError> {
        let section = config.sections.get(&self.name).cloned().unwrap_or_default();
        let given = serde_json::to_string(&section).map_err(|e| ConfigError::Invalid {
            key: self.name.clone(),
            reason: e.to_string(),
        })?;
        Python::attach(|py| {
            let adapter = self.adapter.bind(py);
            adapter
                .call_method1("check_settings", (given,))
                .and_then(|v| v.extract::<String>())
                .map_err(|err| settings_refusal(py, &self.name, &err))
        })
    }

    fn task_of(&self, settings: &str, seed: u64) -> Result<Arc<PyTask>, RegistryError> {
        let key = format!("{seed}\n{settings}");
        let mut built = self.built.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((k, task)) = built.as_ref()
            && *k == key
        {
            return Ok(Arc::clone(task));
        }
        let task = Python::attach(|py| PyTask::build(py, self, settings, seed))
            .map_err(|text| build_error(&self.name, text))?;
        let task = Arc::new(task);
        *built = Some((key, Arc::clone(&task)));
        Ok(task)
    }
}

/// A refusal of the adapter's `check_settings`: its `SettingsError` names the key.
fn settings_refusal(py: Python<'_>, task: &str, err: &PyErr) -> ConfigError {
    let value = err.value(py);
    let key = value.getattr("key").and_then(|k| k.extract::<String>());
    let reason = value.getattr("reason").and_then(|k| k.extract::<String>());
    match (key, reason) {
        (Ok(key), Ok(reason)) => ConfigError::Invalid { key, reason },
        _ => ConfigError::Invalid {
            key: task.into(),
            reason: exception_text(py, err),
        },
    }
}

/// The engine's defaults for task `name`, the task's `preset` (engine keys as JSON)
/// over them, and its default settings as its section.
fn preset_config(name: &str, preset_json: &str, defaults_json: &str) -> Result<RunConfig, String> {
    let preset: toml::Table =
        serde_json::from_str(preset_json).map_err(|e| format!("preset: {e}"))?;
    let mut table = RunConfig::engine_defaults(name).to_table();
    overlay(&mut table, preset);
    let mut config =
        RunConfig::from_table(table, &Default::default()).map_err(|e| format!("preset: {e}"))?;
    config.task = name.into();
    let defaults: toml::Table =
        serde_json::from_str(defaults_json).map_err(|e| format!("default settings: {e}"))?;
    config.sections.clear();
    config.sections.insert(name.into(), defaults);
    config.validate().map_err(|e| format!("preset: {e}"))?;
    Ok(config)
}

impl Registration for PyRegistration {
    fn name(&self) -> &str {
        &self.name
    }

    fn about(&self) -> &str {
        &self.about
    }

    fn section(&self) -> &str {
        &self.name
    }

    fn settings_version(&self) -> u32 {
        self.settings_version
    }

    fn setting_doc(&self, key: &str) -> Option<&str> {
        self.setting_docs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, doc)| doc.as_str())
    }

    fn preset_config(&self) -> RunConfig {
        self.preset.clone()
    }

    fn check_config(&self, config: &RunConfig) -> Result<toml::Table, ConfigError> {
        let canonical = self.settings_json(config)?;
        serde_json::from_str(&canonical).map_err(|e| ConfigError::Invalid {
            key: self.name.clone(),
            reason: format!("the adapter's canonical settings do not read: {e}"),
        })
    }

    fn wire_settings(&self, config: &RunConfig) -> Result<String, RegistryError> {
        let settings: serde_json::Value = serde_json::from_str(&self.settings_json(config)?)
            .map_err(|e| RegistryError::Settings {
                task: self.name.clone(),
                reason: format!("do not serialise: {e}"),
            })?;
        // A task draws its episodes' seeds from the run's seed, so the wire carries it.
        Ok(serde_json::json!({ "seed": config.seed, "settings": settings }).to_string())
    }

    fn build(&self, config: &RunConfig) -> Result<Arc<dyn Task>, RegistryError> {
        let settings = self.settings_json(config)?;
        Ok(self.task_of(&settings, config.seed)?)
    }

    fn build_from_wire(&self, version: u32, text: &str) -> Result<Arc<dyn Task>, RegistryError> {
        if version != self.settings_version {
            return Err(RegistryError::SettingsVersion {
                task: self.name.clone(),
                theirs: version,
                ours: self.settings_version,
            });
        }
        let refused = |reason: String| RegistryError::Settings {
            task: self.name.clone(),
            reason,
        };
        let wire: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| refused(format!("from the master do not read: {e}")))?;
        let seed = wire["seed"]
            .as_u64()
            .ok_or_else(|| refused("from the master have no seed".into()))?;
        let settings = wire
            .get("settings")
            .ok_or_else(|| refused("from the master are missing".into()))?;
        let mut config = self.preset.clone();
        config.seed = seed;
        let table: toml::Table = serde_json::from_value(settings.clone())
            .map_err(|e| refused(format!("from the master do not read: {e}")))?;
        config.sections.insert(self.name.clone(), table);
        let settings = self.settings_json(&config)?;
        Ok(self.task_of(&settings, seed)?)
    }

    fn report(&self, config: &RunConfig) -> Result<Box<dyn TaskReport>, RegistryError> {
        let settings = self.settings_json(config)?;
        Ok(Box::new(PyReport {
            task: self.task_of(&settings, config.seed)?,
        }))
    }
}

/// A Python task object, built from its settings and the run's seed.
pub struct PyTask {
    name: String,
    inputs: usize,
    outputs: usize,
    fingerprint: String,
    /// The adapter's `Built`: `error(network)` and `report(network)`.
    built: Py<PyAny>,
    lock: Mutex<()>,
}

impl PyTask {
    fn build(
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
struct PyReport {
    task: Arc<PyTask>,
}

impl PyReport {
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

    fn run_end(&self, _config: &RunConfig, summary: &RunSummary) -> Result<RunEnd, TaskError> {
        let fields = self.task.report_of(&summary.champion.genome)?;
        if fields.is_empty() {
            return Ok(RunEnd::default());
        }
        Ok(RunEnd {
            lines: vec![format!("champion: {}", format_fields(&fields))],
            record: Some(serde_json::Value::Object(fields)),
            ..RunEnd::default()
        })
    }
}
