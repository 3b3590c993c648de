//! The package's exceptions: every error of the engine reaches Python as one of these,
//! with the engine's message; none is a panic.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    eant,
    EantError,
    PyException,
    "Any error of eant-cluster's engine."
);
create_exception!(
    eant,
    ConfigError,
    EantError,
    "A run's settings or a task's settings were refused; the message names the key."
);
create_exception!(
    eant,
    TaskError,
    EantError,
    "A task could not evaluate a network: its code raised, or returned no finite number."
);
create_exception!(
    eant,
    RunError,
    EantError,
    "A run, a worker or a tool ended with an error."
);

/// The text of a Python exception: its last line first (what a truncated log keeps),
/// then the traceback as the user's code raised it. The package's own `TaskError` (a
/// value that is not a finite number) is its message alone.
pub fn exception_text(py: Python<'_>, err: &PyErr) -> String {
    if err.is_instance_of::<TaskError>(py) {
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
