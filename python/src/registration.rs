//! A Python task class as the engine sees it: a [`Registration`] whose settings are read
//! and checked by the Python adapter (`eant/_adapter.py`), and which builds the task
//! object (`crate::task`) once for a run's settings, shared by the run and its report.

use std::sync::{Arc, Mutex};

use eant_common::config::{ConfigError, RunConfig, overlay};
use eant_common::registry::{Registration, RegistryError, TaskReport};
use eant_common::task::Task;
use pyo3::prelude::*;

use crate::error::exception_text;
use crate::task::{PyReport, PyTask};

fn build_error(task: &str, text: String) -> RegistryError {
    RegistryError::Build {
        task: task.into(),
        source: text.into(),
    }
}

/// A Python task class, registered: its adapter answers the registry's questions.
pub struct PyRegistration {
    pub(crate) name: String,
    about: String,
    settings_version: u32,
    setting_docs: Vec<(String, String)>,
    preset: RunConfig,
    pub(crate) adapter: Py<PyAny>,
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
        Ok(Box::new(PyReport::new(
            self.task_of(&settings, config.seed)?,
        )))
    }
}
