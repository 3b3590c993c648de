//! The package's exceptions: every error of the engine reaches Python as one of these,
//! with the engine's message; none is a panic.

use pyo3::create_exception;
use pyo3::exceptions::PyException;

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
