//! `eant._eant`: the compiled part of the Python package. It converts at the edge and
//! holds no engine logic: networks (`network`), Python task classes as registrations
//! (`registration`), their task objects as tasks (`task`), and the master's and worker's command lines (`entry`).

mod entry;
mod error;
mod network;
mod registration;
mod task;

use pyo3::prelude::*;

#[pymodule]
fn _eant(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("EantError", py.get_type::<error::EantError>())?;
    m.add("ConfigError", py.get_type::<error::ConfigError>())?;
    m.add("TaskError", py.get_type::<error::TaskError>())?;
    m.add("RunError", py.get_type::<error::RunError>())?;
    m.add_class::<network::Network>()?;
    m.add_class::<network::NetworkBatch>()?;
    m.add_function(wrap_pyfunction!(network::load, m)?)?;
    m.add_function(wrap_pyfunction!(network::from_json, m)?)?;
    m.add_function(wrap_pyfunction!(entry::master_main, m)?)?;
    m.add_function(wrap_pyfunction!(entry::master_call, m)?)?;
    m.add_function(wrap_pyfunction!(entry::worker_main, m)?)?;
    m.add_function(wrap_pyfunction!(entry::toml_of_json, m)?)?;
    Ok(())
}
